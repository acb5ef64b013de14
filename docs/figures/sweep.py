"""Draw docs/figures/sweep-k1.png and sweep-tied.png: the gain maps of docs/sweep.md, each
success rate and p90 path over straight line side by side, with the regimes the gain
check predicts hatched, from real sweeps (80 000 kinematic runs each, about 10 s each on
2 cores). The maps are the ones ``posectl sweep`` writes (posectl.sweep.figures.draw_map),
smaller. Run: .venv/bin/python docs/figures/sweep.py

    sweep-k1.png     --grid k1=0.1:1.5:20 --grid k3=0.5:5:20 --suite random:200:0
    sweep-tied.png   --grid k1,k2=0.1:2:20 --grid k3=0.5:5:20 --suite random:200:0

It prints what report.html says under the maps (measured against predicted).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.sweep import plan_sweep, run_sweep
from posectl.sweep.figures import (
    draw_map,
    plain_log_ticks,
    point_values,
    regime_handles,
    regime_title,
)
from posectl.sweep.predicted import measured_against_predicted

HERE = Path(__file__).parent
SUITE = "random:200:0"
SWEEPS = {
    "sweep-k1.png": ["k1=0.1:1.5:20", "k3=0.5:5:20"],
    "sweep-tied.png": ["k1,k2=0.1:2:20", "k3=0.5:5:20"],
}


def draw(name: str, grid: list[str], scratch: Path) -> None:
    plan = plan_sweep(load_config(overrides={"run": {"backend": "kinematic"}}),
                      resolve_suite(SUITE), grid=grid)  # fmt: skip
    result = run_sweep(plan, scratch / name, plots=False)
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.9), layout="constrained")
    panels = (("success rate", "success_rate", 1, "viridis", False),
              ("p90 path / straight line", "path_ratio", 2, "viridis_r", True))  # fmt: skip
    for ax, (title, metric, stat, cmap, log) in zip(axes, panels, strict=True):
        values = point_values(result.aggregates, len(plan.points), metric, stat)
        mappable = draw_map(ax, plan, values, result.regimes, cmap=cmap, log=log,
                            rate=metric == "success_rate", legend=False)  # fmt: skip
        bar = figure.colorbar(mappable, ax=ax)
        if log:
            plain_log_ticks(bar.ax.yaxis, mappable.norm)
        ax.set_title(title, fontsize=10)
    figure.legend(handles=regime_handles(result.regimes), title=regime_title(result.regimes),
                  loc="outside lower center", ncol=3, fontsize=8, title_fontsize=8)  # fmt: skip
    figure.suptitle(f"posectl sweep --grid {' --grid '.join(grid)} --suite {SUITE}", fontsize=10)
    figure.savefig(HERE / name, dpi=80)
    plt.close(figure)
    print(f"{name}: {result.done} runs in {result.ran.wall_time_s:.1f} s")
    print("  " + " ".join(measured_against_predicted(result.aggregates, result.regimes)))


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        for name, grid in SWEEPS.items():
            draw(name, grid, Path(scratch))


if __name__ == "__main__":
    main()
