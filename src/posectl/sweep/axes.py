"""The axes of a sweep: which settings vary, over which values.

An axis is written ``KEY=FIRST:LAST[:COUNT][:log]``:

* ``--grid k1=0.1:1.5:15``: COUNT values from FIRST to LAST, evenly spaced
  (``--grid phi_norm=1:20:8:log``: evenly spaced in the logarithm, FIRST > 0);
* ``--random k3=0.5:5``: one uniform draw per sample (``:log``: log-uniform),
  ``--samples N`` samples seeded by ``--seed``; several random axes are drawn
  together, one point per sample.

KEY is any numeric setting, ``section.key`` or the bare key where it belongs to one
section only (``k1``, ``kinematic.dt``), as ``posectl bench --setting`` names them;
several keys joined by commas share one axis (``--grid k1,k2=0.1:1.5:20`` sets both
to each value: the K of the stability analysis).
The points of a sweep are every combination of the grid axes' values, each crossed
with every random sample (grid axes vary slowest, in the order given).

Every problem (unknown key, a key that is not a number, FIRST > LAST, COUNT < 1, a
value outside the setting's bounds) is a :class:`~posectl.errors.ConfigError` with one
line, raised before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config import Config, setting_of
from ..errors import ConfigError
from ..evaluate.options import resolve_key
from ..schema import finite_number

__all__ = ["Axis", "parse_axes", "parse_axis", "point_count"]

_NUMERIC = ("float", "int")


@dataclass(frozen=True)
class Axis:
    """One setting a sweep varies.

    Attributes
    ----------
    name : str
        The key as written (``k1``, ``kinematic.dt``, ``k1,k2``): the column in the
        results.
    section, key : str
        Where the (first) setting lives in the configuration.
    first, last : float
        The range, in the setting's unit (inclusive).
    count : int
        Values on a grid axis; 0 for a random axis.
    log : bool
        Spaced (or drawn) evenly in the logarithm.
    integer : bool
        The setting takes whole numbers (values are rounded).
    spec : str
        What the user wrote, for messages.
    also : tuple of (str, str)
        Further settings the axis sets to the same value (``k1,k2``).
    """

    name: str
    section: str
    key: str
    first: float
    last: float
    count: int
    log: bool
    integer: bool
    spec: str
    also: tuple[tuple[str, str], ...] = ()

    @property
    def places(self) -> tuple[tuple[str, str], ...]:
        """Every ``(section, key)`` the axis sets."""
        return ((self.section, self.key), *self.also)

    @property
    def random(self) -> bool:
        """True for a ``--random`` axis."""
        return self.count == 0

    @property
    def unit(self) -> str:
        """The setting's unit ("" for none)."""
        return setting_of(self.section, self.key).unit

    def grid(self) -> NDArray[np.float64]:
        """The values of a grid axis, in order."""
        return self.grid_at(np.arange(self.count))

    def grid_at(self, index: NDArray[np.integer[Any]]) -> NDArray[np.float64]:
        """Values ``index`` of a grid axis, each worked out alone: those of
        ``np.linspace(first, last, count)`` (``np.geomspace`` with ``log``), bit for
        bit, without making the other ``count`` values (an axis of 10⁹ values holds
        none)."""
        if self.log:
            low, high = np.log10([self.first, self.last])  # geomspace's logspace
            values = np.power(10.0, _linspace_at(float(low), float(high), self.count, index))
            values[index == 0] = self.first  # as geomspace: exp(log(x)) is not always x
            if self.count > 1:
                values[index == self.count - 1] = self.last
        else:
            values = _linspace_at(self.first, self.last, self.count, index)
        return self._finish(values)

    def draw(self, uniform: NDArray[np.float64]) -> NDArray[np.float64]:
        """Values of a random axis from draws ``uniform`` in [0, 1)."""
        if self.log:
            low, high = math.log(self.first), math.log(self.last)
            values = np.exp(low + (high - low) * uniform)
        else:
            values = self.first + (self.last - self.first) * uniform
        return self._finish(values)

    def _finish(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        values = np.clip(values, self.first, self.last)  # no rounding past the ends
        return np.round(values) if self.integer else values


def _linspace_at(
    first: float, last: float, count: int, index: NDArray[np.integer[Any]]
) -> NDArray[np.float64]:
    """Values ``index`` of ``np.linspace(first, last, count)``, computed as it computes
    them (``index * step + first``, the last value ``last`` exactly)."""
    at = np.asarray(index, dtype=np.float64)
    div, delta = count - 1, last - first
    if div > 0:
        step = delta / div
        values = at / div * delta if step == 0 else at * step
    else:
        values = at * delta
    values = values + first
    if count > 1:
        values[index == count - 1] = last
    return values


def parse_axis(spec: str, option: str, *, random: bool) -> Axis:
    """The axis ``spec`` (``KEY=FIRST:LAST[:COUNT][:log]``) of ``option`` (``--grid``).

    Raises
    ------
    ConfigError
        One line naming the spec and what is allowed.
    """
    where = f"{option} {spec!r}"
    shape = "KEY=FIRST:LAST[:log]" if random else "KEY=FIRST:LAST:COUNT[:log]"
    name, equals, text = spec.partition("=")
    name = name.strip()
    if not equals or not name:
        raise ConfigError(f"{where}: expected {shape}, e.g. {_example(random)}")
    names = [part.strip() for part in name.split(",")]
    places = [resolve_key(part, where) for part in names]
    for part, (section, key) in zip(names, places, strict=True):
        setting = setting_of(section, key)
        if setting.kind not in _NUMERIC:
            raise ConfigError(
                f"{where}: {part} is not a number ({setting.allowed()}); axes vary numbers"
            )
    section, key = places[0]
    setting = setting_of(section, key)
    parts = [part.strip() for part in text.split(":")]
    log = parts[-1].lower() == "log"
    if log:
        parts = parts[:-1]
    if len(parts) != (2 if random else 3):
        raise ConfigError(f"{where}: expected {shape}, e.g. {_example(random)}")
    first, last = finite_number(parts[0], where, "FIRST"), finite_number(parts[1], where, "LAST")
    count = 0 if random else _count(parts[2], where)
    if first > last:
        raise ConfigError(f"{where}: FIRST = {first:g} > LAST = {last:g}; expected FIRST <= LAST")
    if log and first <= 0.0:
        raise ConfigError(f"{where}: log spacing needs FIRST > 0, got {first:g}")
    for part, place in zip(names, places, strict=True):
        each = setting_of(*place)
        for value, what in ((first, "FIRST"), (last, "LAST")):
            try:
                each.check(int(value) if each.kind == "int" else value, part)
            except ConfigError:
                raise ConfigError(
                    f"{where}: {what} = {value:g} is outside {part}'s bounds; expected "
                    f"{each.allowed()}"
                ) from None
        if each.kind == "int" and not (first.is_integer() and last.is_integer()):
            raise ConfigError(
                f"{where}: {part} takes whole numbers; FIRST and LAST must be integers"
            )
    integer = any(setting_of(*place).kind == "int" for place in places)
    axis = Axis(name, section, key, first, last, count, log, integer, spec, tuple(places[1:]))
    if integer and not random:
        _check_distinct(axis, where)
    return axis


_DISTINCT_CHECKED = 1_000_000
"""Grid axes of whole numbers up to this many points have their rounded values checked
one by one (a longer one only against the number of whole values it spans)."""


def _check_distinct(axis: Axis, where: str) -> None:
    """Refuse a grid axis of whole numbers whose rounding makes points alike (``seed=0:1:3``
    would run 0, 0 and 1: a point twice)."""
    span = int(axis.last - axis.first) + 1  # the whole values from FIRST to LAST
    if axis.count > span:
        distinct = span
    elif axis.count <= _DISTINCT_CHECKED:
        distinct = len(np.unique(axis.grid()))
    else:
        return
    if distinct < axis.count:
        raise ConfigError(
            f"{where}: {axis.name} takes whole numbers, and {axis.count} points from "
            f"{axis.first:g} to {axis.last:g} round to {distinct} distinct values; expected "
            f"COUNT <= {distinct}"
        )


def _example(random: bool) -> str:
    return "k3=0.5:5" if random else "k1=0.1:1.5:15"


def _count(text: str, where: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ConfigError(f"{where}: COUNT = {text!r}; expected an integer >= 1")
    return value


def parse_axes(
    grid: Sequence[str], random: Sequence[str], *, samples: int | None = None
) -> tuple[Axis, ...]:
    """Every ``--grid`` and ``--random`` axis; one axis per setting.

    Raises
    ------
    ConfigError
        A bad axis, a setting given twice, ``--samples`` without a random axis or
        a random axis without ``--samples``, or no axis at all.
    """
    axes = [parse_axis(spec, "--grid", random=False) for spec in grid]
    axes += [parse_axis(spec, "--random", random=True) for spec in random]
    seen: dict[tuple[str, str], str] = {}
    for axis in axes:
        for place in axis.places:
            if place in seen:
                raise ConfigError(
                    f"axis {axis.spec!r}: [{place[0]}] {place[1]} is already swept by "
                    f"{seen[place]!r}; give each setting one axis"
                )
            seen[place] = axis.spec
    if not axes:
        raise ConfigError("no axis: give at least one --grid KEY=FIRST:LAST:COUNT or --random")
    if random and samples is None:
        raise ConfigError("--random needs --samples N (how many points to draw)")
    if samples is not None and not random:
        raise ConfigError("--samples needs a --random axis to draw")
    return tuple(axes)


def point_count(axes: Sequence[Axis], samples: int = 0) -> int:
    """How many points :func:`posectl.sweep.points.axis_points` makes, computed without
    making them: the grid axes' counts multiplied, times ``samples`` where there are random
    axes."""
    count = math.prod(axis.count for axis in axes if not axis.random)
    return count * samples if any(axis.random for axis in axes) else count


def point_overrides(axes: Sequence[Axis], values: Sequence[float]) -> dict[str, dict[str, Any]]:
    """``{section: {key: value}}`` setting every axis to its value at one point."""
    out: dict[str, dict[str, Any]] = {}
    for axis, value in zip(axes, values, strict=True):
        for section, key in axis.places:
            out.setdefault(section, {})[key] = int(value) if axis.integer else float(value)
    return out


def point_config(base: Config, axes: Sequence[Axis], values: Sequence[float]) -> Config:
    """``base`` with every axis at its value at one point (checked)."""
    return base.updated(point_overrides(axes, values), source="the sweep's point")
