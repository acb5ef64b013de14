"""Controllers of one's own: what ``--law SPEC`` names beyond the built-in laws.

A law spec is one of

* a built-in law's name (:data:`~posectl.control.laws.LAWS`: ``lecture``, ``polar``, ...);
* ``PATH.py:Class``: a class in a Python file (imported under a private module name;
  a relative path is taken from the working directory and kept absolute, so that
  workers started elsewhere find the same file);
* ``package.module:Class``: a class in an importable module;
* ``NAME``: a controller that an installed package registers under the entry-point
  group :data:`ENTRY_POINT_GROUP` (its value is ``package.module:Class``).

The class keeps the :class:`~posectl.control.contract.Controller` contract. It is
built as ``Class(setup)``, or as ``Class(setup, gains)`` when it declares a nested
``Gains`` dataclass whose fields are :func:`~posectl.control.common.gain` fields (each
with a default); those gains are the section ``[control.NAME]``, checked against their
units and bounds as the built-in laws' are. NAME is the entry point's name, else the
class's ``name`` attribute, else the class's name in lower case.

:func:`resolve_law` is the one lookup of a law by its spec: the configuration, the
controller's construction and the check all go through it, in every process (a
worker re-resolves the spec it is sent, :attr:`posectl.config.ControlSettings.law`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import keyword
import re
import sys
import traceback
from collections.abc import Callable
from dataclasses import MISSING, dataclass, fields, is_dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from ..errors import ConfigError
from .common import ControlSetup
from .contract import Controller
from .laws import LAWS, Law

__all__ = [
    "ENTRY_POINT_GROUP",
    "NoGains",
    "failure_line",
    "installed_laws",
    "known_law",
    "law_of_class",
    "loaded_law",
    "loaded_laws",
    "resolve_law",
]

ENTRY_POINT_GROUP = "posectl.controllers"
"""The entry-point group under which an installed package names its controllers."""

_NAME = re.compile(r"^[a-z_][a-z0-9_]*$")
_DOTTED = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class NoGains:
    """The gains of a controller that declares none (its section ``[control.NAME]`` is
    empty)."""


_RESOLVED: dict[tuple[str, int], Law] = {}
"""Plug-in laws resolved in this process, by canonical spec and the file's mtime (ns;
0 for a module or an entry point): a file edited since is imported afresh."""

_BY_NAME: dict[str, Law] = {}
"""The plug-in laws resolved in this process by their NAME (section ``control.NAME``)."""


def resolve_law(spec: str, where: str = "--law") -> Law:
    """The law ``spec`` names (see the module's description).

    Parameters
    ----------
    spec : str
        A built-in name, ``PATH.py:Class``, ``package.module:Class`` or an installed
        plug-in's name.
    where : str
        What the spec was given as, to start the error line (``--law``, ``[control] law``).

    Returns
    -------
    Law
        For a plug-in: ``spec`` canonical (a file's path absolute), ``form`` None (no
        compiled kernel: its runs go through ``drive_batch``), no gain warnings.

    Raises
    ------
    ConfigError
        One line naming the spec and what is wrong: an unknown name, a missing file
        or class, an error while importing the file (its type, message and line), a
        class that is not a controller.
    """
    law = LAWS.get(spec)
    if law is not None:
        return law
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(f"{where} {spec!r}: {_expected()}")
    text = spec.strip()
    target, colon, attribute = text.rpartition(":")
    if colon and (target.endswith(".py") or "/" in target or "\\" in target):
        path = Path(target).expanduser().absolute()
        canonical = f"{path}:{attribute}"
        try:
            stamp = path.stat().st_mtime_ns
        except FileNotFoundError:
            raise ConfigError(f"{where} {spec!r}: no such file {str(path)!r}") from None
        except OSError as exc:
            raise ConfigError(f"{where} {spec!r}: cannot read {str(path)!r} ({exc})") from None
        key = (canonical, stamp)
        if key not in _RESOLVED:
            module = _import_file(path, spec, where)
            cls = _class_in(module, attribute, f"{path.name}", spec, where)
            _RESOLVED[key] = _remember(law_of_class(cls, canonical, where=where, typed=spec))
        return _RESOLVED[key]
    if colon:
        if not _DOTTED.match(target):
            raise ConfigError(f"{where} {spec!r}: {target!r} is not a module name; {_expected()}")
        key = (text, 0)
        if key not in _RESOLVED:
            module = _import_module(target, spec, where)
            cls = _class_in(module, attribute, f"module {target}", spec, where)
            _RESOLVED[key] = _remember(law_of_class(cls, text, where=where))
        return _RESOLVED[key]
    installed = installed_laws()
    if text in installed:
        key = (text, 0)
        if key not in _RESOLVED:
            value = installed[text]
            module_name, _, attribute = value.partition(":")
            module = _import_module(module_name, spec, where)
            cls = _class_in(module, attribute, f"module {module_name}", spec, where)
            _RESOLVED[key] = _remember(law_of_class(cls, text, name=text, where=where))
        return _RESOLVED[key]
    raise ConfigError(f"{where} {spec!r}: unknown; {_expected()}")


def installed_laws() -> dict[str, str]:
    """``{NAME: "package.module:Class"}`` of the controllers installed packages register
    under :data:`ENTRY_POINT_GROUP`, built-in names left out."""
    from importlib.metadata import entry_points  # here: importing it costs 0.05-0.1 s

    return {
        ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in LAWS
    }


def loaded_law(name: str) -> Law | None:
    """The plug-in law named ``name`` (its section ``control.NAME``) resolved in this
    process, or None."""
    return _BY_NAME.get(name)


def loaded_laws() -> tuple[Law, ...]:
    """Every plug-in law resolved in this process (the latest of each NAME)."""
    return tuple(_BY_NAME.values())


def known_law(spec: str) -> Law | None:
    """The law ``spec`` names without importing anything: a built-in law, or a plug-in
    already resolved in this process (by its canonical spec), else None (for views of
    results, which never run a user's code)."""
    return LAWS.get(spec) or _BY_SPEC.get(spec)


_BY_SPEC: dict[str, Law] = {}


def _remember(law: Law) -> Law:
    _BY_NAME[law.name] = law
    _BY_SPEC[law.spec] = law
    return law


def _expected() -> str:
    names = [*LAWS, *installed_laws()]
    return (
        f"expected one of {', '.join(names)}, or FILE.py:Class, or package.module:Class "
        "(docs/your-controller.md)"
    )


def _import_file(path: Path, spec: str, where: str) -> ModuleType:
    """The module of the file at ``path``, under a name of its own (one per path)."""
    if path.is_dir() or path.suffix != ".py":
        raise ConfigError(f"{where} {spec!r}: {str(path)!r} is not a Python file (.py)")
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:12]
    name = f"posectl_plugin_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}_{digest}"
    loader_spec = importlib.util.spec_from_file_location(name, path)
    if loader_spec is None or loader_spec.loader is None:
        raise ConfigError(f"{where} {spec!r}: {str(path)!r} cannot be imported")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[name] = module  # dataclasses and pickle look a class's module up here
    try:
        loader_spec.loader.exec_module(module)
    except BaseException as exc:
        sys.modules.pop(name, None)
        if not isinstance(exc, Exception):
            raise
        raise ConfigError(
            f"{where} {spec!r}: importing it failed: {failure_line(exc, path)}"
        ) from None
    return module


def _import_module(module_name: str, spec: str, where: str) -> ModuleType:
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            raise ConfigError(f"{where} {spec!r}: no module named {exc.name!r}") from None
        raise ConfigError(f"{where} {spec!r}: importing it failed: {failure_line(exc)}") from None
    except Exception as exc:
        raise ConfigError(f"{where} {spec!r}: importing it failed: {failure_line(exc)}") from None


def failure_line(exc: BaseException, path: Path | None = None) -> str:
    """``Type: message (file, line N)`` of an exception raised in a user's code: the
    innermost line in ``path`` (the user's file) where there is one, else the innermost
    outside posectl and importlib."""
    where = ""
    if isinstance(exc, SyntaxError) and exc.filename:
        where = f" ({Path(exc.filename).name}, line {exc.lineno})"
        message = exc.msg
    else:
        message = str(exc)
        frames = traceback.extract_tb(exc.__traceback__)
        own = [f for f in frames if path is not None and Path(f.filename) == path]
        outside = [f for f in frames if "importlib" not in f.filename and
                   "posectl" not in Path(f.filename).parts]  # fmt: skip
        chosen = (own or outside or frames)[-1:] if frames else []
        if chosen:
            where = f" ({Path(chosen[0].filename).name}, line {chosen[0].lineno})"
    return f"{type(exc).__name__}: {message}{where}"


def _class_in(module: ModuleType, attribute: str, place: str, spec: str, where: str) -> type:
    if not attribute or not attribute.isidentifier():
        raise ConfigError(
            f"{where} {spec!r}: {attribute!r} is not a class name; expected ...:Class"
        )
    found = getattr(module, attribute, None)
    if found is None:
        classes = sorted(
            name for name, value in vars(module).items()
            if inspect.isclass(value) and value.__module__ == module.__name__
        )  # fmt: skip
        there = f"; it defines {', '.join(classes)}" if classes else ""
        raise ConfigError(f"{where} {spec!r}: no {attribute!r} in {place}{there}")
    if not inspect.isclass(found):
        raise ConfigError(f"{where} {spec!r}: {attribute} is a {type(found).__name__}, not a class")
    return found


def law_of_class(
    cls: type, spec: str, *, name: str = "", where: str = "--law", typed: str = ""
) -> Law:
    """The :class:`Law` of a controller class: its NAME (``name``, else the class's
    ``name`` attribute, else its name in lower case), its gains (its ``Gains``
    dataclass, else :class:`NoGains`), its build (``cls(setup, gains)`` or
    ``cls(setup)``) and its goal region (a ``goal_region`` attribute, else ``circle``);
    ``spec`` is its canonical spec, ``typed`` what the user wrote (for messages).

    Raises
    ------
    ConfigError
        One line: the class lacks ``step`` or ``reset``, its ``Gains`` is not a
        dataclass of ``gain()`` fields with defaults, or its NAME is taken or unusable.
    """
    shown = typed or spec
    missing = [m for m in ("reset", "step") if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(
            f"{where} {shown!r}: {cls.__name__} is not a controller: it has no "
            f"{' or '.join(m + '()' for m in missing)} (the contract: docs/your-controller.md)"
        )
    own = getattr(cls, "name", None)
    law_name = name or (own if isinstance(own, str) and own else cls.__name__.lower())
    if not _NAME.match(law_name) or keyword.iskeyword(law_name):
        raise ConfigError(
            f"{where} {shown!r}: its name {law_name!r} is not usable as the section "
            "[control.NAME]; give the class a `name` of lower-case letters, digits and _"
        )
    if law_name in LAWS:
        raise ConfigError(
            f"{where} {shown!r}: its name {law_name!r} is a built-in law's; give the class "
            "another `name`"
        )
    gains = getattr(cls, "Gains", None)
    if gains is None:
        gains_type: type = NoGains
        build: Callable[[ControlSetup, Any], Controller] = _Build(cls, with_gains=False)
    else:
        gains_type = _checked_gains(gains, cls, shown, where)
        build = _Build(cls, with_gains=True)
    goal_region = getattr(cls, "goal_region", "circle")
    if goal_region not in ("circle", "square"):
        raise ConfigError(
            f"{where} {shown!r}: goal_region {goal_region!r}; expected circle or square"
        )
    summary = (inspect.getdoc(cls) or f"{cls.__name__}, a controller of one's own").split("\n")[0]
    return Law(
        law_name,
        summary,
        gains_type,
        build,
        _no_warnings,
        None,
        None,
        goal_region=goal_region,
        spec=spec,
    )


def _checked_gains(gains: Any, cls: type, shown: str, where: str) -> type:
    """``cls.Gains`` when it is a dataclass whose every field is a ``gain()`` with a
    default; a one-line ConfigError otherwise."""
    if not (inspect.isclass(gains) and is_dataclass(gains)):
        raise ConfigError(
            f"{where} {shown!r}: {cls.__name__}.Gains is not a dataclass; decorate it with "
            "@dataclass(frozen=True) and declare each gain with gain()"
        )
    for f in fields(gains):
        if "setting" not in f.metadata:
            raise ConfigError(
                f"{where} {shown!r}: {cls.__name__}.Gains.{f.name} is not declared with "
                "gain(default, unit, help, minimum=..., maximum=...)"
            )
        if f.default is MISSING and f.default_factory is MISSING:
            raise ConfigError(
                f"{where} {shown!r}: {cls.__name__}.Gains.{f.name} has no default; give one"
            )
    return gains


@dataclass(frozen=True)
class _Build:
    """``cls(setup, gains)``, or ``cls(setup)`` for a class without gains."""

    cls: type
    with_gains: bool

    def __call__(self, setup: ControlSetup, gains: Any) -> Controller:
        made: Controller = self.cls(setup, gains) if self.with_gains else self.cls(setup)
        return made


def _no_warnings(gains: Any, setup: ControlSetup) -> list[str]:
    """A plug-in's gain check: none beyond the bounds of its ``gain()`` fields."""
    return []
