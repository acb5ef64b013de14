"""Shared helpers of the sweep engine tests: runs.csv read back, and two engines' rows
compared column by column (to 1e-9; the wall-clock columns left out)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

from posectl.evaluate.metrics import MACHINE_DEPENDENT


def rows(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file, as strings."""
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def same(a: str, b: str) -> bool:
    """Equal strings, or numbers equal to 1e-9 (relative or absolute)."""
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    return math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9)


def assert_same_runs(single: Sequence[dict[str, str]], vector: Sequence[dict[str, str]]) -> None:
    """Every column but the wall-clock ones equal, run by run."""
    assert len(single) == len(vector)
    for a, b in zip(single, vector, strict=True):
        for key in a:
            if key not in MACHINE_DEPENDENT:
                assert same(a[key], b[key]), (a["case"], a["point"], key, a[key], b[key])
