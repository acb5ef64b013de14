"""The effective configuration: defaults, then a TOML file, then the command line.

Every setting lives in one section of :class:`Config`, carries its unit and a check,
and has the same name in the TOML file (``[control] k1 = 0.5``) and on the command
line (``--k1 0.5``). This is the user's edge: lengths in metres, angles in
**degrees**, times in seconds; the library converts to radians where it uses them.

Bad values raise :class:`posectl.errors.ConfigError` with one line that names the
value, where it came from and what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from .control.fastest import FastestGains
from .control.graceful import GracefulGains
from .control.laws import LAWS, Law
from .control.lecture import FORMULATIONS, PROJECTIONS, TOLERANCES
from .control.plugins import loaded_law, loaded_laws, resolve_law
from .control.polar import PolarGains
from .control.rtr import RtrGains
from .errors import ConfigError
from .geometry import Pose
from .limits import LIMIT, MAX_STEPS, pose_out_of_range
from .robot import P3DX, DiffDriveRobot
from .schema import Setting, setting_field, settings_of

__all__ = [
    "BACKEND_MODULES",
    "BACKEND_NAMES",
    "Config",
    "ControlSettings",
    "CoppeliaSimSettings",
    "KinematicSettings",
    "MujocoSettings",
    "RobotSettings",
    "RunSettings",
    "Setting",
    "known_sections",
    "load_config",
]

BACKEND_MODULES = {
    "mujoco": "posectl.backends.mujoco",
    "kinematic": "posectl.backends.kinematic",
    "coppeliasim": "posectl.backends.coppeliasim",
}
"""The backends by name (``--backend``; the first is the default) and their modules
(:func:`posectl.backends.make_backend` imports one only when it is asked for)."""

BACKEND_NAMES = tuple(BACKEND_MODULES)
"""The backends ``--backend`` accepts; the first is the default."""

LAW_NAMES = tuple(LAWS)
"""The controllers ``--law`` accepts; the first (the lecture's law) is the default."""


def parse_pose_text(text: str, label: str) -> tuple[float, float, float]:
    """Parse the command line's ``x,y,yaw_deg`` into three finite numbers."""
    parts = [part.strip() for part in text.split(",")]
    allowed = _POSE.allowed()
    if len(parts) != 3:
        raise ConfigError(f"{label} {text!r}: {len(parts)} values; expected {allowed}")
    numbers = []
    for part in parts:
        try:
            number = float(part)
        except ValueError:
            raise ConfigError(
                f"{label} {text!r}: {part!r} is not a number; expected {allowed}"
            ) from None
        if not math.isfinite(number):
            raise ConfigError(f"{label} {text!r}: {part!r} is not finite; expected {allowed}")
        numbers.append(number)
    problem = pose_out_of_range(numbers)
    if problem:
        raise ConfigError(f"{label} {text!r}: {problem}; expected {allowed}")
    return numbers[0], numbers[1], numbers[2]


_POSE = Setting("pose", "m, m, deg", "")


def _law_spec(value: Any, label: str) -> str:
    """The canonical spec of law ``value`` (a worker resolves the same), or a ConfigError."""
    return resolve_law(value, label).spec


def _positive(default: float, unit: str, help: str) -> Any:
    return setting_field(default, "float", unit, help, minimum=0.0, exclusive=True, maximum=LIMIT)


def _nonnegative(default: float, unit: str, help: str) -> Any:
    return setting_field(default, "float", unit, help, minimum=0.0, maximum=LIMIT)


@dataclass(frozen=True)
class RunSettings:
    """What to run: backend, start and goal, limits."""

    backend: str = setting_field(
        "mujoco", "choice", "", "simulator to drive", choices=BACKEND_NAMES
    )
    start: tuple[float, float, float] = setting_field(
        (0.0, 0.0, 0.0),
        "pose",
        "m, m, deg",
        "start pose x, y, yaw (CoppeliaSim: only with [coppeliasim] place_robot, which "
        "--start sets)",
    )
    goal: tuple[float, float, float] = setting_field(
        (2.0, 1.0, 90.0), "pose", "m, m, deg", "goal pose x, y, yaw"
    )
    time_limit: float = _positive(120.0, "s", "simulated time after which the run ends (timeout)")
    diverge_factor: float = setting_field(
        3.0,
        "float",
        "",
        "the run has diverged when the distance grows past this factor "
        "times the start distance plus 1 m; 0 disables divergence detection",
        minimum=0.0,
        maximum=LIMIT,
    )
    stall_time: float = _nonnegative(
        15.0,
        "s",
        "the run has diverged after this long translating without getting closer; 0 disables",
    )
    realtime: bool = setting_field(
        False, "bool", "", "pace an embedded simulator to the wall clock, for watching"
    )
    seed: int = setting_field(0, "int", "", "seed of every random draw (noise)", minimum=0)
    max_steps: int = setting_field(
        MAX_STEPS, "int", "", "most control steps a run may take: a time_limit / dt above it "
        "is refused (raise it to run longer)", minimum=1, maximum=1e9,
    )  # fmt: skip


@dataclass(frozen=True)
class ControlSettings:
    """The pose control system: the handout's gains and the decisions it leaves open;
    ``law`` picks another controller, whose gains are its own section
    ``[control.NAME]`` (e_tol, yaw_tol and phi_norm apply to every law)."""

    k1: float = _positive(0.5, "1/s", "position gain on e_x (K1)")
    k2: float = _positive(0.5, "1/s", "position gain on e_y (K2)")
    k3: float = _positive(1.5, "1/s", "final heading gain on e_yaw (K3)")
    e_tol: float = _positive(0.02, "m", "position tolerance: half-width of the square (e_tol)")
    yaw_tol: float = setting_field(
        1.0,
        "float",
        "deg",
        "heading tolerance that ends the run once inside e_tol",
        minimum=0.0,
        exclusive=True,
        maximum=180.0,
    )
    phi_norm: float = _positive(10.0, "rad/s", "wheel speed limit of the normalization (phi_norm)")
    formulation: str = setting_field(
        "pinv",
        "choice",
        "",
        "velocity generator: pinv = formulation 1 (3x2 pseudo-inverse "
        "to wheel speeds), ik = formulation 2 ((v, omega) then inverse kinematics)",
        choices=tuple(FORMULATIONS),
    )
    projection: str = setting_field(
        "bearing",
        "choice",
        "",
        "angle of the generator's matrices: bearing = theta to the "
        "goal (literal), heading = the robot's own heading",
        choices=PROJECTIONS,
    )
    tolerance: str = setting_field(
        "latched",
        "choice",
        "",
        "regime decision: square = the handout's square each step "
        "(literal), latched = stay rotating once inside, until the error leaves "
        "e_tol + hysteresis",
        choices=TOLERANCES,
    )
    hysteresis: float = _nonnegative(
        0.01, "m", "band past e_tol that ends the latched rotate regime"
    )
    law: str = setting_field(
        "lecture",
        "law",
        "",
        "pose controller: lecture = the handout's law; polar, graceful, rtr, fastest "
        "(docs/controllers.md), gains in [control.NAME]; or one's own, FILE.py:Class, "
        "package.module:Class or an installed plug-in's name (docs/your-controller.md)",
        choices=LAW_NAMES,
        resolve=_law_spec,
    )


@dataclass(frozen=True)
class RobotSettings:
    """The robot description (Pioneer P3DX by default)."""

    wheel_radius: float = _positive(P3DX.wheel_radius, "m", "wheel radius R")
    half_track: float = _positive(
        P3DX.half_track, "m", "half the wheel separation L (centre to each wheel)"
    )
    max_wheel_speed: float = _positive(
        P3DX.max_wheel_speed, "rad/s", "the motors' physical wheel speed limit"
    )

    def description(self) -> DiffDriveRobot:
        """The frozen robot description these settings give."""
        name = P3DX.name if self == RobotSettings() else "custom differential drive"
        return DiffDriveRobot(name, self.wheel_radius, self.half_track, self.max_wheel_speed)


@dataclass(frozen=True)
class KinematicSettings:
    """The exact kinematic simulator."""

    dt: float = _positive(0.05, "s", "control and integration step (CoppeliaSim's default)")
    wheel_accel_limit: float = _nonnegative(
        0.0, "rad/s^2", "largest change of a wheel's speed; 0 for none"
    )
    noise_xy: float = _nonnegative(0.0, "m", "std. deviation of localization noise on x and y")
    noise_yaw: float = _nonnegative(0.0, "deg", "std. deviation of localization noise on yaw")


@dataclass(frozen=True)
class MujocoSettings:
    """The MuJoCo physics model of the P3DX."""

    dt: float = _positive(0.05, "s", "control period (CoppeliaSim's default simulation step)")
    physics_dt: float = setting_field(
        0.005,
        "float",
        "s",
        "physics step (CoppeliaSim's default); at most 5 ms, as the wheel servos act once "
        "per physics step and chatter from 10 ms on",
        minimum=0.0,
        exclusive=True,
        maximum=0.005,
    )
    localization: str = setting_field(
        "truth",
        "choice",
        "",
        "truth = the chassis pose; odometry = dead reckoning from the wheel joint angles",
        choices=("truth", "odometry"),
    )


@dataclass(frozen=True)
class CoppeliaSimSettings:
    """CoppeliaSim over the ZMQ remote API."""

    host: str = setting_field("localhost", "str", "", "host running CoppeliaSim")
    port: int = setting_field(23000, "int", "", "ZMQ remote API port", minimum=1, maximum=65535)
    robot: str = setting_field("/PioneerP3DX", "str", "", "object path of the robot base")
    left_motor: str = setting_field("/PioneerP3DX/leftMotor", "str", "", "left motor joint path")
    right_motor: str = setting_field("/PioneerP3DX/rightMotor", "str", "", "right motor joint path")
    goal_object: str = setting_field(
        "", "str", "", "object path whose pose is the goal (empty: use goal)"
    )
    connect_timeout: float = _positive(5.0, "s", "how long to wait for CoppeliaSim to answer")
    call_timeout: float = _positive(
        10.0, "s", "how long one call may take during a run before the connection counts as lost"
    )
    geometry: str = setting_field(
        "scene",
        "choice",
        "",
        "where R and L come from: scene = measured from the motor joints and wheels "
        "([robot] where that fails), robot = the [robot] section as given",
        choices=("scene", "robot"),
    )
    place_robot: bool = setting_field(
        False,
        "bool",
        "",
        "put the robot's wheel axle at [run] start before the run (the simulation must be "
        "stopped) and back where it stood after it; false: start where it stands",
    )


_SECTIONS: dict[str, type] = {
    "run": RunSettings,
    "control": ControlSettings,
    **{law.section: law.gains for law in LAWS.values() if law.section != "control"},
    "robot": RobotSettings,
    "kinematic": KinematicSettings,
    "mujoco": MujocoSettings,
    "coppeliasim": CoppeliaSimSettings,
}
"""Every section by its name in the TOML file; ``control.NAME`` holds law NAME's gains
(a plug-in's too, once resolved: :func:`_section_type`)."""


def _plugin_of(section: str) -> Law | None:
    """The plug-in law whose gains are ``section`` (``control.NAME``), once resolved in
    this process, else None."""
    if section in _SECTIONS or not section.startswith("control."):
        return None
    return loaded_law(section.partition(".")[2])


def _section_type(section: str) -> type:
    """The settings dataclass of ``section``; KeyError for an unknown section."""
    plugin = _plugin_of(section)
    return plugin.gains if plugin is not None else _SECTIONS[section]


def known_sections(config: Config | None = None) -> list[str]:
    """Every section by name: those of ``config``, its law's own ``[control.NAME]``
    last where that law is a plug-in; without ``config``, every plug-in's resolved in
    this process."""
    if config is None:
        extra = [law.section for law in loaded_laws()]
    else:
        law = resolve_law(config.control.law, "[control] law")
        extra = [law.section] if law.section not in _SECTIONS else []
    return [*_SECTIONS, *extra]


def short_section(name: str) -> str:
    """The section ``name`` stands for: itself, or ``control.NAME`` for a law's name
    (``polar`` -> ``control.polar``; a plug-in's once resolved)."""
    if name in _SECTIONS or not name or "." in name:
        return name
    longer = f"control.{name}"
    return longer if longer in _SECTIONS or _plugin_of(longer) is not None else name


def _sections(values: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
    """``(section, table)`` pairs of a ``{section: {key: value}}`` mapping, where a
    table inside ``control`` (TOML's ``[control.polar]``) is its own section."""
    for section, table in values.items():
        if section == "control" and isinstance(table, Mapping):
            inner = {k: v for k, v in table.items() if isinstance(v, Mapping)}
            yield section, {k: v for k, v in table.items() if k not in inner}
            for name, gains in inner.items():
                yield f"control.{name}", gains
        else:
            yield section, table


def _attribute(section: str) -> str:
    """The :class:`Config` field of ``section`` (``control.polar`` -> ``polar``)."""
    return section.rpartition(".")[2]


def section_settings(section: str) -> Iterator[tuple[str, Setting, Any]]:
    """(name, Setting, default) of every setting in ``section``."""
    return settings_of(_section_type(section))


def setting_of(section: str, key: str) -> Setting:
    """The :class:`Setting` of ``[section] key``."""
    for name, setting, _ in section_settings(section):
        if name == key:
            return setting
    raise KeyError(f"{section}.{key}")


@dataclass(frozen=True)
class Config:
    """The full effective configuration of a run."""

    run: RunSettings = field(default_factory=RunSettings)
    control: ControlSettings = field(default_factory=ControlSettings)
    polar: PolarGains = field(default_factory=PolarGains)
    graceful: GracefulGains = field(default_factory=GracefulGains)
    rtr: RtrGains = field(default_factory=RtrGains)
    fastest: FastestGains = field(default_factory=FastestGains)
    robot: RobotSettings = field(default_factory=RobotSettings)
    kinematic: KinematicSettings = field(default_factory=KinematicSettings)
    mujoco: MujocoSettings = field(default_factory=MujocoSettings)
    coppeliasim: CoppeliaSimSettings = field(default_factory=CoppeliaSimSettings)
    plugins: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()
    """The gains set for controllers of one's own: ``((section, ((key, value), ...)),
    ...)``, checked, over the defaults of each plug-in's ``Gains`` (plain values, so
    that a configuration pickles to a worker that has not imported the plug-in)."""

    @property
    def start(self) -> Pose:
        """The start pose (m, m, rad)."""
        return Pose.from_deg(*self.run.start)

    @property
    def goal(self) -> Pose:
        """The goal pose (m, m, rad)."""
        return Pose.from_deg(*self.run.goal)

    def gains(self, law: str | None = None) -> Any:
        """The gains of ``law`` (a spec; default: the chosen ``[control] law``), from its
        section (:attr:`posectl.control.laws.Law.section`; ``[control]`` itself holds
        the lecture law's; a plug-in's from :attr:`plugins`)."""
        chosen = resolve_law(self.control.law if law is None else law, "[control] law")
        if chosen.section == "control":
            return chosen.gains(
                **{f.name: getattr(self.control, f.name) for f in fields(chosen.gains)}
            )
        if chosen.section not in _SECTIONS:
            return chosen.gains(**dict(self._plugin_values(chosen.section)))
        return getattr(self, _attribute(chosen.section))

    def _plugin_values(self, section: str) -> tuple[tuple[str, Any], ...]:
        """The values of a plug-in's section that differ from its defaults."""
        return next((values for name, values in self.plugins if name == section), ())

    def _with_plugin_values(self, section: str, values: Mapping[str, Any]) -> Config:
        """A copy with ``values`` (checked) in plug-in section ``section``, kept as the
        values that differ from the defaults, sorted: equal gains, equal configurations."""
        merged = {**dict(self._plugin_values(section)), **values}
        defaults = {name: default for name, _, default in section_settings(section)}
        kept = tuple(sorted((k, v) for k, v in merged.items() if v != defaults[k]))
        others = tuple((s, v) for s, v in self.plugins if s != section)
        return replace(self, plugins=(*others, (section, kept)) if kept else others)

    def updated(self, values: Mapping[str, Mapping[str, Any]], source: str = "") -> Config:
        """A copy with ``{section: {key: value}}`` applied and checked.

        ``source`` names where the values come from (a file name) in error messages.
        A TOML file's ``[control.polar]`` arrives as the table ``polar`` inside
        ``control`` and is applied as the section ``control.polar``.
        """
        config = self
        for section, table in _sections(values):
            where = f" in {source}" if source else ""
            # a worker sees a plug-in's section before its law: known_sections resolves it
            if section not in known_sections(config) and _plugin_of(section) is None:
                raise ConfigError(
                    f"unknown section [{section}]{where}; expected one of "
                    + ", ".join(f"[{s}]" for s in known_sections(config))
                    + " (a controller of one's own has [control.NAME] once [control] law "
                    "names it)"
                )
            if not isinstance(table, Mapping):
                raise ConfigError(f"[{section}]{where} must be a table of settings")
            known = {name: setting for name, setting, _ in section_settings(section)}
            checked = {}
            for key, value in table.items():
                if key not in known:
                    raise ConfigError(
                        f"unknown setting '{key}' in [{section}]{where}; expected one of "
                        + ", ".join(known)
                    )
                checked[key] = known[key].check(value, f"[{section}] {key}{where}")
            if section not in _SECTIONS:
                config = config._with_plugin_values(section, checked)
                continue
            attribute = _attribute(section)
            config = replace(config, **{attribute: replace(getattr(config, attribute), **checked)})
        return config

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` of every setting (JSON- and TOML-ready)."""
        out: dict[str, dict[str, Any]] = {}
        for section in known_sections(self):
            values = (
                self.gains() if section not in _SECTIONS else getattr(self, _attribute(section))
            )
            out[section] = {
                f.name: list(v) if isinstance(v := getattr(values, f.name), tuple) else v
                for f in fields(values)
            }
        return out

    def to_toml(self) -> str:
        """The configuration as a commented TOML file that :func:`load_config` reads back."""
        lines = ["# posectl configuration (posectl config); units in the comments", ""]
        for section, table in self.to_dict().items():
            lines.append(f"[{section}]")
            for key, value in table.items():
                setting = setting_of(section, key)
                unit = f" [{setting.unit}]" if setting.unit else ""
                choices = f" ({' | '.join(setting.choices)})" if setting.choices else ""
                lines.append(f"{key} = {_toml_value(value)}  # {setting.help}{unit}{choices}")
            lines.append("")
        return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML config file, with one-line errors for the usual failures."""
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"config file {str(path)!r}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(
            f"config file {str(path)!r}: is a directory, expected a TOML file"
        ) from None
    except OSError as exc:
        raise ConfigError(f"config file {str(path)!r}: cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(text.decode("utf-8-sig"))  # a byte-order mark is accepted
    except UnicodeDecodeError:
        raise ConfigError(f"config file {str(path)!r}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r}: malformed TOML: {exc}") from None


def load_config(
    path: Path | None = None, overrides: Mapping[str, Mapping[str, Any]] | None = None
) -> Config:
    """Defaults, then the TOML file at ``path``, then ``overrides`` ({section: {key: value}})."""
    config = Config()
    if path is not None:
        config = config.updated(read_toml(path), source=str(path))
    if overrides:
        config = config.updated(overrides)
    return config
