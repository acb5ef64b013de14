"""posectl sweep follows issue 13's rules for results folders and files (docs/results.md):
the --out folder is claimed before any run, an earlier result is refused without
--overwrite, other files always; every file is written whole and listed in the
manifest; a file that cannot be written is one line, exit 2, the others kept."""

from __future__ import annotations

import errno
import json
import os
import subprocess
from pathlib import Path

import pytest
from test_nothing_lost import (
    POSECTL,
    _limited,
    assert_whole,
    digest,
    files_in,
    one_error,
    run_cli,
)

from posectl.cli import main
from posectl.record.outdir import MANIFEST

SWEEP = ["sweep", "--backend", "kinematic", "--suite", "random:2:0", "--jobs", "1", "--quiet"]
TWO_AXES = ["--grid", "k1=0.3:1.2:2", "--grid", "k3=1:4:2"]


def listed(out: Path) -> set[str]:
    return set(json.loads((out / MANIFEST).read_text())["files"])


def test_every_sweep_file_is_whole_and_listed(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    assert main([*SWEEP, *TWO_AXES, "--traces", "1", "--out", str(out)]) in (0, 1)
    assert_whole(out)
    names = set(files_in(out)) - {MANIFEST}
    assert listed(out) == names  # everything there is posectl's, and listed
    expected = {"runs.csv", "points.csv", "best.csv", "sweep.json", "report.html",
                "heatmap-success.png", "heatmap-time.png"}  # fmt: skip
    assert expected <= names
    traces = {name for name in names if name.startswith("traces/")}
    # one folder per case at point 1 (the cases no longer share one folder)
    assert {name.rsplit("/", 1)[0] for name in traces} == {
        "traces/point-1/random-0-0",
        "traces/point-1/random-0-1",
    }
    assert len(traces) == 4


def test_an_earlier_sweep_is_refused_and_overwrite_replaces_it_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main([*SWEEP, *TWO_AXES, "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    before = digest(out / "runs.csv")
    one_axis = [*SWEEP, "--grid", "k3=0.5:4:3", "--out", str(out)]
    status, _, err = run_cli(one_axis, capsys)
    assert status == 2
    assert "holds an earlier posectl sweep result" in one_error(err) and "--overwrite" in err
    assert digest(out / "runs.csv") == before
    # bad input with --overwrite: refused before the folder is touched
    status, _, err = run_cli([*SWEEP, "--grid", "kk=0:1:3", "--overwrite", "--out", str(out)],
                             capsys)  # fmt: skip
    assert status == 2 and "unknown setting 'kk'" in one_error(err)
    assert digest(out / "runs.csv") == before
    status, _, err = run_cli([*one_axis, "--overwrite"], capsys)
    assert status in (0, 1), err
    left = set(files_in(out))
    assert "line-metrics.png" in left
    assert not any(name.startswith("heatmap-") for name in left)  # the old sweep's maps went
    assert digest(out / "runs.csv") != before
    assert listed(out) == left - {MANIFEST}
    assert_whole(out)


@pytest.mark.parametrize("extra", [[], ["--overwrite"]])
def test_a_folder_with_other_files_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    status, _, err = run_cli([*SWEEP, *TWO_AXES, "--out", str(out), *extra], capsys)
    assert status == 2
    assert "holds other files than a posectl result (notes.txt)" in one_error(err)
    assert files_in(out) == {"notes.txt": 9}


def test_an_empty_out_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    status, _, err = run_cli([*SWEEP, *TWO_AXES, "--out", ""], capsys)
    assert status == 2
    assert one_error(err) == "posectl: error: --out '': empty; expected a folder path"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("failing", ["runs.csv", "points.csv", "heatmap-time.png", "report.html"])
def test_a_failing_write_is_one_line_exit_2_and_the_rest_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    failing: str,
) -> None:  # fmt: skip
    # ENOSPC simulated at the one place every result file goes through: its rename.
    from posectl.record import outdir

    real = outdir.commit

    def full(temp: Path, path: Path, *, sync: bool = True) -> None:
        if path.name == failing:
            temp.unlink()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(temp))
        real(temp, path, sync=sync)

    monkeypatch.setattr(outdir, "commit", full)
    out = tmp_path / "sweep"
    status, _, err = run_cli([*SWEEP, *TWO_AXES, "--out", str(out)], capsys)
    assert status == 2
    line = one_error(err)
    assert line.startswith(f"posectl: error: cannot write {str(out / failing)!r}: disk full")
    assert "files written in" in line
    assert_whole(out)
    left = set(files_in(out))
    assert failing not in left
    assert {"runs.csv", "points.csv", "sweep.json", "report.html"} - {failing} <= left
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["missing"] == {failing: "disk full (no space left on device)"}
    assert set(manifest["files"]) == left - {MANIFEST}


def test_a_write_limit_while_streaming_runs_csv_keeps_the_other_files(tmp_path: Path) -> None:
    # RLIMIT_FSIZE makes every write past 24 kB fail (EFBIG), as a full disk would: the
    # streamed runs.csv of 120 runs (~46 kB) stops, the small tables (report.html
    # ~18 kB) still fit.
    # An empty numba cache: the compiled executor's cache (~100 kB) cannot be written
    # either, and the sweep goes on from memory.
    out = tmp_path / "sweep"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    result = subprocess.run(
        [*POSECTL, *SWEEP[:4], "random:6:0", *SWEEP[5:], "--grid", "k1=0.2:1.2:20",
         "--no-plots", "--out", str(out)],
        capture_output=True, text=True, timeout=600, env=env,
        preexec_fn=lambda: _limited(24_000),
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    line = one_error(result.stderr)
    assert f"cannot write {str(out / 'runs.csv')!r}: file too large" in line
    assert_whole(out)
    left = set(files_in(out))
    assert "runs.csv" not in left
    assert {"points.csv", "best.csv", "sweep.json", "report.html"} <= left
    manifest = json.loads((out / MANIFEST).read_text())
    assert "runs.csv" in manifest["missing"]
    assert json.loads((out / "sweep.json").read_text())["runs_done"] == 120


def test_jobs_are_capped_at_the_cpus_with_a_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from posectl.evaluate.runs import available_cores

    out = tmp_path / "sweep"
    args = [*SWEEP[:5], "--jobs", "1000", "--grid", "k1=0.3:1.2:2", "--out", str(out)]
    status, _, err = run_cli(args, capsys)
    assert status in (0, 1), err
    cores = available_cores()
    note = f"posectl: note: --jobs 1000: capped at {cores}, the number of CPUs this process may use"
    assert note in err
    info = json.loads((out / "sweep.json").read_text())
    assert len(info["workers"]) <= cores


def test_the_next_command_removes_a_killed_sweeps_temporary_files_and_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    assert main([*SWEEP, *TWO_AXES, "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    stale = [out / ".runs.posectl-tmp-99999999.csv", out / ".runs.posectl-tmp-99999999.parquet"]
    for path in stale:  # as a sweep killed with SIGKILL leaves them
        path.write_bytes(b"half a file")
    status, _, err = run_cli([*SWEEP, *TWO_AXES, "--overwrite", "--out", str(out)], capsys)
    assert status in (0, 1), err
    note = [line for line in err.splitlines() if "temporary file" in line]
    assert note == [
        f"posectl: note: {str(out)!r}: removed 2 temporary files left by a command that was "
        "killed (.runs.posectl-tmp-99999999.csv, .runs.posectl-tmp-99999999.parquet)"
    ]
    assert not any(path.exists() for path in stale)
    assert_whole(out)
