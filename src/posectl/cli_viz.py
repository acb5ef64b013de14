"""Watching a run from the command line: ``posectl animate RUN_DIR`` and what
``posectl run --animate`` and ``posectl run --show`` add to a run.

Like the rest of the command line this only parses, checks and prints; the work is
in :mod:`posectl.views.animate` and :mod:`posectl.views.live`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from . import console
from .errors import ConfigError

if TYPE_CHECKING:
    from .backends.base import Backend
    from .config import Config
    from .loop import LoopStep
    from .record.files import RunFiles
    from .record.outdir import ResultFiles
    from .record.summary import RunSummary
    from .record.trace import Trace
    from .views.animate import AnimationResult
    from .views.live import LiveView

__all__ = [
    "Watch",
    "animate_command",
    "image_target",
    "load_saved",
    "plot_saved_run",
    "write_animation_files",
]


def write_animation_files(
    trace: Trace, summary: RunSummary, files: ResultFiles, *, speed: float = 1.0,
    fps: int = 20, fmt: str = "both", quiet: bool = False,
) -> AnimationResult:  # fmt: skip
    """Write the animation of a run into ``files.folder`` and say what was written; a
    file that could not be written is recorded in ``files.missing``."""
    from .views.animate import write_animation

    result = write_animation(trace, summary, files.folder, speed=speed, fps=fps, fmt=fmt)
    files.record(result.paths)
    for path, cause in result.failed.items():
        files.fail(path, cause)
    if not quiet:
        for message in result.notes:
            console.note(message)
        width, height = result.size
        for path in result.paths:
            console.out.print(
                f"posectl: wrote {path} ({result.frames} frames, {width}x{height}, "
                f"{result.fps} fps, ×{result.speed:.3g} real time, "
                f"{path.stat().st_size / 1e6:.2f} MB)",
                markup=False,
            )
    return result


def image_target(output: Path | None, run_dir: Path) -> Path:
    """Where ``posectl plot RUN_DIR -o OUTPUT`` writes, checked before anything is
    drawn: an existing folder gets ``plot.png`` inside; otherwise the folder must exist
    and the suffix be a format matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase

    from .record.files import PLOT

    if output is None:
        return run_dir / PLOT
    if output.is_dir():
        return output / PLOT
    if not output.parent.is_dir():
        raise ConfigError(f"--output {str(output)!r}: no such folder {str(output.parent)!r}")
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = output.suffix.lower().lstrip(".")
    if suffix not in formats:
        shown = repr(output.suffix) if output.suffix else "no suffix"
        raise ConfigError(
            f"--output {str(output)!r}: {shown} is not an image format; expected one of "
            + ", ".join(f".{name}" for name in sorted(formats))
        )
    return output


def load_saved(path: Path) -> tuple[RunFiles, Path, Path]:
    """A saved run for the views: a run folder, or a ROS 2 bag folder or ``.mcap`` file
    (:mod:`posectl.export`); with the folder its views go into and its figure's default
    path (a lone ``.mcap``: beside it, named after it)."""
    from .record.files import PLOT, load_run

    if (path.is_file() and path.suffix == ".mcap") or (path / "metadata.yaml").is_file():
        from .export import load_recording

        saved = load_recording(path)
        if path.is_file():
            return saved, path.parent, path.with_suffix(".png")
        return saved, path, path / PLOT
    saved = load_run(path)
    return saved, path, path / PLOT


def _hold(folder: Path, run_dir: Path) -> ResultFiles:
    """The files of ``folder``: a posectl results folder (the run folder, or one with a
    manifest) is held and its manifest kept; another (a bag's) only written into."""
    from .record.outdir import MANIFEST, OutputFolder, ResultFiles

    ours = (folder / MANIFEST).exists() or (
        folder.resolve() == run_dir.resolve() and not (folder / "metadata.yaml").is_file()
    )
    return OutputFolder.update(folder) if ours else ResultFiles(folder)


def plot_saved_run(run_dir: Path, output: Path | None) -> Path:
    """Redraw a saved run's figure (``posectl plot``; a run folder, a ROS 2 bag or an
    MCAP file): the input and ``-o`` are checked first, the image is written
    atomically; returns the file written."""
    from .record.outdir import OutputFolder
    from .views.plot import plot_run

    saved, _, default = load_saved(run_dir)
    target = default if output is None else image_target(output, run_dir)
    files = _hold(target.parent, run_dir)
    try:
        files.attempt(target.name, lambda temp: plot_run(saved.trace, saved.summary, temp))
        files.check()
    finally:
        if isinstance(files, OutputFolder):
            files.release()
    return target


@click.command("animate")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--speed", type=float, default=1.0, show_default=True,
              help="Playback speed: simulated seconds per second (1 is real time, 2 twice "
              "as fast).")  # fmt: skip
@click.option("--fps", type=int, default=20, show_default=True,
              help="Frames per second, 1 to 50.")  # fmt: skip
@click.option("--format", "fmt", type=click.Choice(["gif", "mp4", "both"]), default="both",
              show_default=True,
              help="gif, mp4, or both (the GIF, and the MP4 where an encoder exists).")  # fmt: skip
def animate_command(run_dir: Path, speed: float, fps: int, fmt: str) -> int:
    """Write RUN_DIR/animation.gif (and animation.mp4) of a saved run: the P3DX to
    scale, its trail, the goal and the tolerance square, and a readout of time,
    errors, regime and wheel speeds.

    RUN_DIR may also be a ROS 2 bag folder (the animation goes inside) or an .mcap
    file (beside it) holding /odom (or /tf) and /goal_pose (docs/export.md).

    At most 400 frames: a run longer than that at --speed and --fps plays faster
    (the readout shows the speed used).
    """
    from .record.outdir import OutputFolder

    saved, into, _ = load_saved(run_dir)
    folder = _hold(into, run_dir)
    try:
        write_animation_files(saved.trace, saved.summary, folder, speed=speed, fps=fps, fmt=fmt)
        folder.check()
    finally:
        if isinstance(folder, OutputFolder):
            folder.release()
    return 0


class Watch:
    """What ``--animate`` and ``--show`` add to ``posectl run``.

    Parameters
    ----------
    animate : bool
        Write the animation into the results folder after the run.
    show : bool
        Follow the run in a window; where none can open, say so and animate instead.
    quiet : bool
        Print nothing but errors.
    """

    def __init__(self, animate: bool, show: bool, quiet: bool) -> None:
        self.quiet = quiet
        why: str | None = None
        if show:
            from .views.live import live_view_unavailable

            why = live_view_unavailable()
        self.live_wanted = show and why is None
        self.animate = animate or (show and why is not None)
        if show and why is not None and not quiet:
            console.note(f"--show: {why}; writing the animation into the results folder instead")
        self.view: LiveView | None = None

    @property
    def realtime(self) -> bool:
        """True when the run should be paced to the wall clock (there is a window to
        watch it in; an unpaced kinematic run is over in milliseconds)."""
        return self.live_wanted

    def start(self, config: Config, backend: Backend) -> None:
        """Open the window, once the backend (and so the robot) is known."""
        if not self.live_wanted:
            return
        from .views.live import open_live_view

        self.view = open_live_view(
            backend.robot,
            e_tol=config.control.e_tol,
            phi_norm=config.control.phi_norm,
            title=f"{backend.robot.name} · {backend.name} · live",
        )

    def update(self, step: LoopStep) -> None:
        """The loop's callback: the live view's update, when there is a view."""
        if self.view is not None:
            self.view.update(step)

    def finish(self, out: ResultFiles, summary: RunSummary, trace: Trace) -> None:
        """After the run: the animation if asked for (a file that cannot be written is
        recorded in ``out.missing``), and the window held open."""
        if self.animate:
            try:
                write_animation_files(trace, summary, out, quiet=self.quiet)
            except ConfigError as exc:
                # The run's own results are written; its exit status stays its own.
                console.err.print(f"posectl: warning: no animation: {exc}", markup=False)
        if self.view is not None:
            from .views.animate import result_line
            from .views.live import wait_until_closed

            self.view.finish(
                result_line(summary), summary.final, "reached" if summary.reached else "stop"
            )
            if not self.quiet:
                console.note("close the window to finish")
            wait_until_closed(self.view)
