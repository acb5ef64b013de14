"""``animation.gif`` (and ``animation.mp4``): the run replayed from its saved trace.

The animation is the top-down view of :mod:`posectl.views.scene`, one frame each
``speed / fps`` simulated seconds, at real-time pace by default (``speed`` 1). A long
run is not allowed to grow without bound: at most :data:`MAX_FRAMES` frames are drawn,
and a run that would need more plays faster instead (the readout says how much).

Frames are rendered on an Agg canvas by blitting and streamed to the files as they
come, so memory does not grow with the run's length:

- the GIF with one palette for all frames (chosen from frames spread over the run),
  so that the background keeps its colour from frame to frame and each frame stores
  only the rectangle that changed (the encoder is :mod:`posectl.views.gif`);
- the MP4 (H.264) through the ffmpeg that the ``imageio-ffmpeg`` package provides,
  when it is installed; without it the GIF is written alone, with a note.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ..errors import ConfigError
from ..record.outdir import commit, os_cause, temp_path
from ..record.summary import RunSummary
from ..record.trace import Trace
from .gif import GifStream, Palette, gif_durations_ms
from .outcome import GoalCheck, millimetres
from .scene import FIGSIZE_IN, FrameState, RunScene, SceneSpec, pose_label, world_extent

__all__ = [
    "ANIMATION_GIF",
    "ANIMATION_MP4",
    "DEFAULT_FPS",
    "FORMATS",
    "HOLD_S",
    "MAX_FPS",
    "MAX_FRAMES",
    "AnimationResult",
    "FramePlan",
    "frame_state",
    "mp4_encoder",
    "plan_frames",
    "render_frames",
    "result_line",
    "run_scene",
    "scene_spec",
    "write_animation",
]

ANIMATION_GIF, ANIMATION_MP4 = "animation.gif", "animation.mp4"
FORMATS = ("gif", "mp4", "both")
"""``both`` writes the GIF, and the MP4 where an encoder is available."""

MAX_FRAMES = 400
"""The most frames an animation has (20 s at 20 frames/s); longer runs play faster."""

DEFAULT_FPS = 20
"""Frames per second: one frame per 50 ms control step of the default simulators."""

MAX_FPS = 50
"""GIF delays are whole centiseconds and viewers stretch delays under 2 cs to 10 cs."""

HOLD_S = 2.0
"""The final frame stays this long (s) before a looping player starts again."""

_DPI = 100
_PALETTE_SAMPLES = 8  # frames the GIF palette is chosen from


@dataclass(frozen=True)
class FramePlan:
    """Which trace rows become frames.

    Attributes
    ----------
    rows : array of int
        Trace row drawn in each frame (the last row at or before the frame's time).
    times : array of float
        Simulated time of each frame, seconds; the last one is the trace's end.
    fps : int
        Frames per second of playback.
    speed : float
        Simulated seconds per second of playback actually used.
    requested_speed : float
        The speed asked for; lower than ``speed`` when :data:`MAX_FRAMES` capped it.
    """

    rows: NDArray[np.int64]
    times: NDArray[np.float64]
    fps: int
    speed: float
    requested_speed: float

    @property
    def capped(self) -> bool:
        """True when the frame bound made the animation faster than asked."""
        return self.speed > self.requested_speed * (1 + 1e-9)

    def __len__(self) -> int:
        return len(self.rows)


def _check_options(speed: float, fps: int, fmt: str, max_frames: int) -> None:
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed {speed!r}: expected a number > 0 (1 is real time)")
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= MAX_FPS:
        raise ConfigError(f"--fps {fps!r}: expected a whole number from 1 to {MAX_FPS}")
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if max_frames < 2:
        raise ConfigError(f"max_frames {max_frames!r}: expected at least 2")


def plan_frames(
    t: NDArray[np.float64], *, speed: float = 1.0, fps: int = DEFAULT_FPS,
    max_frames: int = MAX_FRAMES,
) -> FramePlan:  # fmt: skip
    """Frame times for a trace with times ``t`` (s), played ``speed`` times real time.

    A frame every ``speed / fps`` simulated seconds from the first row, and one on
    the last row; at most ``max_frames`` frames, raising the speed when needed.
    """
    _check_options(speed, fps, "gif", max_frames)
    if len(t) == 0:
        raise ConfigError("the trace has no rows: nothing to animate")
    t0, t1 = float(t[0]), float(t[-1])
    duration = t1 - t0
    used = float(speed)
    if duration * fps / used + 1 > max_frames:
        used = duration * fps / (max_frames - 1)
    step = used / fps
    count = math.floor(duration / step + 1e-9) + 1 if duration > 0 else 1
    times = t0 + step * np.arange(count, dtype=np.float64)
    if times[-1] < t1 - 1e-9:
        if count < max_frames:
            times = np.append(times, t1)
        else:
            times[-1] = t1
    rows = np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, len(t) - 1)
    return FramePlan(rows.astype(np.int64), times, fps, used, float(speed))


def scene_spec(trace: Trace, summary: RunSummary) -> SceneSpec:
    """The view of a saved run: its robot, start, goal, tolerance and extent."""
    from .plot import robot_of

    robot = robot_of(summary)
    x, y, _ = trace.true_pose()
    start = (summary.start.x, summary.start.y, summary.start.yaw)
    goal = (summary.goal.x, summary.goal.y, summary.goal.yaw)
    extent = world_extent(
        np.concatenate([x, [start[0], goal[0]]]), np.concatenate([y, [start[1], goal[1]]]), robot
    )
    title = (
        f"{robot.name} · {summary.backend} · "
        f"{pose_label(start[0], start[1], math.degrees(start[2]))} → "
        f"{pose_label(goal[0], goal[1], math.degrees(goal[2]))}"
    )
    return SceneSpec(
        robot=robot,
        start=start,
        goal=goal,
        e_tol=summary.control("e_tol", 0.02),
        phi_norm=summary.control("phi_norm", robot.max_wheel_speed),
        extent=extent,
        title=title,
        measured=trace.has("phi_r_meas") and trace.has("phi_l_meas"),
    )


def result_line(summary: RunSummary) -> str:
    """The run's outcome in two short lines, for the last frame: the errors left and
    the bounds the goal check held them to."""
    reason = summary.reason
    time_s = summary.time_s if math.isfinite(summary.time_s) else 0.0
    error = summary.position_error_m if math.isfinite(summary.position_error_m) else 0.0
    heading = summary.heading_error_deg if math.isfinite(summary.heading_error_deg) else 0.0
    check = GoalCheck.of(summary)
    verb = f"reached in {time_s:.2f} s" if summary.reached else f"{reason} at {time_s:.2f} s"
    return (
        f"{verb}: {millimetres(error)} and {heading:.2f}°\n"
        f"from the goal (bounds {millimetres(check.position_bound_m)}, {check.yaw_tol_deg:g}°)"
    )


def frame_state(
    trace: Trace, row: int, *, pace: str = "", result: str = "",
    columns: dict[str, NDArray[np.float64]] | None = None,
) -> FrameState:  # fmt: skip
    """The frame of trace row ``row``; ``columns`` caches the trace's columns between
    calls (reading a column builds an array from the rows)."""
    cols = columns if columns is not None else {}
    if not cols:
        x, y, yaw = trace.true_pose()
        cols.update(x_draw=x, y_draw=y, yaw_draw=yaw)
        for name in ("t", "e_x", "e_y", "e_yaw", "phi_r", "phi_l", "phi_r_n", "phi_l_n"):
            cols[name] = trace[name]
        for name in ("phi_r_meas", "phi_l_meas"):
            if trace.has(name):
                cols[name] = trace[name]
    modes = trace.modes()

    def measured(name: str) -> float | None:
        return float(cols[name][row]) if name in cols else None

    return FrameState(
        t=float(cols["t"][row]),
        x=float(cols["x_draw"][row]),
        y=float(cols["y_draw"][row]),
        yaw=float(cols["yaw_draw"][row]),
        e_x=float(cols["e_x"][row]),
        e_y=float(cols["e_y"][row]),
        e_yaw=float(cols["e_yaw"][row]),
        mode=modes[row],
        phi_r=float(cols["phi_r" if "phi_r" in cols else "phi_r_n"][row]),  # as the live view
        phi_l=float(cols["phi_l" if "phi_l" in cols else "phi_l_n"][row]),
        phi_r_n=float(cols["phi_r_n"][row]),
        phi_l_n=float(cols["phi_l_n"][row]),
        trail_x=cols["x_draw"][: row + 1],
        trail_y=cols["y_draw"][: row + 1],
        phi_r_meas=measured("phi_r_meas"),
        phi_l_meas=measured("phi_l_meas"),
        pace=pace,
        result=result,
    )


def run_scene(spec: SceneSpec, dpi: int = _DPI) -> RunScene:
    """A scene on its own Agg figure (no pyplot: nothing global changes)."""
    figure = Figure(figsize=FIGSIZE_IN, dpi=dpi)
    FigureCanvasAgg(figure)
    scene = RunScene(spec, figure)
    scene.draw_background()
    return scene


def render_frames(
    trace: Trace, summary: RunSummary, plan: FramePlan, *, scene: RunScene | None = None,
    copy: bool = True,
) -> Iterator[NDArray[np.uint8]]:  # fmt: skip
    """The frames of ``plan`` as RGB arrays (540 x 960 x 3 at the default size), each
    a fresh copy; with ``copy=False`` the canvas's RGBA buffer, valid until the next
    frame (see :meth:`RunScene.render`)."""
    view = scene or run_scene(scene_spec(trace, summary))
    pace = f"×{plan.speed:.3g} real time"
    result = result_line(summary)
    columns: dict[str, NDArray[np.float64]] = {}
    last = len(plan) - 1
    for index, row in enumerate(plan.rows):
        state = frame_state(trace, int(row), pace=pace, result=result if index == last else "",
                            columns=columns)  # fmt: skip
        yield view.render(state, copy=copy)


# -- writers ---------------------------------------------------------------------


def mp4_encoder() -> str | None:
    """The ffmpeg executable the MP4 is written with, or None when there is none.

    It comes from the ``imageio-ffmpeg`` package (which bundles one, or finds the
    system's, or honours ``IMAGEIO_FFMPEG_EXE``).
    """
    try:
        import imageio_ffmpeg  # type: ignore[import-untyped]
    except ImportError:
        return None
    try:
        exe = str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:
        return None
    # IMAGEIO_FFMPEG_EXE is taken as given by imageio-ffmpeg: check that it runs.
    return exe if shutil.which(exe) else None


class _Output:
    """One animation file being written to its temporary name."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.temp = temp_path(path)
        self.error = "not written"
        self.alive = True
        self.done = False

    def fail(self, exc: BaseException) -> None:
        self.error = os_cause(exc)
        if _disk_full(self.path.parent):
            self.error = "disk full (no space left on device)"
        self.alive = False
        with contextlib.suppress(Exception):  # the first failure is the one to report
            self.close()

    def close(self) -> None:
        """Close the stream or the encoder (nothing to write any more)."""

    def finish(self) -> None:
        """Complete the file and put it in place."""
        if not self.alive:
            return
        try:
            self.close()
            if not self.temp.is_file() or self.temp.stat().st_size == 0:
                raise OSError(f"{self.path.name}: the encoder produced no file")
            commit(self.temp, self.path)
            self.done = True
        except Exception as exc:
            self.fail(exc)

    def discard(self) -> None:
        """Remove what is left of the temporary file."""
        self.alive = False
        with contextlib.suppress(Exception):
            self.close()
        if not self.done:
            self.temp.unlink(missing_ok=True)


class _GifOutput(_Output):
    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.file: BinaryIO | None = None
        self.stream: GifStream | None = None

    def open(self, size: tuple[int, int], palette: Palette) -> None:
        try:
            self.file = self.temp.open("wb")
            self.stream = GifStream(self.file, size, palette)
        except OSError as exc:
            self.fail(exc)

    def add(self, frame: NDArray[np.uint8], duration_ms: int) -> None:
        if self.alive and self.stream is not None:
            try:
                self.stream.add(frame, duration_ms)
            except OSError as exc:
                self.fail(exc)

    def close(self) -> None:
        stream, file, self.stream, self.file = self.stream, self.file, None, None
        try:
            if stream is not None and self.alive:
                stream.close()
        finally:
            if file is not None:
                file.close()


class _VideoOutput(_Output):
    def __init__(self, path: Path, ffmpeg: str, size: tuple[int, int], fps: int) -> None:
        super().__init__(path)
        self.ffmpeg, self.size, self.fps = ffmpeg, size, fps
        self.writer: Any = None

    def open(self) -> None:
        import imageio_ffmpeg

        try:
            # "veryfast" halves the encoding time of these flat frames (and the file came
            # out 7 % smaller); macro_block_size 2 keeps 540 rows instead of padding to
            # 544. ffmpeg says nothing ("quiet"): a failure is reported as one line.
            self.writer = imageio_ffmpeg.write_frames(
                str(self.temp), self.size, fps=self.fps, codec="libx264",
                macro_block_size=2, ffmpeg_log_level="quiet", quality=7,
                output_params=["-preset", "veryfast"],
            )  # fmt: skip
            self.writer.send(None)
        except Exception as exc:
            self.fail(exc)

    def add(self, frame: NDArray[np.uint8], repeat: int) -> None:
        """Send ``frame`` ``repeat`` times (the hold at the end as repeated frames:
        ffmpeg's tpad filter would do it, but only from ffmpeg 4.2)."""
        if not self.alive or self.writer is None:
            return
        rgb = np.ascontiguousarray(frame[..., :3])
        try:
            for _ in range(repeat):
                self.writer.send(rgb)
        except Exception as exc:
            self.fail(exc)

    def close(self) -> None:
        writer, self.writer = self.writer, None
        if writer is not None:
            writer.close()


def _disk_full(folder: Path) -> bool:
    try:
        return os.statvfs(folder).f_bavail == 0
    except OSError:
        return False


@dataclass
class AnimationResult:
    """What :func:`write_animation` wrote.

    Attributes
    ----------
    paths : list of Path
        The files written.
    frames : int
        Frames rendered.
    size : tuple of int
        Frame (width, height), pixels.
    fps : int
        Frames per second.
    speed : float
        Playback speed used (simulated seconds per second).
    capped : bool
        True when :data:`MAX_FRAMES` raised the speed.
    render_s : float
        Wall time spent rendering frames, seconds.
    total_s : float
        Wall time of the whole call, seconds (rendering, palette, encoding).
    notes : list of str
        Sentences for the user (a capped speed, no MP4 encoder).
    failed : dict of Path to str
        Files that could not be written, with the cause (the file as it was before,
        if any, is left untouched).
    """

    paths: list[Path]
    frames: int
    size: tuple[int, int]
    fps: int
    speed: float
    capped: bool
    render_s: float
    total_s: float
    notes: list[str] = field(default_factory=list)
    failed: dict[Path, str] = field(default_factory=dict)

    @property
    def render_fps(self) -> float:
        """Frames rendered per wall-clock second."""
        return self.frames / self.render_s if self.render_s > 0 else math.inf


def write_animation(
    trace: Trace,
    summary: RunSummary,
    out_dir: Path,
    *,
    speed: float = 1.0,
    fps: int = DEFAULT_FPS,
    fmt: str = "both",
    max_frames: int = MAX_FRAMES,
    encoder: Callable[[], str | None] | None = None,
) -> AnimationResult:
    """Write ``animation.gif`` and/or ``animation.mp4`` of a run into ``out_dir``.

    Parameters
    ----------
    trace, summary : Trace, RunSummary
        The run (as :func:`posectl.record.files.load_run` reads it back).
    out_dir : Path
        An existing folder (the run folder).
    speed : float
        Simulated seconds per second of playback; 1 is real time.
    fps : int
        Frames per second, 1 to :data:`MAX_FPS`.
    fmt : str
        ``gif``, ``mp4`` or ``both`` (the GIF, and the MP4 where an encoder exists).
    max_frames : int
        Frame bound; a run that needs more plays faster.
    encoder : callable or None
        Finds the MP4 encoder; None for :func:`mp4_encoder`.

    Raises
    ------
    ConfigError
        Bad options, an empty trace, or ``fmt="mp4"`` without an encoder.
    """
    begin = time.perf_counter()
    _check_options(speed, fps, fmt, max_frames)
    if not len(trace):
        raise ConfigError("the trace has no rows: nothing to animate")
    notes: list[str] = []
    ffmpeg = (encoder or mp4_encoder)() if fmt in ("mp4", "both") else None
    if ffmpeg is None and fmt == "mp4":
        raise ConfigError("--format mp4: no MP4 encoder found (pip install imageio-ffmpeg)")
    if ffmpeg is None and fmt == "both":
        notes.append("no MP4 encoder found (pip install imageio-ffmpeg): wrote the GIF only")
    plan = plan_frames(trace["t"], speed=speed, fps=fps, max_frames=max_frames)
    if plan.capped:
        notes.append(
            f"the run needs more than {max_frames} frames at ×{speed:g}: "
            f"played at ×{plan.speed:.3g} instead"
        )
    scene = run_scene(scene_spec(trace, summary))
    width, height = int(scene.figure.bbox.width), int(scene.figure.bbox.height)
    render_s = 0.0
    gif_path, mp4_path = out_dir / ANIMATION_GIF, out_dir / ANIMATION_MP4
    # Each file goes to a temporary name and replaces the old one only when complete:
    # a failing encoder or a full disk never leaves a half animation, nor destroys a
    # good one written before.
    gif = _GifOutput(gif_path) if fmt in ("gif", "both") else None
    video = _VideoOutput(mp4_path, ffmpeg, (width, height), fps) if ffmpeg is not None else None
    outputs = [o for o in (gif, video) if o is not None]
    try:
        if gif is not None:
            picks = np.unique(np.linspace(0, len(plan) - 1, _PALETTE_SAMPLES).astype(int))
            sample_plan = FramePlan(plan.rows[picks], plan.times[picks], fps, plan.speed, speed)
            samples = render_frames(trace, summary, sample_plan, scene=scene, copy=False)
            gif.open((width, height), Palette([sample.copy() for sample in samples]))
        if video is not None:
            video.open()
        durations = gif_durations_ms(len(plan), fps, HOLD_S)
        frames = render_frames(trace, summary, plan, scene=scene, copy=False)
        for index in range(len(plan)):
            if not any(o.alive for o in outputs):
                break
            tick = time.perf_counter()
            frame = next(frames)  # RGBA, the canvas's own buffer
            render_s += time.perf_counter() - tick
            if gif is not None:
                gif.add(frame, durations[index])
            if video is not None:
                video.add(frame, 1 if index < len(plan) - 1 else 1 + round(HOLD_S * fps))
        for output in outputs:
            output.finish()
    finally:
        for output in outputs:
            output.discard()
    return AnimationResult(
        paths=[o.path for o in outputs if o.done],
        failed={o.path: o.error for o in outputs if not o.done},
        frames=len(plan),
        size=(width, height),
        fps=fps,
        speed=plan.speed,
        capped=plan.capped,
        render_s=render_s,
        total_s=time.perf_counter() - begin,
        notes=notes,
    )
