"""The ``posectl`` console command: :func:`posectl.cli.main`, imported here so that an
exception raised while the command line itself is imported (``posectl.cli`` and every
command module it imports) ends as every internal error does (:mod:`posectl.crash`):
one line, exit status 3 and a report file, no traceback.

The package itself (``posectl/__init__.py``: the config, the jobs, the loop) is imported
before this module, out of its reach."""

from __future__ import annotations

import sys

from .errors import EXIT_INTERNAL, EXIT_INTERRUPTED

__all__ = ["main"]

_WHERE = "posectl (importing posectl.cli)"
"""Where the one line says the error was raised."""


def main() -> int:
    """Run the ``posectl`` command on this process's arguments; returns the exit status."""
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        print("posectl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        print(_import_failed(exc), file=sys.stderr)
        return EXIT_INTERNAL
    return cli_main()


def _import_failed(exc: Exception) -> str:
    """The one line of an internal error raised by the import of the command line; its
    report is written by :func:`posectl.crash.internal_error` when that imports."""
    try:
        from .crash import internal_error
    except Exception:  # the error is below posectl.crash too: the line alone
        message = " ".join(str(exc).split())
        said = f"{type(exc).__qualname__}: {message}" if message else type(exc).__qualname__
        return f"posectl: internal error in {_WHERE}: {said}; no report: posectl.crash failed too"
    return internal_error(exc, _WHERE)


if __name__ == "__main__":
    sys.exit(main())
