"""``--scheduler`` pointed at something that is not a healthy Dask cluster, over real
sockets: a server that accepts and stays silent, one that answers junk, a real
``LocalCluster`` that loses one worker mid-sweep (the sweep finishes, every run in) or
all of them (the "no Dask worker for N s" line, the ending of an interrupt)."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import tracemalloc
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from posectl.cli import main
from posectl.errors import ConfigError

distributed = pytest.importorskip("distributed")

POSECTL = [sys.executable, "-m", "posectl.cli"]
SWEEP = ["sweep", "--backend", "kinematic", "--engine", "runs", "--grid", "k1=0.3:1.1:3",
         "--suite", "random:2:2", "--time-limit", "2", "--chunk-runs", "1",
         "--no-plots"]  # fmt: skip
# --traces: each case a run of its own, sent to the cluster (without paths and traces the
# bench runs a kinematic setting's cases here, at once, in the compiled executor)
BENCH = ["bench", "--backend", "kinematic", "--suite", "random:4:2", "--time-limit", "2",
         "--no-plots", "--traces"]  # fmt: skip
COMMANDS = {"sweep": SWEEP, "bench": BENCH}
PATIENCE_S = 240.0
"""A bound on what must end (a hang fails the test instead of stalling the suite)."""


@contextlib.contextmanager
def _server(answer: Callable[[socket.socket], None]) -> Iterator[str]:
    """A TCP server on a free port of 127.0.0.1 that calls ``answer`` on every connection
    it accepts (and keeps it open until the end); its ``tcp://`` address."""
    listener = socket.create_server(("127.0.0.1", 0))
    accepted: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        listener.settimeout(0.1)
        while not stop.is_set():
            try:
                connection, _ = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            accepted.append(connection)
            with contextlib.suppress(OSError):  # the client hung up first
                answer(connection)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        listener.close()
        for connection in accepted:
            connection.close()


def _within(seconds: float, job: Callable[[], Any]) -> Any:
    """``job()``, failing the test when it has not returned after ``seconds``."""
    outcome: list[Any] = []
    thread = threading.Thread(target=lambda: outcome.append(job()), daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still running after {seconds} s"
    return outcome[0]


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _rng_bytes(count: int) -> bytes:
    return np.random.default_rng(0).bytes(count)


@pytest.mark.parametrize("command", ["sweep", "bench"])
def test_a_server_that_stays_silent_ends_within_the_timeout(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with _server(lambda connection: None) as address:
        status = _within(PATIENCE_S, lambda: main([
            *COMMANDS[command], "--scheduler", address, "--scheduler-timeout", "0.5",
            "--out", str(tmp_path / "out")]))  # fmt: skip
    line = _one_line(capsys.readouterr().err)
    assert status == 2
    assert line.startswith(f"posectl: error: --scheduler {address!r}: accepted the connection")
    assert "no Dask handshake in 0.5 s" in line


@pytest.mark.parametrize(
    "junk",
    [
        _rng_bytes(4096),  # random bytes: Dask read an exabyte length from them
        b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n",
        b"SSH-2.0-OpenSSH_9.6\r\n",
        struct.pack("Q", 2**30),  # a gigabyte announced, then silence
        struct.pack("Q", 48) + _rng_bytes(48),  # a handshake's size, not its contents
        struct.pack("QQQ", 24, 2**62, 5) + _rng_bytes(8),  # more frames than bytes
        struct.pack("QQQ", 24, 1, 2**40) + _rng_bytes(8),  # a frame longer than the bytes
        b"\x05\x00",  # a few bytes, then the connection closed
    ],
    ids=["random", "http", "ssh", "gigabyte", "sized-junk", "frames", "frame-length", "cut"],
)
def test_a_server_that_answers_junk_is_one_line(
    junk: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def answer(connection: socket.socket) -> None:
        connection.sendall(junk)
        if junk == b"\x05\x00":
            connection.shutdown(socket.SHUT_WR)

    with _server(answer) as address:
        tracemalloc.start()
        try:
            status = _within(PATIENCE_S, lambda: main([
                *SWEEP, "--scheduler", address, "--scheduler-timeout", "3",
                "--out", str(tmp_path / "out")]))  # fmt: skip
            peak_bytes = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    line = _one_line(capsys.readouterr().err)
    assert status == 2 and line.startswith(f"posectl: error: --scheduler {address!r}: ")
    assert "not a Dask handshake" in line or "cut Dask handshake" in line, line
    assert peak_bytes < 200 * 2**20  # nothing of the size announced was allocated
    assert not (tmp_path / "out" / "runs.csv").exists()


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--scheduler-timeout", "0"),
        ("--scheduler-timeout", "-1"),
        ("--scheduler-timeout", "nan"),
        ("--scheduler-timeout", "soon"),
        ("--worker-wait", "inf"),
        ("--worker-wait", "0"),
        ("--scheduler", "http://127.0.0.1:8786"),
        ("--scheduler", "tcp://127.0.0.1:port"),
        ("--scheduler", "tcp://127.0.0.1"),
    ],
)
@pytest.mark.parametrize("command", ["sweep", "bench"])
def test_bad_cluster_options_are_one_line(
    command: str, flag: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scheduler = [] if flag == "--scheduler" else ["--scheduler", "tcp://127.0.0.1:9"]
    status = main([*COMMANDS[command], *scheduler, flag, value, "--out", str(tmp_path / "o")])
    line = _one_line(capsys.readouterr().err)
    assert status == 2 and line.startswith(f"posectl: error: {flag} {value!r}"), line
    assert not (tmp_path / "o").exists()  # refused before anything was planned or claimed


def test_the_library_refuses_a_bad_timeout() -> None:
    from posectl.distributed import connect

    with pytest.raises(ConfigError, match=r"--scheduler-timeout = -2.0: out of range"):
        connect("tcp://127.0.0.1:9", -2.0)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


@contextlib.contextmanager
def _cluster() -> Iterator[tuple[Any, Any]]:
    """A 2-worker LocalCluster of processes (each a nanny's child) and a client of it."""
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        with distributed.Client(cluster) as client:
            yield cluster, client
    finally:
        # dask 2024.1 (the lower bound) gives a nanny 5 s to join a restarted worker at
        # close and raises TimeoutError when a loaded machine takes longer; the test's
        # assertions have run by then, and the processes end with the test process
        with contextlib.suppress(TimeoutError):
            cluster.close()


def _busy_worker(client: Any, started: subprocess.Popen[str]) -> str:
    """The address of a worker running a task of the command ``started`` (polled on the
    scheduler until one is)."""
    deadline = time.monotonic() + PATIENCE_S
    while time.monotonic() < deadline:
        assert started.poll() is None, started.communicate()
        busy = [worker for worker, keys in client.processing().items() if keys]
        if busy:
            return str(busy[0])
        time.sleep(0.05)
    raise AssertionError("no task of the command ever ran on the cluster")


def _start(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen([*POSECTL, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip


def _end(started: subprocess.Popen[str]) -> tuple[int, str]:
    try:
        _, err = started.communicate(timeout=PATIENCE_S)
    except subprocess.TimeoutExpired:
        os.killpg(started.pid, signal.SIGKILL)
        started.communicate()
        raise AssertionError(f"the command still ran after {PATIENCE_S} s") from None
    return started.returncode, err


def test_a_sweep_that_loses_a_worker_finishes_every_run(tmp_path: Path) -> None:
    from posectl import load_config
    from posectl.bench import resolve_suite
    from posectl.evaluate.metrics import MACHINE_DEPENDENT
    from posectl.sweep import plan_sweep, run_sweep

    with _cluster() as (_, client):
        started = _start([*SWEEP, "-q", "--scheduler", client.scheduler.address,
                          "--out", str(tmp_path / "dask")])  # fmt: skip
        busy = _busy_worker(client, started)
        os.kill(client.run(os.getpid)[busy], signal.SIGKILL)  # its task runs again elsewhere
        status, err = _end(started)
    assert status in (0, 1), err
    assert "Traceback" not in err and "distributed." not in err, err
    info = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert (info["runs_done"], info["interrupted"]) == (6, False)
    base = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 2.0}})
    plan = plan_sweep(base, resolve_suite("random:2:2"), grid=["k1=0.3:1.1:3"],
                      engine="runs", chunk_runs=1)  # fmt: skip
    run_sweep(plan, tmp_path / "here", jobs=1, plots=False)

    def stable(path: Path) -> list[dict[str, str]]:
        return [{k: v for k, v in row.items() if k not in MACHINE_DEPENDENT}
                for row in _rows(path)]  # fmt: skip

    assert stable(tmp_path / "dask" / "runs.csv") == stable(tmp_path / "here" / "runs.csv")


@pytest.mark.parametrize("command", ["sweep", "bench"])
def test_with_no_worker_left_the_command_ends_as_interrupted(command: str, tmp_path: Path) -> None:
    with _cluster() as (cluster, client):
        address = client.scheduler.address
        out = tmp_path / "out"
        started = _start([*COMMANDS[command], "-q", "--scheduler", address,
                          "--worker-wait", "1", "--out", str(out)])  # fmt: skip
        _busy_worker(client, started)
        pids = client.run(os.getpid)
        for nanny in cluster.workers.values():
            nanny.close_gracefully()  # no new worker in place of the one killed
        for pid in pids.values():
            os.kill(pid, signal.SIGKILL)
        status, err = _end(started)
    lines = err.strip().splitlines()
    assert status == 130, err
    assert "Traceback" not in err and "distributed." not in err, err
    assert f"posectl: warning: no Dask worker at {address}; waiting up to 1 s" in lines[0]
    assert lines[-1].startswith(f"posectl: no Dask worker for 1 s at {address}"), err
    if command == "sweep":
        info = json.loads((out / "sweep.json").read_text())
        assert info["interrupted"] and info["runs_done"] < 6
        assert len(_rows(out / "runs.csv")) == info["runs_done"]
        assert lines[-1].endswith(f"{info['runs_done']} of 6 runs finished and are written "
                                  f"to {out}")  # fmt: skip


def test_a_task_whose_workers_die_ends_the_job_as_interrupted() -> None:
    import dask

    from posectl.distributed import ClusterLost, run_on_cluster

    # the scheduler's own setting (3 by default): its first worker death ends the task
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        _cluster() as (_, client),
        pytest.raises(ClusterLost, match=r"was running on 1 worker that died"),
    ):
        run_on_cluster(client, os._exit, [3], lambda item, result: None, window=1)


def test_a_lost_scheduler_ends_the_job_as_interrupted(tmp_path: Path) -> None:
    from posectl.distributed import ClusterLost, run_on_cluster

    file = tmp_path / "scheduler.json"
    dask_cli = [sys.executable, "-m", "dask"]
    where = ["--scheduler-file", str(file), "--no-dashboard"]
    scheduler = subprocess.Popen([*dask_cli, "scheduler", *where, "--port", "0"],
                                 stderr=subprocess.DEVNULL)  # fmt: skip
    worker = subprocess.Popen([*dask_cli, "worker", *where, "--nthreads", "1", "--no-nanny"],
                              stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        with distributed.Client(scheduler_file=str(file), timeout=PATIENCE_S) as client:
            client.wait_for_workers(1, timeout=PATIENCE_S)
            results: list[int] = []

            def items() -> Iterator[int]:
                yield -1
                scheduler.kill()  # after the first result: the next task has no scheduler
                scheduler.wait()
                yield -2

            with pytest.raises(ClusterLost, match="lost the Dask scheduler at tcp://"):
                run_on_cluster(client, abs, items(), lambda item, result: results.append(result),
                               window=1, worker_wait_s=PATIENCE_S)  # fmt: skip
            assert results == [1]
    finally:
        for process in (scheduler, worker):
            process.kill()
            process.wait()


def test_a_cluster_of_one_thread_is_said_in_the_singular(tmp_path: Path) -> None:
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        status = main([*SWEEP, "-q", "--scheduler", cluster.scheduler_address,
                       "--out", str(tmp_path / "o")])  # fmt: skip
    assert status in (0, 1)
    where = json.loads((tmp_path / "o" / "sweep.json").read_text())["where"]
    assert where == f"Dask cluster {cluster.scheduler_address} (1 thread)", where
