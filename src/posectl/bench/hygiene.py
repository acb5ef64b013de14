"""Worker processes that never outlive the bench.

The bench's workers come from a forkserver that the bench starts. Killed with
SIGKILL, a process runs no clean-up, so its children must notice on their own: on
Linux each of them asks the kernel (``prctl(PR_SET_PDEATHSIG)``) for SIGKILL when its
parent dies. The forkserver does so when it starts (:mod:`._forkserver`, preloaded
there only), every worker when it starts (:func:`die_with_parent`), so the chain
bench → forkserver → workers comes down at once; the resource tracker then sees its
last pipe close and exits too. Elsewhere (no prctl) a worker polls its parent.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["die_with_parent"]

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
