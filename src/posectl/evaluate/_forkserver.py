"""Preloaded first by the workers' forkserver, and only there: the forkserver dies with
the command that started it (see :mod:`posectl.evaluate.hygiene`); the modules preloaded
after it are loaded once there, so that each worker starts in milliseconds."""

from __future__ import annotations

from .hygiene import die_with_parent

die_with_parent()
