"""Preloaded by the bench's forkserver, and only there: the forkserver dies with the
bench that started it (see :mod:`posectl.bench.hygiene`), then loads the bench so that
each worker starts in milliseconds."""

from __future__ import annotations

from .hygiene import die_with_parent

die_with_parent()

from . import execute as execute  # noqa: E402  (after the death signal is set)
