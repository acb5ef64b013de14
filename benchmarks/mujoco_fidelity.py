"""What the MuJoCo P3DX's simplifications cost, and what the rejected alternatives cost.

Usage::

    .venv/bin/python benchmarks/mujoco_fidelity.py [variant ...]

For the shipped model (``shipped``) and for variants of it made by editing its MJCF
(``sphere-caster``, ``cylinder-tyres``, ``torsional-friction``, ``implicitfast``; all by
default), with the default configuration otherwise:

* reference cases: all reached?, worst Euclidean position error (mm) and heading
  error (deg) at the end;
* slow run vs kinematic: largest Hausdorff distance between the physical and the exact
  kinematic path (mm) at phi_norm = 1 rad/s, over lateral, diagonal-turn,
  parallel-park and goal-behind;
* full speed vs kinematic: the same at the default phi_norm, over every reference case;
* rotate in place: how far the axle centre wanders during one open-loop revolution at
  wheel speeds of +-4 and +-8 rad/s (mm), and during the closed-loop rotate-180 case;
* odometry: worst distance (mm) and heading gap (deg) between the dead-reckoned and the
  true final pose over the reference cases.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import numpy as np

from posectl.backends.mujoco import MujocoBackend, model_xml
from posectl.cases import REFERENCE_CASES, Case
from posectl.config import Config, load_config
from posectl.geometry import Pose, wrap_angle
from posectl.jobs import run
from posectl.loop import RunResult
from posectl.record.trace import path_deviation

SWIVEL_START = '      <body name="caster_swivel"'
SWIVEL_END = "    </body>\n  </worldbody>"
SPHERE_CASTER = (
    '      <geom name="caster_tyre" type="sphere" size="0.0375" pos="-0.2 0 -0.06"\n'
    '            contype="1" conaffinity="1" group="0" priority="1" friction="0.01 0 0"\n'
    '            mass="0.2"/>\n'
)


def _replace(text: str, old: str, new: str) -> str:
    if old not in text:
        raise ValueError(f"the shipped model no longer contains {old!r}")
    return text.replace(old, new)


def sphere_caster(xml: str) -> str:
    """The swivel caster replaced by a sphere fixed to the chassis, sliding at mu = 0.01."""
    start, end = xml.index(SWIVEL_START), xml.index(SWIVEL_END)
    return xml[:start] + SPHERE_CASTER + xml[end:]


def cylinder_tyres(xml: str) -> str:
    """Flat cylinders (two rim contacts) instead of crowned ellipsoid tyres."""
    return _replace(
        xml,
        'type="ellipsoid" size="0.0975 0.0975 0.02375"',
        'type="cylinder" size="0.0975 0.02375"',
    )


def torsional_friction(xml: str) -> str:
    """A contact-patch scrub torque on the tyres: condim 4, torsional friction 0.01 m."""
    return _replace(
        xml,
        'group="0" friction="1.0 0.005 0.0001"\n            mass="0.5"',
        'group="0" condim="4" friction="1.0 0.01 0.0001"\n            mass="0.5"',
    )


def implicitfast(xml: str) -> str:
    """MuJoCo's recommended integrator instead of Euler."""
    return _replace(xml, 'integrator="Euler"', 'integrator="implicitfast"')


VARIANTS: dict[str, Callable[[str], str]] = {
    "shipped": lambda xml: xml,
    "sphere-caster": sphere_caster,
    "cylinder-tyres": cylinder_tyres,
    "torsional-friction": torsional_friction,
    "implicitfast": implicitfast,
}

SLOW_CASES = ("lateral", "diagonal-turn", "parallel-park", "goal-behind")


class Bench:
    """Runs cases on one model variant and on the kinematic backend."""

    def __init__(self, xml: str) -> None:
        self.xml = xml

    def config(self, case: Case, **sections: dict[str, float | str]) -> Config:
        run_settings: dict[str, object] = {"start": list(case.start), "goal": list(case.goal)}
        run_settings.update(sections.pop("run", {}))
        return load_config(overrides={"run": run_settings, **sections})

    def physics(self, config: Config) -> RunResult:
        settings = config.mujoco
        backend = MujocoBackend(
            settings.dt, settings.physics_dt, settings.localization, xml=self.xml
        )
        return run(config, backend=backend)

    def spin_drift(self, wheel_speed: float) -> float:
        """Largest axle-centre displacement (m) in one open-loop revolution at
        +-``wheel_speed`` rad/s, from rest."""
        backend = MujocoBackend(xml=self.xml)
        start = Pose.from_row(backend.reset(Pose(0.0, 0.0, 0.0).as_row())[0])
        backend.command(np.array([[wheel_speed, -wheel_speed]]))
        yaw_rate = backend.robot.forward(wheel_speed, -wheel_speed)[1]
        worst = 0.0
        for _ in range(round(2.0 * math.pi / yaw_rate / backend.dt) + 10):
            backend.step()
            worst = max(worst, Pose.from_row(backend.ground_truth()[0]).distance_to(start))
        return worst


def measure(name: str) -> dict[str, float]:
    bench = Bench(VARIANTS[name](model_xml()))
    figures: dict[str, float] = {}
    finals = [bench.physics(bench.config(case)) for case in REFERENCE_CASES]
    figures["reached"] = float(all(result.reached for result in finals))
    figures["worst_error_mm"] = 1000.0 * max(result.position_error for result in finals)
    figures["worst_heading_deg"] = math.degrees(max(result.heading_error for result in finals))
    kinematic = [run(bench.config(case, run={"backend": "kinematic"})) for case in REFERENCE_CASES]
    figures["full_speed_dev_mm"] = 1000.0 * max(
        path_deviation(p.trace, k.trace) for p, k in zip(finals, kinematic, strict=True)
    )
    slow_control: dict[str, float | str] = {"phi_norm": 1.0}
    slow_run: dict[str, float | str] = {"time_limit": 300.0, "stall_time": 0.0}
    slow_devs = []
    for case in (c for c in REFERENCE_CASES if c.name in SLOW_CASES):
        physical = bench.physics(bench.config(case, control=slow_control, run=slow_run))
        exact = run(
            bench.config(case, control=slow_control, run={**slow_run, "backend": "kinematic"})
        )
        slow_devs.append(path_deviation(physical.trace, exact.trace))
    figures["slow_dev_mm"] = 1000.0 * max(slow_devs)
    figures["spin4_drift_mm"] = 1000.0 * bench.spin_drift(4.0)
    figures["spin8_drift_mm"] = 1000.0 * bench.spin_drift(8.0)
    rotate = next(r for r, c in zip(finals, REFERENCE_CASES, strict=True) if c.name == "rotate-180")
    figures["rotate180_drift_mm"] = 1000.0 * rotate.position_error
    odo_gap, odo_yaw = 0.0, 0.0
    for case in REFERENCE_CASES:
        result = bench.physics(bench.config(case, mujoco={"localization": "odometry"}))
        trace = result.trace
        seen = Pose(float(trace["x"][-1]), float(trace["y"][-1]), float(trace["yaw"][-1]))
        odo_gap = max(odo_gap, seen.distance_to(result.final))
        odo_yaw = max(odo_yaw, abs(wrap_angle(seen.yaw - result.final.yaw)))
    figures["odometry_gap_mm"] = 1000.0 * odo_gap
    figures["odometry_yaw_deg"] = math.degrees(odo_yaw)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="*", help=f"any of {', '.join(VARIANTS)} (all)")
    names = parser.parse_args().variants or list(VARIANTS)
    unknown = [name for name in names if name not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant(s) {', '.join(unknown)}; expected {', '.join(VARIANTS)}")
    columns = (
        "reached", "worst_error_mm", "worst_heading_deg", "slow_dev_mm", "full_speed_dev_mm",
        "spin4_drift_mm", "spin8_drift_mm", "rotate180_drift_mm", "odometry_gap_mm",
        "odometry_yaw_deg",
    )  # fmt: skip
    print("| variant | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for name in names:
        figures = measure(name)
        cells = ["yes" if figures["reached"] else "NO"]
        cells += [f"{figures[column]:.1f}" for column in columns[1:]]
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
