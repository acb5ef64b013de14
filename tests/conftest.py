"""Shared test settings: hypothesis is deterministic (derandomized) so CI is repeatable;
Ctrl-C reaches the commands the tests start however the suite was started."""

from __future__ import annotations

import os
import signal

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# A suite started in the background of a non-interactive shell (`cmd &` in a script)
# inherits SIGINT ignored, and so would every posectl the Ctrl-C tests start: Python
# keeps an ignored SIGINT ignored. With a handler here, the children start with the
# default disposition (a handler does not survive exec) and take Ctrl-C as a user's.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

settings.register_profile("posectl", derandomize=True, max_examples=200, deadline=None)
settings.load_profile("posectl")
