"""How long ``--scheduler ADDRESS`` takes to give up on what is not a healthy Dask
scheduler, next to the timeout asked for (``--scheduler-timeout``).

Usage::

    .venv/bin/python benchmarks/scheduler_failures.py [--timeouts 1 5]

For each timeout, :func:`posectl.distributed.connect` against: a TCP server that
accepts and stays silent, one that answers random bytes (seeded), a port where nothing
listens (refused: tried again until the time is up, as Dask does), and a real
``LocalCluster`` scheduler (the connection that succeeds). Wall time of the call and
its ratio to the timeout; the peak memory traced while it ran (Dask alone read an
exabyte length from the random bytes).
"""

from __future__ import annotations

import argparse
import socket
import threading
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

from posectl.distributed import connect
from posectl.errors import ConfigError


def serve(answer: Callable[[socket.socket], None]) -> str:
    """A TCP server on a free port (a daemon thread) answering each connection."""
    listener = socket.create_server(("127.0.0.1", 0))
    kept: list[socket.socket] = []

    def loop() -> None:
        while True:
            connection, _ = listener.accept()
            kept.append(connection)
            answer(connection)

    threading.Thread(target=loop, daemon=True).start()
    return f"tcp://127.0.0.1:{listener.getsockname()[1]}"


def free_port() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{probe.getsockname()[1]}"


def attempt(address: str, timeout_s: float) -> tuple[float, int, str]:
    """Wall time (s), peak traced memory (bytes) and outcome of one connect."""
    tracemalloc.start()
    began = time.perf_counter()
    try:
        connect(address, timeout_s).close()
        outcome = "connected"
    except ConfigError as error:
        outcome = str(error).removeprefix(f"--scheduler {address!r}: ").split(";")[0]
    elapsed = time.perf_counter() - began
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return elapsed, peak, outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timeouts", type=float, nargs="+", default=[1.0, 5.0])
    args = parser.parse_args()
    import distributed

    junk = np.random.default_rng(0).bytes(4096)
    cluster = distributed.LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=0, processes=True, dashboard_address=None
    )
    targets = {
        "silent": serve(lambda connection: None),
        "random bytes": serve(lambda connection: connection.sendall(junk)),
        "refused": free_port(),
        "LocalCluster": cluster.scheduler_address,
    }
    print("| server | timeout | wall time | / timeout | peak memory | outcome |")
    print("|---|---|---|---|---|---|")
    for timeout_s in args.timeouts:
        for name, address in targets.items():
            elapsed, peak, outcome = attempt(address, timeout_s)
            print(f"| {name} | {timeout_s:g} s | {elapsed:.2f} s | {elapsed / timeout_s:.2f} | "
                  f"{peak / 2**20:.1f} MB | {outcome} |")  # fmt: skip
    cluster.close()


if __name__ == "__main__":
    main()
