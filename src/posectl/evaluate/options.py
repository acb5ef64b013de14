"""The options that the bench and the sweep share: configuration options given on the
command line, and setting names (``k1``, ``kinematic.dt``) resolved to their section."""

from __future__ import annotations

from typing import Any

from ..config import known_sections, section_settings, short_section
from ..errors import ConfigError
from ..options import CONFIG_OPTIONS, build_config

__all__ = ["command_line_overrides", "resolve_key"]


def command_line_overrides(values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{section: {key: value}}`` of the configuration options given on the command
    line, each checked as ``build_config`` checks it (one-line errors naming the flag)."""

    overrides: dict[str, dict[str, Any]] = {}
    for option in CONFIG_OPTIONS:
        if values.get(option.param) is None:
            continue
        value = getattr(getattr(build_config(None, {option.param: values[option.param]}),
                                option.section), option.key)  # fmt: skip
        overrides.setdefault(option.section, {})[option.key] = (
            list(value) if isinstance(value, tuple) else value
        )
    return overrides


def _keys() -> dict[str, list[str]]:
    """``{key: [sections holding it]}`` over the whole configuration."""
    keys: dict[str, list[str]] = {}
    for section in known_sections():
        for key, _, _ in section_settings(section):
            keys.setdefault(key, []).append(section)
    return keys


def resolve_key(name: str, where: str) -> tuple[str, str]:
    """``(section, key)`` of the setting ``name`` (``section.key``, ``NAME.key`` for a
    law's ``[control.NAME]``, or a key that belongs to one section only); a one-line
    ConfigError starting with ``where`` otherwise."""
    if "." in name:
        section, _, key = name.rpartition(".")  # control.polar.k_rho: [control.polar]
        section = short_section(section)
        if (section, key) in {(s, k) for k, sections in _keys().items() for s in sections}:
            return section, key
        raise ConfigError(f"{where}: unknown setting {name!r}; see `posectl config`")
    sections = _keys().get(name, [])
    if not sections:
        raise ConfigError(f"{where}: unknown setting {name!r}; see `posectl config`")
    if len(sections) > 1:
        raise ConfigError(
            f"{where}: {name!r} is in several sections ("
            + ", ".join(sections)
            + f"); write section.{name}=VALUE"
        )
    return sections[0], name
