"""What the sweep says the gain check predicts: the regimes are the gain check's own
(K = max(k1, k2) against 1 and pi/2, only for the literal bearing law), and the
sentence under the maps reports the runs' numbers, not canned ones."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from posectl import load_config
from posectl.control.lecture import stability_warnings
from posectl.jobs import config_warnings
from posectl.sweep.predicted import (
    NO_WARNING,
    ORBIT,
    OTHER,
    SPIRAL,
    measured_against_predicted,
    predicted_regime,
)
from posectl.sweep.sink import AGGREGATED, PointAggregate, aggregate_point


@pytest.mark.parametrize("k1", [0.3, 0.99, 1.0, 1.2, math.pi / 2 - 1e-9, math.pi / 2, 2.5])
@pytest.mark.parametrize("k2", [0.5, 1.3, 1.6])
def test_regimes_follow_the_gain_checks_sentences(k1: float, k2: float) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"},
                                    "control": {"k1": k1, "k2": k2}})  # fmt: skip
    words = " ".join(stability_warnings(k1, k2, 0.0, 0.0, "bearing"))
    regime = predicted_regime(config, config_warnings(config, 0.05))
    expected = ORBIT if "orbits" in words else SPIRAL if "spirals in" in words else NO_WARNING
    assert regime == expected, (k1, k2, words)


def test_the_heading_projection_and_other_laws_have_no_k_band() -> None:
    heading = load_config(overrides={"control": {"k1": 3.0, "k2": 3.0, "projection": "heading"}})
    assert predicted_regime(heading, config_warnings(heading, 0.05)) == NO_WARNING
    # K3 dt >= 1 is a warning of another kind, whatever the projection
    fast = load_config(overrides={"control": {"k3": 30.0, "projection": "heading"}})
    assert predicted_regime(fast, config_warnings(fast, 0.05)) == OTHER
    polar = load_config(overrides={"control": {"law": "polar", "k1": 3.0}})
    assert predicted_regime(polar, []) == NO_WARNING
    assert predicted_regime(polar, ["a polar gain warning"]) == OTHER


def _point(point: int, reached: list[bool], ratios: list[float]) -> PointAggregate:
    n = len(reached)
    reasons = ["reached" if r else "timeout" for r in reached]
    columns: dict[str, NDArray[np.generic]] = {
        "reason": np.array(reasons, dtype=object),
        "reached": np.array(reached),
    }
    for name in AGGREGATED:
        columns[name] = np.full(n, 1.0)
    columns["path_ratio"] = np.array(ratios)
    columns["total_rotation_deg"] = np.array(ratios) * 100.0
    return aggregate_point(point, [float(point)], columns)


def test_the_sentences_report_the_measured_numbers() -> None:
    safe = _point(0, [True] * 4, [1.0, 1.1, 1.2, 1.3])
    spiral = _point(1, [True] * 4, [2.0, 3.0, 4.0, 5.0])
    orbit = _point(2, [True, False, False, False], [9.0, 9.0, 9.0, 9.0])
    first, second = measured_against_predicted([safe, spiral, orbit], [NO_WARNING, SPIRAL, ORBIT])
    assert first == (
        "The gain check predicts a spiral approach (K = max(k1, k2) ≥ 1) at 1 and an orbit or "
        "runaway (K ≥ π/2) at 1 of 3 points; there 100.0 % (spiral) and 25.0 % (orbit) of the "
        "runs reach, against 100.0 % at the 1 points without a warning."
    )
    p90 = [float(np.percentile(v, 90)) for v in ([2.0, 3.0, 4.0, 5.0], [1.0, 1.1, 1.2, 1.3])]
    assert second.startswith(
        f"The p90 path over the straight line is {p90[0]:.2f} (spiral) and 9.00 (orbit) there "
        f"against {p90[1]:.2f}, the p90 total rotation {100 * p90[0]:.0f}° (spiral)"
    )
    # several points: the lowest to the highest per-point p90
    other = _point(2, [True] * 4, [1.0, 1.0, 1.0, 7.0])
    _, second = measured_against_predicted([safe, spiral, other], [NO_WARNING, SPIRAL, SPIRAL])
    assert f"is {p90[0]:.2f}–{float(np.percentile([1.0, 1.0, 1.0, 7.0], 90)):.2f} there" in second
    (none,) = measured_against_predicted([safe], [NO_WARNING])
    assert none.startswith("The gain check flags none of the 1 points; 100.0 % of the runs reach")
    assert measured_against_predicted([], []) == []


def _hatches(overrides: dict[str, dict[str, object]], grid: list[str]) -> list[str]:
    import matplotlib.pyplot as plt

    from posectl.bench import resolve_suite
    from posectl.sweep import plan_sweep
    from posectl.sweep.figures import draw_map, regime_handles
    from posectl.sweep.run import gain_check, predicted_regimes

    config = load_config(overrides={"run": {"backend": "kinematic"}, **overrides})
    plan = plan_sweep(config, resolve_suite("random:1:0"), grid=grid)
    regimes = predicted_regimes(plan, gain_check(plan))
    figure, ax = plt.subplots()
    try:
        draw_map(ax, plan, np.linspace(0.0, 1.0, len(plan.points)), regimes, cmap="viridis")
        labels = [h.get_label() for h in regime_handles(regimes)]
        legend = ax.get_legend()
        shown = [t.get_text() for t in legend.get_texts()] if legend is not None else []
        assert shown == labels
        return sorted(c.get_hatch() for c in ax.collections if c.get_hatch()) + shown
    finally:
        plt.close(figure)


def test_the_maps_hatch_each_regime_where_the_check_applies() -> None:
    tied = ["k1,k2=0.5:1.7:3", "k3=1:3:2"]  # K = 0.5, 1.1, 1.7
    assert _hatches({}, tied) == [
        "///", "xxx",
        "K ≥ 1: straight approach unstable: spirals in", "K ≥ π/2: orbits or runs away",
    ]  # fmt: skip
    assert _hatches({"control": {"projection": "heading"}}, tied) == []  # no band
    # K3 dt >= 1 (dt 0.05 s: k3 = 30) under the heading projection: another warning
    assert _hatches({"control": {"projection": "heading"}}, ["k1=0.5:1.7:2", "k3=1:30:2"]) == [
        "...", "another gain check warning",
    ]  # fmt: skip


def test_the_success_map_says_why_hatched_cells_still_reach(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from matplotlib.figure import Figure

    from posectl.bench import resolve_suite
    from posectl.sweep import plan_sweep
    from posectl.sweep.figures import SPIRAL_NOTE, _heatmap
    from posectl.sweep.run import gain_check, predicted_regimes

    drawn: list[list[str]] = []
    save = Figure.savefig

    def keep_texts(figure: Figure, *args: Any, **kwargs: Any) -> None:
        drawn.append([t.get_text() for t in figure.texts])
        save(figure, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep_texts)
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    plan = plan_sweep(config, resolve_suite("random:1:0"), grid=["k1=0.5:1.5:3", "k3=1:3:2"])
    regimes = predicted_regimes(plan, gain_check(plan))
    assert SPIRAL in regimes
    values = np.ones(len(plan.points))  # every run reached, spiral or not
    for rate in (True, False):
        _heatmap(plan, values, regimes, "map", "viridis", tmp_path / "m.png", rate=rate, log=False)
    assert drawn == [[SPIRAL_NOTE], []]  # on the success map only
