"""Worker processes that never outlive the bench.

The bench's and the sweep's workers come from a forkserver that the command starts
(:func:`pool_context`, one for both). Killed with
SIGKILL, a process runs no clean-up, so its children must notice on their own: on
Linux each of them asks the kernel (``prctl(PR_SET_PDEATHSIG)``) for SIGKILL when its
parent dies. The forkserver does so when it starts (:mod:`._forkserver`, preloaded
there only), every worker when it starts (:func:`die_with_parent`), so the chain
bench → forkserver → workers comes down at once; the resource tracker then sees its
last pipe close and exits too. Elsewhere (no prctl) a worker polls its parent.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import multiprocessing.context
import os
import signal
import sys
import threading
import time

__all__ = ["die_with_parent", "pool_context"]

_PR_SET_PDEATHSIG = 1
_POLL_S = 1.0


def _prctl_death_signal(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, sig, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_POLL_S)
    os._exit(1)


def die_with_parent() -> None:
    """End this process when its parent dies: SIGKILL from the kernel on Linux, else a
    thread that polls the parent every second."""
    parent = os.getppid()
    if not _prctl_death_signal(signal.SIGKILL):
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if parent == 1 or os.getppid() != parent:  # the parent died before we asked
        os._exit(1)


def pool_context(*preload: str) -> multiprocessing.context.BaseContext:
    """Where worker processes come from: a fresh server process (forkserver) where there
    is one, so that they inherit no threads or simulator handles from this process. The
    server first asks to die with this process (:mod:`._forkserver`), then loads the
    modules ``preload`` once, so that each worker starts in milliseconds. Spawn elsewhere.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([f"{__package__}._forkserver", *preload])
        return context
    return multiprocessing.get_context("spawn")
