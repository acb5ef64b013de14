"""No raw traceback, ever (issue 19): an internal error in `posectl run`, in a sweep or a
bench worker process, in a Dask task or outside any results folder ends with one line,
exit status 3 and a report file (the traceback where it was raised, the versions), and
what finished is kept; `posectl --version` names the versions for a bug report.

The errors are provoked without a hook in posectl: the command runs with a
``sitecustomize`` module on its PYTHONPATH (written here into the test's folder) that
replaces one of posectl's functions with one that raises, chosen by the ``PROVOKE``
environment variable. Python imports it at the start of every process, so the
forkserver, and the workers forked from it, run the replaced function too.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import re
import socket
import subprocess
import sys
import tomllib
from importlib import metadata, util
from pathlib import Path
from typing import Any

import pytest

from posectl.cli import main
from posectl.crash import InternalError, InWorker, describe
from posectl.errors import EXIT_INTERNAL, ConfigError
from posectl.record.outdir import MANIFEST

POSECTL = [sys.executable, "-m", "posectl.cli"]

LINE = re.compile(
    r"posectl: internal error in (?P<where>.+?): (?P<kind>[\w.]+): (?P<message>.*); "
    r"report in (?P<report>.+)"
)

SHIM = '''
"""Test shim: makes one of posectl's functions raise, chosen by PROVOKE."""
import os

provoke = os.environ.get("PROVOKE", "")
if provoke == "run":  # the 31st step of a run raises inside the loop
    from posectl.backends.kinematic import KinematicBackend

    original_step, steps = KinematicBackend.step, [0]

    def failing_step(self):
        steps[0] += 1
        if steps[0] > 30:
            raise ZeroDivisionError("provoked in a step")
        original_step(self)

    KinematicBackend.step = failing_step
elif provoke == "config":  # outside any results folder
    from posectl.config import Config

    def failing_toml(self):
        raise RuntimeError("provoked in to_toml")

    Config.to_toml = failing_toml
elif provoke == "import":  # a module that posectl.cli imports raises on its import
    import sys

    class FailingImport:
        def find_spec(self, name, path=None, target=None):
            if name == "posectl.cli_doctor":
                raise RuntimeError("provoked in importing posectl.cli_doctor")
            return None

    sys.meta_path.insert(0, FailingImport())
elif provoke in ("sweep", "bench"):  # items from the 5th chunk / the 4th run on raise
    def provoke_from(owner, name, first, error):
        original = getattr(owner, name)

        def provoking(item):
            if item.index >= first:
                raise error(f"provoked in {name} {item.index}")
            return original(item)

        setattr(owner, name, provoking)

    if provoke == "sweep":  # chunks 4 and later are handed out once a chunk has finished
        from posectl.sweep import chunks

        provoke_from(chunks, "_runs_engine", 4, KeyError)
    else:
        from posectl.evaluate import runs

        provoke_from(runs, "run_case", 3, ValueError)
'''


def provoked(
    tmp_path: Path, what: str, args: list[str], command: list[str] = POSECTL
) -> subprocess.CompletedProcess[str]:
    """``posectl ARGS`` (run as ``command``) with the error ``what`` provoked (its cache
    folder in tmp_path)."""
    shim = tmp_path / "shim"
    shim.mkdir(exist_ok=True)
    (shim / "sitecustomize.py").write_text(SHIM)
    env = dict(os.environ, PROVOKE=what, XDG_CACHE_HOME=str(tmp_path / "cache"))
    env.pop("POSECTL_CACHE", None)  # the cache folder is XDG_CACHE_HOME's
    env["PYTHONPATH"] = os.pathsep.join([str(shim), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run(
        [*command, *args], capture_output=True, text=True, env=env, timeout=300, check=False
    )


def the_line(process: subprocess.CompletedProcess[str]) -> re.Match[str]:
    """The one internal-error line of a command that exited with 3, without a traceback."""
    assert process.returncode == EXIT_INTERNAL, process.stderr
    assert "Traceback" not in process.stdout + process.stderr
    lines = [line for line in process.stderr.splitlines() if "internal error" in line]
    assert len(lines) == 1, process.stderr
    match = LINE.fullmatch(lines[0])
    assert match is not None, lines[0]
    return match


def the_report(match: re.Match[str], folder: Path) -> str:
    """The report the line names: in ``folder``, with a traceback and the versions."""
    report = Path(match["report"])
    assert report.parent == folder and report.name.startswith("internal-error-")
    text = report.read_text()
    assert "Traceback (most recent call last)" in text
    assert f"error: {match['kind']}: {match['message']}" in text
    versions = dict(
        line.strip().split(" ", 1) for line in text.split("\nversions:\n")[1].splitlines()
    )
    for name in ("posectl", "python", "numpy", "mujoco", "numba", "os"):
        assert versions[name], name
    assert versions["numpy"] == metadata.version("numpy")
    return text


def listed(folder: Path) -> set[str]:
    return set(json.loads((folder / MANIFEST).read_text())["files"])


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def test_a_worker_error_travels_as_text_and_user_errors_pass_unchanged() -> None:
    worker = InWorker(_raise, "test worker")
    with pytest.raises(InternalError) as caught:
        worker(ZeroDivisionError("x" * 1000))
    error = pickle.loads(pickle.dumps(caught.value))  # as a process pool sends it back
    assert (error.kind, error.message) == ("ZeroDivisionError", "x" * 1000)
    assert error.where == f"test worker (pid {os.getpid()} on {socket.gethostname()})"
    assert "in _raise" in error.details and error.versions["posectl"] == "0.1.0"
    assert describe(error) == "ZeroDivisionError: " + "x" * 299 + "…"  # the line is cut
    with pytest.raises(ConfigError, match="a user's"):
        worker(ConfigError("a user's error"))  # its own one line and exit status 2
    with pytest.raises(KeyboardInterrupt):
        worker(KeyboardInterrupt())


def _raise(exc: BaseException) -> None:
    raise exc


def test_version_names_posectl_and_its_libraries_without_importing_them() -> None:
    probe = (
        "import sys\nfrom posectl.cli import main\nstatus = main(['--version'])\n"
        "print('imported', sorted(m for m in ('mujoco', 'numba', 'dask', 'distributed') "
        "if m in sys.modules), status)"
    )
    process = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True
    )
    *lines, last = process.stdout.splitlines()
    assert last == "imported [] 0"
    names = dict(line.split(" ", 1) for line in lines)
    assert lines[0] == "posectl 0.1.0" and names["python"] == sys.version.split()[0]
    for name in ("numpy", "mujoco", "coppeliasim-zmqremoteapi-client", "numba"):
        assert names[name] == metadata.version(name)
    assert ("dask" in names) == (util.find_spec("dask") is not None)
    assert names["os"].split()[0] == os.uname().sysname
    assert process.stderr == ""


def test_posectl_run_keeps_its_results_and_reports_an_internal_error(tmp_path: Path) -> None:
    out = tmp_path / "run"
    process = provoked(tmp_path, "run", ["run", "--backend", "kinematic", "--quiet",
                                         "--out", str(out)])  # fmt: skip
    match = the_line(process)
    assert process.stderr.strip() == match[0]  # --quiet: that line alone
    assert (match["where"], match["kind"]) == ("posectl run", "ZeroDivisionError")
    assert match["message"] == "provoked in a step"
    text = the_report(match, out)
    assert "failing_step" in text  # the frame that raised
    # what the run recorded is kept: the wheels stopped, every file written and listed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "error" and summary["steps"] == 30
    assert summary["detail"] == "ZeroDivisionError: provoked in a step"
    assert len(rows(out / "trace.csv")) == 31  # 30 steps and the end row, wheels at zero
    assert {"summary.json", "trace.csv", "plot.png", Path(match["report"]).name} <= listed(out)
    assert not (tmp_path / "cache" / "posectl").exists()  # the report went into the folder


def test_an_internal_error_outside_a_results_folder_reports_in_the_cache(tmp_path: Path) -> None:
    process = provoked(tmp_path, "config", ["config"])
    match = the_line(process)
    assert (match["where"], match["kind"]) == ("posectl config", "RuntimeError")
    assert "failing_toml" in the_report(match, tmp_path / "cache" / "posectl")
    assert process.stdout == ""


def test_an_error_importing_the_command_line_is_one_line_and_a_report(tmp_path: Path) -> None:
    """The console command is posectl._entry's main, which imports posectl.cli itself."""
    with (Path(__file__).parents[1] / "pyproject.toml").open("rb") as file:
        assert tomllib.load(file)["project"]["scripts"]["posectl"] == "posectl._entry:main"
    process = provoked(tmp_path, "import", ["config"], [sys.executable, "-m", "posectl._entry"])
    match = the_line(process)
    assert process.stderr.strip() == match[0] and process.stdout == ""
    assert match["where"] == "posectl (importing posectl.cli)"
    assert (match["kind"], match["message"]) == (
        "RuntimeError", "provoked in importing posectl.cli_doctor"
    )  # fmt: skip
    assert "find_spec" in the_report(match, tmp_path / "cache" / "posectl")
    # without the error, the same entry runs the command
    process = provoked(tmp_path, "", ["config"], [sys.executable, "-m", "posectl._entry"])
    assert process.returncode == 0 and "[run]" in process.stdout, process.stderr


def test_a_sweep_worker_reports_its_own_traceback_and_the_sweep_keeps_what_finished(
    tmp_path: Path,
) -> None:
    out = tmp_path / "sweep"
    process = provoked(tmp_path, "sweep", [
        "sweep", "--backend", "kinematic", "--engine", "runs", "--grid", "k1=0.3:0.9:3",
        "--suite", "random:8:1", "--jobs", "2", "--chunk-runs", "2", "--out", str(out),
    ])  # fmt: skip
    match = the_line(process)
    worker = re.fullmatch(r"sweep worker process \(pid (\d+) on .+\)", match["where"])
    assert worker is not None, match["where"]
    assert match["kind"] == "KeyError" and "provoked in _runs_engine" in match["message"]
    text = the_report(match, out)
    assert f"traceback in {match['where']}:" in text  # the worker's own traceback
    assert "in provoking" in text.split("traceback in the command's process")[0]
    # the chunks that finished are written, as on Ctrl-C: at least the first, not all
    kept = rows(out / "runs.csv")
    assert 2 <= len(kept) < 24 and len(kept) % 2 == 0
    info = json.loads((out / "sweep.json").read_text())
    assert info["runs_done"] == len(kept)
    assert info["internal_error"] == f"{match['kind']}: {match['message']}"
    assert {"runs.csv", "points.csv", "report.html", Path(match["report"]).name} <= listed(out)


def test_a_bench_worker_error_keeps_the_traces_that_finished(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    process = provoked(tmp_path, "bench", ["bench", "--backend", "kinematic", "--jobs", "2",
                                           "--traces", "--quiet", "--out", str(out)])  # fmt: skip
    match = the_line(process)
    assert re.fullmatch(r"bench worker process \(pid \d+ on .+\)", match["where"])
    assert (match["kind"], match["message"][:20]) == ("ValueError", "provoked in run_case")
    assert "in provoking" in the_report(match, out)
    # the runs that finished before it (two at least: the fourth run starts after two
    # have ended on two workers) keep their traces, listed, whole
    traces = sorted(name for name in listed(out) if name.startswith("runs/"))
    runs = {name.rsplit("/", 1)[0] for name in traces}
    assert 2 <= len(runs) < 14 and len(traces) == 2 * len(runs)
    for run in runs:
        assert json.loads((out / run / "summary.json").read_text())["reason"] != "error"


def test_a_dask_task_reports_its_own_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    distributed = pytest.importorskip("distributed")
    from posectl.sweep import chunks

    original = chunks._runs_engine

    def failing_on_the_cluster(chunk: Any) -> Any:
        if chunk.index >= 2:
            raise OverflowError(f"provoked in chunk {chunk.index}")
        return original(chunk)

    monkeypatch.setattr(chunks, "_runs_engine", failing_on_the_cluster)
    out = tmp_path / "dask"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        status = main(["sweep", "-q", "--backend", "kinematic", "--engine", "runs", "--grid",
                       "k1=0.3:1.1:3", "--suite", "random:2:2", "--chunk-runs", "1",
                       "--scheduler", cluster.scheduler_address, "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert status == EXIT_INTERNAL and "Traceback" not in err
    lines = [line for line in err.splitlines() if "internal error" in line]
    assert len(lines) == 1, err
    match = LINE.fullmatch(lines[0])
    assert match is not None and match["where"].startswith("Dask task run_chunk (pid ")
    text = the_report(match, out)
    assert "failing_on_the_cluster" in text.split("traceback in the command's process")[0]
    assert len(rows(out / "runs.csv")) >= 2
