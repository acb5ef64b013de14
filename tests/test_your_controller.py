"""A controller of one's own from start to end: ``posectl new-controller``, the template
run by ``posectl run``, ``check-controller`` and pytest; check_controller on the
built-in laws and on controllers that break the contract, each failure named."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from posectl.control.check import check_controller
from posectl.control.laws import LAWS
from posectl.control.template import new_controller, template
from posectl.errors import ConfigError

POSECTL = [sys.executable, "-m", "posectl.cli"]


@pytest.mark.parametrize("name", list(LAWS))
def test_every_built_in_law_keeps_the_contract(name: str) -> None:
    checks = list(check_controller(name))
    assert [c.line() for c in checks if c.mark != "✓"] == []
    assert len(checks) == 10


BREAKS = [
    # (what the template's text is changed to, the check that fails, words of its advice)
    (('"reached", "stop")', '"reached")'),
     "modes", "stop missing from modes"),
    (("{\"rho\": rho, \"alpha\": alpha})", "{\"rho\": rho})"),
     "shapes at N = 1", "give one (N,) array for each name in columns"),
    (("scale = common_scale(phi_r, phi_l, setup.wheel_speed_max_rad_s)", "scale = 3.0"),
     "finite outputs", "common_scale(phi_r, phi_l, limit)"),
    (("rho = np.hypot(dx, dy)  #", "rho = np.hypot(dx, dy) / (np.abs(dx) > 0.5)  #"),
     "finite outputs", "is not finite"),
    (("done = at_goal & (np.abs(e_yaw) <= setup.yaw_tol_rad)", "done = rho > 0.3"),
     "done", "robots standing on their goals are not done"),
    (("dx = goals[:, 0] - poses[:, 0]", "poses[:, 2] += 0.0 * 1; poses[:, 0] *= 1.0000001\n"
      "        dx = goals[:, 0] - poses[:, 0]"), "inputs unchanged", "work on copies"),
    (("alpha = wrap(np.arctan2(dy, dx) - poses[:, 2])",
      "alpha = wrap(np.arctan2(dy, dx) - poses[:, 2] + np.random.default_rng().normal(0, 0.01))"),
     "deterministic", "seed any random draw"),
    (("self.gains = gains\n", "self.gains = gains\n        self.k = 1.0\n"),
     "", ""),  # a harmless change: everything passes
    (("    def reset(self, goals: np.ndarray) -> None:\n",
      "    def reset(self, goals: np.ndarray) -> None:\n        raise RuntimeError('not yet')\n"),
     "shapes at N = 1", "reset() raised RuntimeError: not yet (mine.py, line "),
    (("        e_yaw = wrap(", "        rho = np.append(rho, 0.0)\n        e_yaw = wrap("),
     "shapes at N = 1", "Command.wheels: float64 (2, 2); expected float64 of shape (1, 2)"),
]  # fmt: skip


@pytest.mark.parametrize(("change", "failing", "advice"), BREAKS)
def test_a_broken_contract_fails_its_check_saying_what_to_change(
    change: tuple[str, str], failing: str, advice: str, tmp_path: Path
) -> None:
    text = template("mine")
    assert change[0] in text
    (tmp_path / "mine.py").write_text(text.replace(change[0], change[1]))
    checks = {c.name: c for c in check_controller(f"{tmp_path / 'mine.py'}:Mine")}
    failed = [name for name, c in checks.items() if c.failed]
    if not failing:
        assert failed == []
        return
    assert failing in failed, [c.line() for c in checks.values()]
    assert advice in checks[failing].detail


def test_a_controller_that_cannot_be_built_fails_that_check_and_skips_the_rest(
    tmp_path: Path,
) -> None:
    text = template("mine").replace("self.setup = setup\n", "self.setup = setup / 0\n")
    (tmp_path / "mine.py").write_text(text)
    checks = list(check_controller(f"{tmp_path / 'mine.py'}:Mine"))
    assert checks[0].failed and "building it raised TypeError" in checks[0].detail
    assert "(mine.py, line " in checks[0].detail
    assert all(c.mark == "–" for c in checks[1:]) and len(checks) == 10


def test_new_controller_refuses_to_overwrite_and_bad_names(tmp_path: Path) -> None:
    path = new_controller(tmp_path / "mine")
    before = path.read_text()
    with pytest.raises(ConfigError, match="exists; it is never overwritten"):
        new_controller(tmp_path / "mine.py")
    assert path.read_text() == before
    for name in ("Mine", "polar", "math", "my-law", "class"):
        with pytest.raises(ConfigError, match="new-controller"):
            new_controller(tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.py"]  # no temporary left


def test_the_template_runs_as_written_in_every_command(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg"}

    def posectl(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*POSECTL, *args], capture_output=True, text=True, cwd=tmp_path,
                              env=env, timeout=900)  # fmt: skip

    made = posectl("new-controller", "my_law")
    assert made.returncode == 0, made.stderr
    assert "posectl check-controller my_law.py:MyLaw" in made.stdout
    again = posectl("new-controller", "my_law")
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "exists" in again.stderr
    ran = posectl("run", "--law", "./my_law.py:MyLaw", "--backend", "kinematic", "--out", "run")
    assert ran.returncode == 0, ran.stderr
    assert {"trace.csv", "summary.json", "plot.png"} <= {
        p.name for p in (tmp_path / "run").iterdir()
    }
    checked = posectl("check-controller", "my_law.py:MyLaw")
    assert checked.returncode == 0, checked.stdout
    assert checked.stdout.count("✓") == 10
    tested = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
         "my_law.py"], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=900,
    )  # fmt: skip
    assert tested.returncode == 0, tested.stdout
    assert "1 passed" in tested.stdout
    bad = posectl("check-controller", "my_law.py:Nope")
    assert bad.returncode == 2 and "no 'Nope' in my_law.py; it defines MyLaw" in bad.stderr
    assert "Traceback" not in bad.stderr
