"""``posectl sweep``: gain maps from thousands of runs (docs/sweep.md).

The library works without the command line::

    from posectl import load_config
    from posectl.evaluate.suites import resolve_suite
    from posectl.sweep import plan_sweep, run_sweep

    plan = plan_sweep(load_config(overrides={"run": {"backend": "kinematic"}}),
                      resolve_suite("random:20:0"), grid=["k1=0.2:1.4:4", "k3=0.5:5:4"])
    result = run_sweep(plan, "runs/my-sweep")
    for point in result.aggregates:
        print(point.values, point.success_rate, point.stats["time_over_bound"][1])
"""

from .axes import Axis, axis_points, parse_axes, parse_axis
from .plan import ENGINES, Chunk, SweepPlan
from .run import SweepResult, plan_sweep, run_sweep, write_outputs

__all__ = [
    "ENGINES",
    "Axis",
    "Chunk",
    "SweepPlan",
    "SweepResult",
    "axis_points",
    "parse_axes",
    "parse_axis",
    "plan_sweep",
    "run_sweep",
    "write_outputs",
]
