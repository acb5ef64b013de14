"""``posectl sweep``: gain maps from thousands of runs (docs/sweep.md).

The library works without the command line::

    from posectl import load_config
    from posectl.evaluate.suites import resolve_suite
    from posectl.sweep import plan_sweep, sweep_to_folder

    plan = plan_sweep(load_config(overrides={"run": {"backend": "kinematic"}}),
                      resolve_suite("random:20:0"), grid=["k1=0.2:1.4:4", "k3=0.5:5:4"])
    result = sweep_to_folder(plan, "runs/my-sweep")
    for point in result.aggregates:
        print(point.values, point.success_rate, point.stats["time_over_bound"][1])
"""

from .axes import Axis, parse_axes, parse_axis
from .job import check_sweep, sweep_to_folder
from .plan import ENGINES, Chunk, SweepPlan
from .points import axis_points
from .run import SweepResult, plan_sweep, write_outputs

run_sweep = sweep_to_folder
"""The earlier name of :func:`sweep_to_folder`, kept for scripts that use it."""

__all__ = [
    "ENGINES",
    "Axis",
    "Chunk",
    "SweepPlan",
    "SweepResult",
    "axis_points",
    "check_sweep",
    "parse_axes",
    "parse_axis",
    "plan_sweep",
    "run_sweep",
    "sweep_to_folder",
    "write_outputs",
]
