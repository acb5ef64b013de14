"""The one settings schema: what a named setting accepts, its unit and its sentence.

A :class:`Setting` describes every setting posectl knows, from the configuration's
sections (:mod:`posectl.config`) to each law's gains (``[control.NAME]``, a controller
of one's own included: :func:`posectl.control.common.gain`) and the cluster's options:
its kind, unit, help, bounds and choices, and the one check of a value against them
(:meth:`Setting.problem`). A settings dataclass declares each field with
:func:`setting_field`, which keeps the Setting in the field's metadata; :func:`settings_of`
reads them back in field order. :func:`finite_number` reads a number from a file's or
an option's text (a cases file's fields, a sweep axis's bounds).

Below the configuration and the controllers (it imports only errors and limits).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

from .errors import ConfigError
from .limits import LIMIT, pose_out_of_range

__all__ = ["Setting", "finite_number", "setting_field", "settings_of"]

KINDS = ("float", "int", "bool", "str", "choice", "pose", "law")
"""Every kind of setting (:attr:`Setting.kind`)."""

_SAID = {"unknown": "unknown; ", "not a number": "not a number; ", "out of range": "out of range; "}
"""The reasons a configuration error names before what is allowed (the others say only
what is allowed: ``expected true or false``)."""


@dataclass(frozen=True, slots=True)
class Setting:
    """What one setting accepts, and what it means.

    Attributes
    ----------
    kind : str
        ``float``, ``int``, ``bool``, ``str``, ``choice``, ``pose``
        (three numbers: x m, y m, yaw degrees) or ``law`` (a built-in law's name, one
        of ``choices``, or a plug-in's spec, checked by ``resolve``).
    unit : str
        Unit shown in help and in ``posectl config`` ("" for none).
    help : str
        One sentence.
    minimum : float or None
        Smallest allowed number.
    exclusive : bool
        True when ``minimum`` itself is not allowed (> instead of >=).
    maximum : float or None
        Largest allowed number (inclusive).
    choices : tuple of str
        Allowed names, for ``choice`` and ``law``.
    resolve : callable or None
        For ``law``: ``resolve(value, label)`` -> the value kept, or a ConfigError
        (:func:`posectl.control.plugins.resolve_law`, which this module sits below).
    """

    kind: str
    unit: str
    help: str
    minimum: float | None = None
    exclusive: bool = False
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    resolve: Callable[[Any, str], Any] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r}: expected one of {', '.join(KINDS)}")

    def allowed(self) -> str:
        """What is allowed, as words for an error message."""
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "law":
            return "one of " + ", ".join(self.choices) + ", FILE.py:Class or package.module:Class"
        if self.kind == "pose":
            return f"x,y,yaw_deg: three numbers (metres, metres, degrees), each within +-{LIMIT:g}"
        if self.kind in ("bool", "str"):
            return {"bool": "true or false", "str": "a string"}[self.kind]
        noun = "an integer" if self.kind == "int" else "a finite number"
        bounds = []
        if self.minimum is not None:
            bounds.append(f"{'>' if self.exclusive else '>='} {self.minimum:g}")
        if self.maximum is not None:
            bounds.append(f"<= {self.maximum:g}")
        return noun + (" " + " and ".join(bounds) if bounds else "")

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is not allowed, or None: ``unknown`` (a choice), ``not a
        string``, ``not true or false``, ``not a number``, ``not an integer``, ``not a
        finite number`` or ``out of range``. Poses and laws are :meth:`check`'s."""
        if self.kind in ("pose", "law"):
            raise TypeError(f"a {self.kind} setting is checked by Setting.check")
        if self.kind == "choice":
            return None if isinstance(value, str) and value in self.choices else "unknown"
        if self.kind == "str":
            return None if isinstance(value, str) else "not a string"
        if self.kind == "bool":
            return None if isinstance(value, bool) else "not true or false"
        if isinstance(value, bool) or not isinstance(value, int | float):
            return "not a number"
        if self.kind == "int" and isinstance(value, float) and not value.is_integer():
            return "not an integer"
        if not math.isfinite(value):
            return "not a finite number"
        too_low = self.minimum is not None and (
            value < self.minimum or (self.exclusive and value == self.minimum)
        )
        if too_low or (self.maximum is not None and value > self.maximum):
            return "out of range"
        return None

    def check(self, value: Any, label: str, typed: str | None = None) -> Any:
        """``value`` converted to this setting's type, or a ConfigError naming ``label``.

        ``typed`` is the text the user typed (on the command line), shown in errors
        instead of the parsed value.
        """
        if self.kind == "law":  # kept canonical: a worker resolves the same spec
            if self.resolve is None:
                raise TypeError("a law setting needs its resolve")
            return self.resolve(value, label)
        if self.kind == "pose":
            return _check_pose(value, label, self)
        why = self.problem(value)
        if why is not None:
            shown = repr(typed) if typed is not None else _show(value)
            raise ConfigError(f"{label} {shown}: {_SAID.get(why, '')}expected {self.allowed()}")
        if self.kind == "int":
            return int(value)
        return float(value) if self.kind == "float" else value


def finite_number(text: str, where: str, what: str) -> float:
    """The finite number written ``text``, or a ConfigError of one line naming ``where``,
    ``what`` and the text (``where: what = 'x' is not a number``; ``... is not a finite
    number`` for nan and inf)."""
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{where}: {what} = {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{where}: {what} = {text.strip()!r} is not a finite number")
    return value


def _show(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "= [" + ", ".join(repr(v) for v in value) + "]"
    return f"= {value!r}"


def _check_pose(value: Any, label: str, setting: Setting) -> tuple[float, float, float]:
    shown = _show(value)
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{label} {shown}: expected {setting.allowed()}")
    if len(value) != 3:
        raise ConfigError(f"{label} {shown}: {len(value)} values; expected {setting.allowed()}")
    numbers = []
    for item in value:
        if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
            raise ConfigError(
                f"{label} {shown}: {item!r} is not a finite number; expected {setting.allowed()}"
            )
        numbers.append(float(item))
    problem = pose_out_of_range(numbers)
    if problem:
        raise ConfigError(f"{label} {shown}: {problem}; expected {setting.allowed()}")
    return numbers[0], numbers[1], numbers[2]


def setting_field(default: Any, kind: str, unit: str, help: str, **limits: Any) -> Any:
    """A dataclass field with its default and its :class:`Setting` (``limits``: the
    Setting's bounds, choices and resolve)."""
    return field(default=default, metadata={"setting": Setting(kind, unit, help, **limits)})


def settings_of(settings_type: type) -> Iterator[tuple[str, Setting, Any]]:
    """``(name, Setting, default)`` of every field of a settings dataclass, in field
    order (default None for a field without one)."""
    for f in fields(settings_type):
        yield f.name, f.metadata["setting"], f.default if f.default is not MISSING else None
