"""Controllers of one's own behind ``--law``: a file, a module, an installed entry point
(posectl.control.plugins), their gains through the configuration, bad specs, workers."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from posectl.bench.settings import parse_setting
from posectl.config import Config, load_config
from posectl.control.plugins import ENTRY_POINT_GROUP, resolve_law
from posectl.errors import ConfigError
from posectl.jobs import make_controller, run_batch

POSECTL = [sys.executable, "-m", "posectl.cli"]

SOURCE = textwrap.dedent(
    '''
    """A proportional law for the plug-in tests."""
    from dataclasses import dataclass

    import numpy as np

    from posectl.control.common import command, common_scale, gain, twist_to_wheels, wrap
    from posectl.control.contract import ControllerBase


    class Proportional(ControllerBase):
        """Turn to the goal while driving, then to its heading."""

        name = "{name}"
        modes = ("drive", "turn", "reached", "stop")
        columns = ("rho",)

        @dataclass(frozen=True)
        class Gains:
            k_v: float = gain(0.6, "1/s", "distance gain", minimum=0.0, exclusive=True)
            k_w: float = gain(2.0, "1/s", "heading gain", minimum=0.0, exclusive=True)

        def __init__(self, setup, gains):
            self.setup, self.gains = setup, gains

        def reset(self, goals):
            pass

        def step(self, poses, goals):
            dx, dy = goals[:, 0] - poses[:, 0], goals[:, 1] - poses[:, 1]
            rho = np.hypot(dx, dy)
            alpha = wrap(np.arctan2(dy, dx) - poses[:, 2])
            e_yaw = wrap(goals[:, 2] - poses[:, 2])
            inside = rho <= self.setup.e_tol_m
            done = inside & (np.abs(e_yaw) <= self.setup.yaw_tol_rad)
            v = np.where(inside, 0.0, self.gains.k_v * rho * np.cos(alpha))
            w = self.gains.k_w * np.where(inside, e_yaw, alpha)
            robot = self.setup.robot
            phi_r, phi_l = twist_to_wheels(v, w, robot.wheel_radius, robot.half_track)
            scale = common_scale(phi_r, phi_l, self.setup.wheel_speed_max_rad_s)
            mode = np.where(done, 2, np.where(inside, 1, 0))
            return command(phi_r * scale, phi_l * scale, robot, mode, done, scale, {{"rho": rho}})
    '''
)


def _plugin(folder: Path, name: str = "prop", file: str = "prop.py") -> Path:
    path = folder / file
    path.write_text(SOURCE.format(name=name))
    return path


def test_a_file_spec_drives_with_its_gains_from_the_configuration(tmp_path: Path) -> None:
    spec = f"{_plugin(tmp_path)}:Proportional"
    config = load_config(
        overrides={"run": {"backend": "kinematic"}, "control": {"law": spec},
                   "control.prop": {"k_v": 0.9}}
    )  # fmt: skip
    assert config.control.law == spec
    assert config.gains().k_v == 0.9 and config.gains().k_w == 2.0  # the other: its default
    assert config.to_dict()["control.prop"] == {"k_v": 0.9, "k_w": 2.0}
    assert load_config(overrides=_toml_round_trip(config, tmp_path)) == config
    controller = make_controller(config, config.robot.description())
    assert controller.gains.k_v == 0.9  # type: ignore[attr-defined]
    starts = np.zeros((3, 3))
    goals = np.array([[1.0, 0.5, 0.0], [-0.5, 1.0, 1.0], [0.8, -0.8, -2.0]])
    batch = run_batch(config, starts, goals)
    assert batch.reason.tolist() == ["reached"] * 3


def _toml_round_trip(config: Config, tmp_path: Path) -> dict[str, dict[str, object]]:
    import tomllib

    path = tmp_path / "saved.toml"
    path.write_text(config.to_toml())
    return tomllib.loads(path.read_text())


def test_a_relative_file_spec_is_kept_absolute(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _plugin(tmp_path)
    monkeypatch.chdir(tmp_path)
    config = load_config(overrides={"control": {"law": "./prop.py:Proportional"}})
    assert config.control.law == f"{tmp_path / 'prop.py'}:Proportional"


def test_gains_are_checked_against_their_bounds_and_names(tmp_path: Path) -> None:
    spec = f"{_plugin(tmp_path)}:Proportional"
    with pytest.raises(
        ConfigError, match=r"\[control.prop\] k_v = -1: out of range; expected a finite number > 0"
    ):
        load_config(overrides={"control": {"law": spec}, "control.prop": {"k_v": -1}})
    with pytest.raises(ConfigError, match=r"unknown setting 'k9' in \[control.prop\]"):
        load_config(overrides={"control": {"law": spec}, "control.prop": {"k9": 1.0}})
    setting = parse_setting(f"law={spec}+prop.k_w=3", Config())  # NAME.key: [control.NAME]
    assert setting.config.gains().k_w == 3.0
    setting = parse_setting(f"law={spec}+k_w=4", Config())  # the bare key: one section
    assert setting.config.gains().k_w == 4.0


BAD = [
    ("missing.py:Proportional", "no such file"),
    ("prop.py:Nope", "no 'Nope' in prop.py; it defines Proportional"),
    ("prop.py:np", "np is a module, not a class"),
    ("broken.py:X", "importing it failed: ZeroDivisionError: division by zero (broken.py, line 2)"),
    ("syntax.py:X", "importing it failed: SyntaxError: invalid syntax (syntax.py, line 1)"),
    ("plain.py:Plain", "Plain is not a controller: it has no reset() or step()"),
    ("nosuch_module_xyz:X", "no module named 'nosuch_module_xyz'"),
    ("nonesuch", "unknown; expected one of lecture, polar, graceful, rtr, fastest"),
    ("gainless.py:Gainless", "Gainless.Gains.k is not declared with gain("),
    ("clash.py:Proportional", "its name 'polar' is a built-in law's"),
]


@pytest.mark.parametrize(("spec", "why"), BAD)
def test_a_bad_spec_is_one_line_naming_it(
    spec: str, why: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _plugin(tmp_path)
    _plugin(tmp_path, name="polar", file="clash.py")
    (tmp_path / "broken.py").write_text("import math\nx = 1 / 0\n")
    (tmp_path / "syntax.py").write_text("def f(:\n")
    (tmp_path / "plain.py").write_text("class Plain:\n    pass\n")
    (tmp_path / "gainless.py").write_text(
        "from dataclasses import dataclass\nclass Gainless:\n    @dataclass\n    class Gains:\n"
        "        k: float = 1.0\n    def reset(self, g): pass\n    def step(self, p, g): pass\n"
    )
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as info:
        load_config(overrides={"control": {"law": spec}})
    message = str(info.value)
    assert "\n" not in message and repr(spec) in message and why in message


def test_an_edited_file_is_imported_afresh(tmp_path: Path) -> None:
    path = _plugin(tmp_path)
    first = resolve_law(f"{path}:Proportional")
    path.write_text(SOURCE.format(name="prop").replace("0.6", "0.7"))
    os.utime(path, ns=(1, path.stat().st_mtime_ns + 10**9))  # a later mtime, as an edit
    second = resolve_law(f"{path}:Proportional")
    assert first.gains().k_v == 0.6 and second.gains().k_v == 0.7


def _installed(site: Path) -> None:
    """A package ``proppkg`` registering ``Proportional`` as ``prop`` under the entry-point
    group, installed as pip lays out a wheel: the module and its .dist-info."""
    package = site / "proppkg"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text(SOURCE.format(name="proportional"))
    info = site / "proppkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: proppkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nprop = proppkg:Proportional\n")


def test_an_installed_entry_point_and_a_module_run_from_the_command_line(tmp_path: Path) -> None:
    site = tmp_path / "site"
    _installed(site)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
    }
    for spec, section in (("prop", "prop"), ("proppkg:Proportional", "proportional")):
        out = tmp_path / section
        done = subprocess.run(
            [*POSECTL, "run", "--law", spec, "--backend", "kinematic", "--goal", "1,0.5,0",
             "--out", str(out)],
            capture_output=True, text=True, env=env, timeout=600,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        summary = (out / "summary.json").read_text()
        assert f'"law": "{spec}"' in summary and f'"control.{section}"' in summary
    listed = subprocess.run([*POSECTL, "run", "--law", "nonesuch", "--backend", "kinematic"],
                            capture_output=True, text=True, env=env, timeout=600)  # fmt: skip
    assert listed.returncode == 2 and "Traceback" not in listed.stderr
    assert "fastest, prop, or FILE.py:Class" in listed.stderr  # the installed name offered


def test_a_plugin_runs_in_the_bench_workers(tmp_path: Path) -> None:
    from posectl.bench import resolve_suite, run_bench

    spec = f"{_plugin(tmp_path)}:Proportional"
    base = load_config(overrides={"run": {"backend": "kinematic"}})
    settings = [parse_setting(f"law={spec}", base), parse_setting(f"law={spec}+prop.k_v=0.3", base)]
    result = run_bench(resolve_suite("random:2:5", None), settings, jobs=2)
    for setting in settings:
        runs = result.of(setting.label)
        assert [run.metrics.reason for run in runs] == ["reached", "reached"]
    slow, fast = (sum(r.metrics.time_to_goal_s for r in result.of(s.label)) for s in settings[::-1])
    assert slow > fast  # k_v reached the workers' controllers


def test_a_sweep_point_of_a_plugin_is_made_in_a_process_that_never_saw_it(
    tmp_path: Path,
) -> None:
    import pickle

    from posectl.sweep.axes import parse_axes

    spec = f"{_plugin(tmp_path)}:Proportional"
    base = load_config(overrides={"control": {"law": spec}})
    axes = parse_axes(["prop.k_v=0.3:0.9:2"], [])
    sent = tmp_path / "chunk.pickle"
    sent.write_bytes(pickle.dumps((base, axes)))  # what a worker is sent: plain values
    code = (
        "import pickle, sys\n"
        "from posectl.sweep.axes import point_config\n"
        "base, axes = pickle.loads(open(sys.argv[1], 'rb').read())\n"
        "print(point_config(base, axes, [0.9]).gains())\n"
    )
    done = subprocess.run([sys.executable, "-c", code, str(sent)], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "Proportional.Gains(k_v=0.9, k_w=2.0)"
