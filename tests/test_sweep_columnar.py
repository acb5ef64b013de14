"""The runs files' columnar writers: pyarrow's and the NumPy fallback (the core install
has no pyarrow) write the same cells, runs.parquet the same values; the per-point
percentiles taken on all points at once equal NumPy's percentile point by point."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from posectl.evaluate.stats import finite_percentiles
from posectl.sweep.columnar import RunsWriter


def _table(rng: np.random.Generator, runs: int, first: int) -> dict[str, np.ndarray]:
    values = rng.normal(size=runs) * rng.choice([1e-9, 1.0, 1e7], size=runs)
    values[rng.random(runs) < 0.2] = np.nan
    values[rng.random(runs) < 0.05] = np.inf
    names = np.array(["plain", "with, comma", 'say "hi"', "1.5"], dtype=object)
    return {
        "run": np.arange(first, first + runs),
        "k1,k2": np.round(rng.random(runs), 3),
        "case": names[rng.integers(0, 4, runs)],
        "reached": rng.random(runs) < 0.5,
        "steps": rng.integers(0, 10**6, runs),
        "value": values,
    }


def _read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def test_both_writers_write_the_same_cells(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    rng = np.random.default_rng(3)
    batches = [_table(rng, n, first) for n, first in ((50, 0), (0, 50), (31, 50))]
    header = list(batches[0])
    read = {}
    for arrow in (True, False):
        broken: dict[str, str] = {}
        parquet = tmp_path / f"{arrow}.parquet" if arrow else None
        writer = RunsWriter(tmp_path / f"{arrow}.csv", parquet, header, broken, arrow=arrow)
        for batch in batches:
            writer.write(batch)
        writer.close()
        assert broken == {}
        read[arrow] = _read(tmp_path / f"{arrow}.csv")
    assert list(read[True][0]) == header == list(read[False][0])
    assert len(read[True]) == len(read[False]) == 81
    every = {k: np.concatenate([b[k] for b in batches]) for k in header}
    for i, (a, b) in enumerate(zip(read[True], read[False], strict=True)):
        assert a["case"] == b["case"] == every["case"][i]
        assert a["reached"] == b["reached"] == ("true" if every["reached"][i] else "false")
        assert int(a["steps"]) == int(b["steps"]) == every["steps"][i]
        for key in ("k1,k2", "value"):
            value = every[key][i]
            if math.isfinite(value):  # exactly, in both
                assert float(a[key]) == float(b[key]) == value
            else:  # an empty cell
                assert a[key] == b[key] == ""
    table = pq.read_table(tmp_path / "True.parquet")
    assert table.column("run").to_pylist() == list(range(81))
    stored = np.array(table.column("value").to_pylist(), dtype=float)
    assert np.array_equal(stored, every["value"], equal_nan=True)  # NaN and inf as they are


def test_a_header_alone_without_runs(tmp_path: Path) -> None:
    for arrow in (True, False):
        if arrow:
            pytest.importorskip("pyarrow")
        writer = RunsWriter(tmp_path / f"{arrow}.csv", None, ["run", "a,b"], {}, arrow=arrow)
        writer.close()
        assert (tmp_path / f"{arrow}.csv").read_text() == 'run,"a,b"\n'


@pytest.mark.parametrize("cases", [1, 2, 3, 7, 100])
def test_percentiles_of_all_points_at_once_equal_numpys(cases: int) -> None:
    rng = np.random.default_rng(cases)
    values = rng.normal(size=(300, cases)) * rng.choice([1e-3, 1.0, 1e5], size=(300, cases))
    values[rng.random(values.shape) < 0.3] = np.nan
    values[rng.random(values.shape) < 0.05] = -np.inf
    got = finite_percentiles(values, (10, 50, 90))
    for row, out in zip(values, got, strict=True):
        finite = row[np.isfinite(row)]
        expected = np.percentile(finite, [10, 50, 90]) if len(finite) else np.full(3, np.nan)
        assert np.array_equal(out, expected, equal_nan=True)
