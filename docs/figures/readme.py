"""Draw the README's pictures and the gallery's (docs/gallery.md) from real runs, with the
code as it is: the default run (MuJoCo, (0, 0, 0°) to (2, 1, 90°)) as an animation
(run.gif) and as its figure (run.png), and a bench comparison on the reference suite
(bench-*.png). Writes run.json, the run's numbers, which the tests hold against a fresh
run so that the pictures cannot drift from the code unnoticed.

Run: .venv/bin/python docs/figures/readme.py [--only-run] [OUT_DIR]
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from posectl import load_config
from posectl.bench import parse_settings, resolve_suite, run_bench
from posectl.bench.plots import write_figures
from posectl.jobs import run_to_folder
from posectl.record.files import load_run
from posectl.views.animate import write_animation
from posectl.views.plot import make_figure

HERE = Path(__file__).parent
README_PICTURES = ("run.gif", "run.png")
README_LIMIT_BYTES = 1_000_000
"""The README's two pictures together: a page that opens with them must load fast."""

PLOT_DPI = 100
"""The figure at 1400 x 850 px (plot.png's 110 dpi would be 1540 x 935)."""

BENCH_SETTINGS = ("bearing", "heading")
"""The bench comparison: the literal projection against the robot's own heading."""


def run_pictures(out: Path) -> dict[str, float | bool | str]:
    """Write run.gif, run.png and run.json of the default run into ``out``; return the
    run's numbers."""
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        run_to_folder(load_config(), folder)
        saved = load_run(folder)
        write_animation(saved.trace, saved.summary, folder, fmt="gif")
        shutil.copyfile(folder / "animation.gif", out / "run.gif")

    make_figure(saved.trace, saved.summary).savefig(out / "run.png", dpi=PLOT_DPI)
    summary = saved.summary
    numbers: dict[str, float | bool | str] = {
        "backend": summary.backend,
        "reached": summary.reached,
        "time_s": round(summary.time_s, 3),
        "position_error_m": round(summary.position_error_m, 5),
        "heading_error_deg": round(summary.heading_error_deg, 3),
    }
    (out / "run.json").write_text(json.dumps(numbers, indent=2) + "\n")
    size = sum((out / name).stat().st_size for name in README_PICTURES)
    if size > README_LIMIT_BYTES:
        raise SystemExit(
            f"README pictures {size / 1e6:.2f} MB together: over {README_LIMIT_BYTES / 1e6:g} MB"
        )
    return numbers


def bench_pictures(out: Path) -> None:
    """Write bench-histograms.png and bench-paths-SETTING.png into ``out``."""
    bench = run_bench(
        resolve_suite("reference"), parse_settings(list(BENCH_SETTINGS), load_config())
    )
    with tempfile.TemporaryDirectory() as scratch:
        for path in write_figures(Path(scratch), bench):
            shutil.copyfile(path, out / f"bench-{path.name}")


def main(argv: list[str]) -> None:
    only_run = "--only-run" in argv
    rest = [a for a in argv if a != "--only-run"]
    out = Path(rest[0]) if rest else HERE
    out.mkdir(parents=True, exist_ok=True)
    numbers = run_pictures(out)
    size = sum((out / name).stat().st_size for name in README_PICTURES)
    print(f"run.gif + run.png: {size / 1e6:.2f} MB; {numbers}")
    if not only_run:
        bench_pictures(out)
        print(f"bench figures: {', '.join(p.name for p in sorted(out.glob('bench-*.png')))}")


if __name__ == "__main__":
    main(sys.argv[1:])
