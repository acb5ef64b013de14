"""Results folders and result files: checked before any work, written whole or not at all.

Every result file (summary, trace, figures, animations, bench tables and reports) is
written through :func:`atomic_path`: to a temporary name in the same folder, renamed
over the final name only when complete. A write that fails (permission, disk full, a
failing encoder) leaves the previous file, if any, untouched, and no 0-byte or half
file.

A results folder is claimed (:meth:`OutputFolder.claim`) before the simulator
starts: the folder is created and tested for writing, locked against a second
posectl command (``.posectl.lock``, an ``flock`` the kernel releases when the holder
dies, so a killed command leaves no stale lock), and its contents checked. posectl
lists every file it writes in ``.posectl-manifest.json``; a folder holding an earlier
result is refused unless ``overwrite``, which removes exactly the files listed there.
A folder holding any file posectl did not write is refused. docs/results.md has the
rules and the exit statuses.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import os
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from ..errors import ConfigError, PosectlError
from ..version import __version__

__all__ = [
    "LOCK",
    "MANIFEST",
    "OutputFolder",
    "ResultFiles",
    "WriteError",
    "atomic_open",
    "atomic_path",
    "cache_folder",
    "commit",
    "os_cause",
    "result_files",
    "temp_path",
    "write_text",
]

LOCK = ".posectl.lock"
"""The lock file of a results folder (held with ``flock`` while a command uses it)."""

MANIFEST = ".posectl-manifest.json"
"""The list of the files posectl wrote into a results folder."""

_TEMP_MARK = ".posectl-tmp-"
"""Part of every temporary name: ``.NAME.posectl-tmp-PID.SUFFIX``."""

_SHOWN = 3
"""How many file names a refusal lists."""


class WriteError(PosectlError):
    """A result file could not be written (exit status 2). The message is one line:
    the file, the cause, and the files that were written."""


def os_cause(exc: BaseException) -> str:
    """The cause of a failed write in a few words ("disk full", "permission denied")."""
    if isinstance(exc, OSError):
        named = {
            errno.ENOSPC: "disk full (no space left on device)",
            errno.EDQUOT: "disk quota exceeded",
            errno.EACCES: "permission denied",
            errno.EPERM: "permission denied",
            errno.EROFS: "read-only file system",
            errno.EFBIG: "file too large",
            errno.ENOENT: "no such folder",
            errno.ENOTDIR: "not a folder",
        }
        if exc.errno in named:
            return named[exc.errno]
        return (exc.strerror or str(exc) or type(exc).__name__).splitlines()[0]
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def temp_path(path: Path) -> Path:
    """A temporary name beside ``path`` with the same suffix (so that matplotlib and
    ffmpeg see the format)."""
    return path.with_name(f".{path.stem}{_TEMP_MARK}{os.getpid()}{path.suffix}")


def commit(temp: Path, path: Path, *, sync: bool = True) -> None:
    """Put the complete file ``temp`` in place of ``path`` (flushed to the disk first
    when ``sync``, so that a full disk is seen here and not later)."""
    if sync:
        fd = os.open(temp, os.O_RDONLY | os.O_CLOEXEC)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    os.replace(temp, path)


@contextlib.contextmanager
def atomic_path(path: Path, *, sync: bool = True) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; renamed to ``path`` when the
    block ends normally, removed when it raises (the exception goes on).

    With ``sync`` the file is flushed to the disk (``fsync``) before the rename, so that
    a full disk is seen here and not later by the file system."""
    temp = temp_path(path)
    try:
        yield temp
        if not temp.is_file():
            raise FileNotFoundError(errno.ENOENT, f"{path.name} was not produced", str(path))
        commit(temp, path, sync=sync)
    except BaseException:
        with contextlib.suppress(OSError):
            temp.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: Path, mode: str = "w", *, sync: bool = True, **kw: Any) -> Iterator[IO[Any]]:
    """``open(path, mode)`` written atomically (see :func:`atomic_path`)."""
    with atomic_path(path, sync=sync) as temp, temp.open(mode, **kw) as stream:
        yield stream


def write_text(path: Path, text: str, *, sync: bool = True) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w", sync=sync, encoding="utf-8") as stream:
        stream.write(text)


def _shown(path: Path) -> str:
    return repr(str(path))


class ResultFiles:
    """Result files written into ``folder``, each atomically: what was written, and what
    could not be and why.

    Parameters
    ----------
    folder : Path
        Where the files go (created when a file is written into it).
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.written: list[Path] = []
        self.missing: dict[Path, str] = {}

    def attempt(self, name: str | Path, write: Callable[[Path], object]) -> bool:
        """Write the file ``folder/name`` with ``write(temporary_path)``; True when it
        was written. A failure of any kind is recorded in :attr:`missing` (the
        previous file, if any, stays as it was)."""
        path = self.folder / name
        try:
            self.prepare()
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as temp:
                write(temp)
        except Exception as exc:
            self.missing[path] = os_cause(exc)
            self._changed()
            return False
        self.missing.pop(path, None)
        if path not in self.written:
            self.written.append(path)
        self._changed()
        return True

    def text(self, name: str | Path, text: str) -> bool:
        """Write a text file (UTF-8); see :meth:`attempt`."""

        return self.attempt(name, lambda temp: temp.write_text(text, encoding="utf-8"))

    def prepare(self) -> None:
        """Make the folder ready for the first file (called before every write)."""

    def fail(self, path: Path, cause: str) -> None:
        """Count ``path`` as missing for ``cause`` (written elsewhere, and failed)."""
        self.missing[path] = cause
        self._changed()

    def record(self, paths: Iterator[Path] | list[Path] | tuple[Path, ...]) -> None:
        """Count files written elsewhere (by a worker process) as written here."""
        for path in paths:
            if path not in self.written:
                self.written.append(path)
        self._changed()

    def missing_names(self) -> dict[str, str]:
        """:attr:`missing` with names relative to the folder (for ``summary.json``)."""
        return {self._relative(path): cause for path, cause in self.missing.items()}

    def _relative(self, path: Path) -> str:
        try:
            return path.relative_to(self.folder).as_posix()
        except ValueError:
            return str(path)

    def failure(self) -> WriteError | None:
        """The one-line error for the files that could not be written, or None."""
        if not self.missing:
            return None
        path, cause = next(iter(self.missing.items()))
        more = len(self.missing) - 1
        also = f" (and {more} more file{'s' if more > 1 else ''})" if more else ""
        written = ", ".join(self._relative(p) for p in self.written[:8]) or "none"
        if len(self.written) > 8:
            written += f", … ({len(self.written)} in all)"
        return WriteError(
            f"cannot write {_shown(path)}: {cause}{also}; files written in "
            f"{_shown(self.folder)}: {written}"
        )

    def check(self) -> None:
        """Raise :meth:`failure` when a file could not be written."""
        error = self.failure()
        if error is not None:
            raise error

    def _changed(self) -> None:
        """Hook: the list of written or missing files changed."""


def result_files(out: ResultFiles | Path) -> ResultFiles:
    """``out`` itself, or a :class:`ResultFiles` writing into the folder ``out``."""
    return out if isinstance(out, ResultFiles) else ResultFiles(Path(out))


def cache_folder() -> Path:
    """Where posectl keeps what is not a result (the sweep engine's compiled loops,
    internal-error reports of commands without a results folder): ``$POSECTL_CACHE``,
    else ``$XDG_CACHE_HOME/posectl``, else ``~/.cache/posectl`` (not created)."""
    chosen = os.environ.get("POSECTL_CACHE", "")
    if chosen:
        return Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # the XDG rule: a relative path is ignored
        base = str(Path.home() / ".cache")
    return Path(base) / "posectl"


def default_run_dir(root: Path = Path("runs")) -> Path:
    """A new timestamped folder name under ``root`` (not created)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    candidate = root / stamp
    index = 1
    while candidate.exists():
        index += 1
        candidate = root / f"{stamp}-{index}"
    return candidate


class OutputFolder(ResultFiles):
    """A results folder this command holds: locked, with a manifest of what it wrote.

    Use :meth:`claim` for a new result, :meth:`update` to add files to an existing
    one (``posectl plot``, ``posectl animate``); :meth:`release` (or the ``with``
    block) gives the folder up.
    """

    def __init__(
        self, folder: Path, kind: str, lock: int, earlier: dict[str, Any], created: Path | None,
        *, replace: bool = False,
    ) -> None:  # fmt: skip
        super().__init__(folder)
        self.kind = kind
        self._created = created
        self._lock: int | None = lock
        # The files of an earlier result: kept and listed (plot, animate add to it), or,
        # with ``replace``, listed until the first file of the new result is written.
        self._kept = {str(name) for name in earlier.get("files", [])}
        self._replace = replace

    # -- claiming ------------------------------------------------------------

    @classmethod
    def claim(
        cls,
        path: str | Path | None,
        *,
        kind: str,
        overwrite: bool = False,
        flag: str = "--out",
    ) -> OutputFolder:
        """Claim ``path`` for a new result of ``kind`` (``run``, ``bench``, ...); None
        claims a new timestamped folder, under ``runs/`` for a run and ``runs/KIND/``
        for the others.

        Raises
        ------
        ConfigError
            The path is empty or not a folder, cannot be created or written, is in
            use by another posectl command, holds an earlier result (without
            ``overwrite``), or holds files posectl did not write.
        """
        if path is None:
            path = default_run_dir(Path("runs") if kind == "run" else Path("runs") / kind)
        folder, created = _folder_of(path, flag)
        try:
            lock = _lock(folder, flag)
        except BaseException:
            _remove_created(folder, created)
            raise
        try:
            _remove_stale_temps(folder)
            manifest = _read_manifest(folder, flag)
            _check_contents(folder, manifest, overwrite, flag)
            # With overwrite, the earlier result goes when the new one writes its first
            # file, not before: a run that cannot start (no simulator) loses nothing.
            claimed = cls(folder, kind, lock, manifest if overwrite else {}, created,
                          replace=overwrite)  # fmt: skip
            claimed._changed()
        except BaseException:
            _unlock(folder, lock)
            _remove_created(folder, created)
            raise
        return claimed

    @classmethod
    def update(cls, path: Path, *, kind: str = "run", flag: str = "run folder") -> OutputFolder:
        """Hold the existing result folder ``path`` to add or replace files in it."""
        folder, _ = _folder_of(path, flag, create=False)
        lock = _lock(folder, flag)
        try:
            _remove_stale_temps(folder)
            manifest = _read_manifest(folder, flag, damaged_ok=True)
        except BaseException:
            _unlock(folder, lock)
            raise
        return cls(folder, str(manifest.get("kind", kind)), lock, manifest, None)

    def release(self) -> None:
        """Give the folder up (the lock file is removed). A folder this command created
        and wrote nothing into (the command failed before: a simulator missing) is
        removed again, with the parents it created."""
        if self._lock is None:
            return
        if not self.written and not self.missing and self._created is not None:
            with contextlib.suppress(OSError):
                (self.folder / MANIFEST).unlink()
        _unlock(self.folder, self._lock)
        self._lock = None
        if not self.written and not self.missing:
            _remove_created(self.folder, self._created)

    def prepare(self) -> None:
        """Remove the earlier result being replaced (``--overwrite``), once."""
        if not self._replace:
            return
        self._replace = False
        _remove_listed(self.folder, {"files": sorted(self._kept)}, "--out")
        self._kept = set()

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def _changed(self) -> None:
        content = {
            "kind": self.kind,
            "version": __version__,
            "updated": datetime.now(UTC).isoformat(timespec="seconds"),
            "files": sorted(
                {self._relative(p) for p in self.written}
                | {name for name in self._kept if (self.folder / name).exists()}
            ),
            "missing": self.missing_names(),
        }
        # Not flushed to the disk each time (it is rewritten after every file); a
        # manifest that cannot be written only makes a later --overwrite refuse.
        with contextlib.suppress(OSError):
            write_text(self.folder / MANIFEST, json.dumps(content, indent=1) + "\n", sync=False)


def _folder_of(path: str | Path, flag: str, *, create: bool = True) -> tuple[Path, Path | None]:
    """The folder, checked (and created); with the topmost folder created, or None."""
    text = str(path)
    if not text.strip():
        raise ConfigError(f"{flag} {text!r}: empty; expected a folder path")
    folder = Path(text)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{flag} {text!r}: exists and is not a folder")
    if not create:
        if not folder.is_dir():
            raise ConfigError(f"{flag} {text!r}: no such folder")
        return folder, None
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {text!r}: cannot create the folder ({os_cause(exc)})") from None
    return folder, (missing[-1] if missing else None)


def _remove_created(folder: Path, created: Path | None) -> None:
    """Remove ``folder`` and its parents up to ``created`` when they are empty."""
    if created is None:
        return
    for path in (folder, *folder.parents):
        try:
            path.rmdir()
        except OSError:
            return
        if path == created:
            return


def _lock(folder: Path, flag: str) -> int:
    """Create and ``flock`` the folder's lock file; also proves the folder writable."""
    where = repr(str(folder))
    for _ in range(5):
        try:
            fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise ConfigError(f"{flag} {where}: not writable ({os_cause(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _read_pid(fd)
            os.close(fd)
            who = f" (pid {holder})" if holder else ""
            raise ConfigError(
                f"{flag} {where}: in use by another posectl command{who}; wait for it to "
                "finish or choose another folder"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(folder / LOCK).st_ino
        except OSError:
            same = False
        if not same:  # the holder removed the file as we opened it: lock the new one
            os.close(fd)
            continue
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            _probe(folder)
        except OSError as exc:
            _unlock(folder, fd)
            raise ConfigError(f"{flag} {where}: not writable ({os_cause(exc)})") from None
        return fd
    raise ConfigError(f"{flag} {where}: in use by another posectl command")


def _probe(folder: Path) -> None:
    """Create and remove a file: the folder really takes new files."""
    probe = folder / f".probe{_TEMP_MARK}{os.getpid()}"
    fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    os.close(fd)
    probe.unlink()


def _read_pid(fd: int) -> int:
    try:
        return int(os.pread(fd, 32, 0).decode().strip() or 0)
    except (OSError, ValueError):
        return 0


def _unlock(folder: Path, fd: int) -> None:
    with contextlib.suppress(OSError):
        if os.fstat(fd).st_ino == os.stat(folder / LOCK).st_ino:
            (folder / LOCK).unlink()
    with contextlib.suppress(OSError):
        os.close(fd)


_RUN_FILES = ("summary.json", "trace.csv", "plot.png", "animation.gif", "animation.mp4")
"""The files of a run folder written before posectl kept a manifest."""


def _unlisted_run(folder: Path) -> dict[str, Any]:
    """A manifest for a run folder from before manifests: nothing but a run's files, and
    a summary.json that posectl wrote (it records posectl's version); else {}."""
    try:
        names = {entry.name for entry in folder.iterdir()} - {LOCK}
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not names <= set(_RUN_FILES) or not isinstance(summary, dict) or "version" not in summary:
        return {}
    return {"kind": "run", "files": sorted(names)}


def _read_manifest(folder: Path, flag: str, *, damaged_ok: bool = False) -> dict[str, Any]:
    path = folder / MANIFEST
    if not path.exists():
        return _unlisted_run(folder)
    try:
        content = json.loads(path.read_text(encoding="utf-8"))
        files = content["files"]
        if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        if damaged_ok:
            return {}
        raise ConfigError(
            f"{flag} {str(folder)!r}: its {MANIFEST} is damaged, so posectl cannot tell its "
            "own files from others; choose another folder"
        ) from None
    return dict(content)


def _ours(name: str) -> bool:
    return name in (LOCK, MANIFEST) or _TEMP_MARK in name


def _unlisted(folder: Path, listed: set[str]) -> list[str]:
    """Files under ``folder`` that are neither listed nor posectl's own bookkeeping
    (stops after a few: a refusal needs only examples)."""
    found: list[str] = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for name in sorted(files):
            relative = (Path(root) / name).relative_to(folder).as_posix()
            if relative not in listed and not _ours(name):
                found.append(relative)
                if len(found) > _SHOWN:
                    return found
    return found


def _names(names: list[str]) -> str:
    shown = ", ".join(names[:_SHOWN])
    return shown + (", …" if len(names) > _SHOWN else "")


def _check_contents(folder: Path, manifest: dict[str, Any], overwrite: bool, flag: str) -> None:
    listed = set(manifest.get("files", []))
    others = _unlisted(folder, listed)
    where = repr(str(folder))
    if others:
        raise ConfigError(
            f"{flag} {where}: holds other files than a posectl result ({_names(others)}); choose "
            "an empty or new folder"
        )
    present = sorted(name for name in listed if (folder / name).exists())
    if present and not overwrite:
        kind = manifest.get("kind", "posectl")
        raise ConfigError(
            f"{flag} {where}: holds an earlier posectl {kind} result ({_names(present)}); "
            "give --overwrite to replace it, or choose another folder"
        )


def _remove_stale_temps(folder: Path) -> None:
    """Remove the temporary files a killed command left in ``folder`` (while this one
    holds the folder's lock no other command writes there, so every one is stale), and
    say so in one note (the ``posectl`` logger's: a command prints it on stderr)."""
    stale: list[str] = []
    for root, _dirs, files in os.walk(folder):
        for name in files:
            if _TEMP_MARK in name:
                path = Path(root) / name
                with contextlib.suppress(OSError):
                    path.unlink()
                    stale.append(path.relative_to(folder).as_posix())
    if stale:
        logging.getLogger(__name__).warning(
            "posectl: note: %r: removed %d temporary file%s left by a command that was "
            "killed (%s)", str(folder), len(stale), "s" if len(stale) > 1 else "",
            _names(sorted(stale)),
        )  # fmt: skip


def _remove_listed(folder: Path, manifest: dict[str, Any], flag: str) -> None:
    """Remove the files the manifest lists, the temporary files of a killed writer, and
    the folders that are empty afterwards."""
    try:
        for name in manifest.get("files", []):
            target = folder / name
            if target.is_file() or target.is_symlink():
                target.unlink()
        for root, _dirs, files in os.walk(folder, topdown=False):
            for name in files:
                if _TEMP_MARK in name:
                    (Path(root) / name).unlink()
            if Path(root) != folder:
                with contextlib.suppress(OSError):
                    Path(root).rmdir()  # only when empty
    except OSError as exc:
        raise ConfigError(
            f"{flag} {str(folder)!r}: cannot remove the earlier result ({os_cause(exc)})"
        ) from None
