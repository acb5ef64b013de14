"""The settings a bench compares, each from a config file or a short spec.

A setting spec is one of

* a TOML config file, ``PATH.toml`` (anything ending in ``.toml``), as
  ``posectl config`` writes it; its label is the file's stem;
* ``NAME``: a value of a setting that takes a name, for the named variants
  ``pinv`` / ``ik`` (formulation), ``bearing`` / ``heading`` (projection),
  ``latched`` / ``square`` (tolerance), ``kinematic`` / ``mujoco`` /
  ``coppeliasim`` (backend); see :func:`named_variants`;
* ``KEY=VALUE``: any one setting, ``section.key=value`` or just ``key=value`` when
  the key belongs to one section only (``k1=0.8``, ``kinematic.dt=0.02``); the value
  is read as in TOML (``true``, ``[1, 2, 0]``; a bare word is a string);
* ``defaults``: the base configuration unchanged;
* several of these joined by ``+`` (``heading+k1=1.2``), applied left to right.

Each setting's configuration is layered as: the defaults, then ``--config FILE``,
then the setting, then the command-line options (which therefore apply to every
setting alike; ``posectl bench --backend mujoco --setting a.toml --setting b.toml``
runs both files on MuJoCo even when they name another backend).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import Config, known_sections, read_toml, section_settings, short_section
from ..errors import ConfigError
from ..evaluate.options import resolve_key

__all__ = [
    "BASE_LABEL",
    "BenchSetting",
    "differences",
    "identical_settings",
    "named_variants",
    "parse_setting",
    "parse_settings",
]

BASE_LABEL = "defaults"
"""The spec (and label) of the base configuration unchanged; the one setting run
when none is given."""

_JOIN = "+"
_ABSENT = object()


@dataclass(frozen=True)
class BenchSetting:
    """One configuration under comparison.

    Attributes
    ----------
    label : str
        Unique short name: the column heading in the reports.
    spec : str
        What the user wrote (``--setting``).
    config : Config
        The effective configuration; the bench sets ``[run] start`` and ``goal``
        from each case.
    """

    label: str
    spec: str
    config: Config


def named_variants() -> dict[str, tuple[str, str]]:
    """``{NAME: (section, key)}`` of every value of a setting that takes a name.

    Built from the configuration's own choice settings, so a new formulation or
    backend becomes a named variant by itself. A name that two settings share is
    left out (spell it ``key=NAME``).
    """
    seen: dict[str, list[tuple[str, str]]] = {}
    for section in known_sections():
        for key, setting, _ in section_settings(section):
            if setting.kind in ("choice", "law"):
                for choice in setting.choices:
                    seen.setdefault(choice, []).append((section, key))
    return {name: places[0] for name, places in seen.items() if len(places) == 1}


def _value(text: str) -> Any:
    """A ``KEY=VALUE`` value read as TOML; a bare word that is not TOML stays a string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def _part(part: str, spec: str) -> dict[str, dict[str, Any]]:
    """The ``{section: {key: value}}`` one ``+``-separated part of a spec stands for."""
    where = f"--setting {spec!r}"
    if part == BASE_LABEL:
        return {}
    if "=" in part:
        name, _, text = part.partition("=")
        name, text = name.strip(), text.strip()
        if "." in name:  # Config.updated names a bad section or key itself
            section, _, key = name.rpartition(".")  # control.polar.k_rho: [control.polar]
            section = short_section(section)
        else:
            section, key = resolve_key(name, where)
        if (section, key) in (("run", "start"), ("run", "goal")):
            raise ConfigError(
                f"{where}: [run] {key} is set by each case of the suite, so it would do "
                "nothing; give the cases with --cases FILE instead"
            )
        return {section: {key: _value(text)}}
    variants = named_variants()
    if part in variants:
        section, key = variants[part]
        return {section: {key: part}}
    raise ConfigError(
        f"{where}: {part!r} is not a .toml file, a KEY=VALUE or a named variant; expected "
        + ", ".join([BASE_LABEL, *variants])
    )


def parse_setting(
    spec: str, base: Config, forced: Mapping[str, Mapping[str, Any]] | None = None
) -> BenchSetting:
    """The setting ``spec`` stands for, layered on ``base``.

    Parameters
    ----------
    spec : str
        See the module's description.
    base : Config
        The defaults and ``--config FILE``.
    forced : mapping or None
        ``{section: {key: value}}`` applied last (the command-line options).

    Raises
    ------
    ConfigError
        One line for an unknown name or key, a bad value, a bad file.
    """
    text = spec.strip()
    if not text:
        raise ConfigError("--setting '': empty; expected a .toml file, KEY=VALUE or a name")
    if text.lower().endswith(".toml"):
        path = Path(text)
        config = base.updated(read_toml(path), source=str(path))
        label = path.stem
    else:
        config = base
        for part in text.split(_JOIN):
            config = config.updated(_part(part.strip(), spec), source=f"--setting {spec!r}")
        label = text
    if forced:
        config = config.updated(forced)
    return BenchSetting(label, spec, config)


def parse_settings(
    specs: Sequence[str], base: Config, forced: Mapping[str, Mapping[str, Any]] | None = None
) -> list[BenchSetting]:
    """The settings of every spec (``defaults`` alone when none is given); labels must be
    unique."""
    settings = [parse_setting(spec, base, forced) for spec in (specs or [BASE_LABEL])]
    labels: dict[str, str] = {}
    for setting in settings:
        if setting.label in labels:
            raise ConfigError(
                f"--setting {setting.spec!r}: its label {setting.label!r} is taken by "
                f"--setting {labels[setting.label]!r}; rename one file or drop the repeat"
            )
        labels[setting.label] = setting.spec
    return settings


def identical_settings(settings: Sequence[BenchSetting]) -> list[tuple[str, str]]:
    """Pairs of labels whose configurations are the same (a command-line option may have
    overridden what told them apart)."""
    pairs = []
    for index, first in enumerate(settings):
        for second in settings[index + 1 :]:
            if first.config == second.config:
                pairs.append((first.label, second.label))
    return pairs


def differences(config: Config, base: Config | None = None) -> dict[str, Any]:
    """``{"section.key": value}`` of the settings of ``config`` that differ from ``base``
    (the defaults), leaving out start and goal, which the cases set."""
    reference = (base or Config()).to_dict()
    out: dict[str, Any] = {}
    for section, table in config.to_dict().items():
        for key, value in table.items():
            if section == "run" and key in ("start", "goal"):
                continue
            if reference.get(section, {}).get(key, _ABSENT) != value:
                out[f"{section}.{key}"] = value
    return out
