"""The configuration options of the command line, shared by ``posectl run`` and the other
commands and by ``posectl bench`` (:mod:`posectl.bench.command`): each option sets one
``[section] key`` of the configuration, named as in the TOML file.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from .config import Config, load_config, parse_pose_text, setting_of
from .errors import ConfigError
from .schema import Setting

__all__ = [
    "CONFIG_OPTIONS",
    "SCENE_OPTIONS",
    "Option",
    "build_config",
    "cluster_options",
    "config_options",
    "options_of",
]


@dataclass(frozen=True)
class Option:
    """A command-line option that sets ``[section] key`` of the configuration."""

    flag: str
    section: str
    key: str
    metavar: str = ""  # instead of the one the setting's kind gives
    help: str = ""  # instead of the setting's own, where a command means it differently

    @property
    def param(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


CONFIG_OPTIONS = (
    Option("--backend", "run", "backend"),
    Option("--start", "run", "start"),
    Option("--goal", "run", "goal"),
    Option("--time-limit", "run", "time_limit"),
    Option("--seed", "run", "seed"),
    Option("--max-steps", "run", "max_steps"),
    Option("--law", "control", "law"),
    Option("--formulation", "control", "formulation"),
    Option("--k1", "control", "k1"),
    Option("--k2", "control", "k2"),
    Option("--k3", "control", "k3"),
    Option("--e-tol", "control", "e_tol"),
    Option("--yaw-tol", "control", "yaw_tol"),
    Option("--phi-norm", "control", "phi_norm"),
    Option("--projection", "control", "projection"),
    Option("--tolerance", "control", "tolerance"),
    Option("--hysteresis", "control", "hysteresis"),
    Option("--wheel-radius", "robot", "wheel_radius"),
    Option("--half-track", "robot", "half_track"),
    Option("--host", "coppeliasim", "host"),
    Option("--port", "coppeliasim", "port"),
    Option("--robot", "coppeliasim", "robot", "PATH"),
    Option("--left-motor", "coppeliasim", "left_motor", "PATH"),
    Option("--right-motor", "coppeliasim", "right_motor", "PATH"),
    Option("--goal-object", "coppeliasim", "goal_object", "PATH"),
    Option("--connect-timeout", "coppeliasim", "connect_timeout"),
)
"""Options that override one setting each (the same name as in the TOML file)."""

SCENE_OPTIONS = (
    Option("--start", "run", "start", help="where to put the robot (its wheel axle's midpoint)"),
    Option("--goal", "run", "goal", help="where to put the goal object"),
    *(o for o in CONFIG_OPTIONS if o.flag in ("--host", "--port", "--connect-timeout")),
)
"""The options of ``posectl scene``."""


def _help_of(option: Option) -> str:
    setting = setting_of(option.section, option.key)
    default = getattr(getattr(Config(), option.section), option.key)
    if setting.kind == "pose":
        shown = ",".join(f"{v:g}" for v in default)
    else:
        shown = f"{default:g}" if isinstance(default, float) else str(default) or "none"
    unit = f" [{setting.unit}]" if setting.unit else ""
    choices = f" ({' | '.join(setting.choices)})" if setting.choices else ""
    text = option.help or setting.help
    return f"{text}{unit}{choices}. Default {shown} ([{option.section}] {option.key})."


def _metavar(option: Option) -> str:
    if option.metavar:
        return option.metavar
    setting = setting_of(option.section, option.key)
    return {"pose": "X,Y,YAW_DEG", "choice": "NAME", "law": "SPEC", "int": "N", "str": "TEXT"}.get(
        setting.kind, "NUMBER"
    )


def options_of(options: Sequence[Option]) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """A decorator adding ``--config`` and ``options`` to a command."""

    def decorate(command: Callable[..., Any]) -> Callable[..., Any]:
        for option in reversed(options):
            command = click.option(
                option.flag, option.param, default=None, metavar=_metavar(option),
                help=_help_of(option),
            )(command)  # fmt: skip
        return click.option(
            "--config",
            "config_file",
            type=click.Path(path_type=Path, dir_okay=True),
            default=None,
            help="TOML file holding any of these settings (see `posectl config`); the options "
            "given here override it.",
        )(command)

    return decorate


config_options = options_of(CONFIG_OPTIONS)
"""Add ``--config`` and every configuration option to a command."""


def _parse_option(option: Option, text: str) -> Any:
    """The value of one command-line option, checked, or a ConfigError naming the flag."""
    setting = setting_of(option.section, option.key)
    if setting.kind == "pose":
        return list(parse_pose_text(text, option.flag))
    if setting.kind in ("float", "int"):
        return _parse_number(setting, option.flag, text)
    return setting.check(text, option.flag, text)


def _parse_number(setting: Setting, flag: str, text: str) -> Any:
    """The number ``text`` of ``flag``, checked against ``setting``, or a ConfigError."""
    try:
        number: float = float(text)
    except ValueError:
        raise ConfigError(f"{flag} {text!r}: not a number; expected {setting.allowed()}") from None
    if setting.kind == "int" and number.is_integer():
        return setting.check(int(number), flag, text)
    return setting.check(number, flag, text)


def cluster_options(sends: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """A decorator adding ``--scheduler``, ``--scheduler-timeout`` and ``--worker-wait``
    (:mod:`posectl.distributed`) to a command that sends ``sends`` (``the chunks``) to a
    Dask cluster; the two times come as ``scheduler_timeout_s`` and ``worker_wait_s``."""
    from .distributed import (
        SCHEDULER_TIMEOUT,
        SCHEDULER_TIMEOUT_S,
        WORKER_WAIT,
        WORKER_WAIT_S,
        check_address,
    )

    def address(context: click.Context, parameter: click.Parameter, text: str | None) -> Any:
        if text is not None:
            check_address(text)  # a bad address before anything is planned
        return text

    def seconds(setting: Setting, flag: str, default_s: float) -> Any:
        def parse(context: click.Context, parameter: click.Parameter, text: str | None) -> float:
            return default_s if text is None else float(_parse_number(setting, flag, text))

        return parse

    def decorate(command: Callable[..., Any]) -> Callable[..., Any]:
        command = click.option(
            "--worker-wait", "worker_wait_s", default=None, metavar="SECONDS",
            callback=seconds(WORKER_WAIT, "--worker-wait", WORKER_WAIT_S),
            help=f"{WORKER_WAIT.help} Default {WORKER_WAIT_S:g} s.",
        )(command)  # fmt: skip
        command = click.option(
            "--scheduler-timeout", "scheduler_timeout_s", default=None, metavar="SECONDS",
            callback=seconds(SCHEDULER_TIMEOUT, "--scheduler-timeout", SCHEDULER_TIMEOUT_S),
            help=f"{SCHEDULER_TIMEOUT.help} Default {SCHEDULER_TIMEOUT_S:g} s.",
        )(command)  # fmt: skip
        return click.option(
            "--scheduler", default=None, metavar="ADDRESS", callback=address,
            help=f"Send {sends} to the Dask scheduler at ADDRESS (tcp://host:8786) instead "
            "of local processes; needs posectl[dask]. The tasks of a worker that dies run "
            "again on the others (up to 3 deaths a task: the scheduler's "
            "distributed.scheduler.allowed-failures).",
        )(command)  # fmt: skip

    return decorate


def build_config(
    config_file: Path | None, values: dict[str, Any], extra: dict[str, dict[str, Any]] | None = None
) -> Config:
    """The effective configuration: defaults, the file, then the command-line options
    (``--start`` also sets ``[coppeliasim] place_robot``)."""
    overrides: dict[str, dict[str, Any]] = {}
    for option in CONFIG_OPTIONS:
        text = values.get(option.param)
        if text is not None:
            overrides.setdefault(option.section, {})[option.key] = _parse_option(option, text)
    if values.get("start") is not None:
        # A start given explicitly is where the robot must start, on CoppeliaSim too:
        # there it is placed ([coppeliasim] place_robot) instead of left where it stands.
        overrides.setdefault("coppeliasim", {})["place_robot"] = True
    for section, table in (extra or {}).items():
        overrides.setdefault(section, {}).update(table)
    return load_config(config_file, overrides)
