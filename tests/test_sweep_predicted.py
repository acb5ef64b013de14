"""What the sweep says the gain check predicts: the regimes are the gain check's own
(K = max(k1, k2) against 1 and pi/2, only for the literal bearing law), and the
sentence under the maps reports the runs' numbers, not canned ones."""

from __future__ import annotations

import math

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


def test_the_sentence_reports_the_measured_numbers() -> None:
    safe = _point(0, [True] * 4, [1.0, 1.1, 1.2, 1.3])
    spiral = _point(1, [True] * 4, [2.0, 3.0, 4.0, 5.0])
    orbit = _point(2, [True, False, False, False], [9.0, 9.0, 9.0, 9.0])
    text = " ".join(measured_against_predicted([safe, spiral, orbit],
                                               [NO_WARNING, SPIRAL, ORBIT]))  # fmt: skip
    assert text.startswith("Predicted at 3 points: 1 spiral (K ≥ 1), 1 orbit (K ≥ π/2), 1 without")
    p90 = float(np.percentile([2.0, 3.0, 4.0, 5.0], 90))
    assert f"spiral (K ≥ 1): 100.0 % reach, p90 path / straight line {p90:.2f}" in text
    assert "orbit (K ≥ π/2): 25.0 % reach, p90 path / straight line 9.00" in text
    assert "without a warning: 100.0 % reach" in text
    assert "it still reaches, on longer paths" in text
    fewer = _point(1, [True, True, True, False], [2.0, 3.0, 4.0, 5.0])
    text = " ".join(measured_against_predicted([safe, fewer], [NO_WARNING, SPIRAL]))
    assert "25.0 percentage points fewer runs reach" in text
    assert measured_against_predicted([], []) == []
