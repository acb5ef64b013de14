"""The environment's frames, drawn by posectl's own top-down view
(:class:`posectl.views.scene.RunScene`, the one the animation and ``--show`` use)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ..control.law import pose_error
from ..views.scene import FIGSIZE_IN, FrameState, RunScene, SceneSpec, pose_label, world_extent
from .task import goal_vectors

if TYPE_CHECKING:
    from .robots import Robots

__all__ = ["Renderer"]

_DPI = 80  # 768 x 432 px frames


class Renderer:
    """Frames of robot 0 of ``robots`` since its episode started: on an Agg canvas for
    ``rgb_array``, in a pyplot window for ``human``."""

    def __init__(self, robots: Robots, *, human: bool = False) -> None:
        self.human = human
        self.trail: list[tuple[float, float]] = []
        start, goal = robots.starts[0], robots.goals[0]
        task = robots.task
        bulge = 0.5
        xs = [start[0] - bulge, start[0] + bulge, goal[0] - bulge, goal[0] + bulge]
        ys = [start[1] - bulge, start[1] + bulge, goal[1] - bulge, goal[1] + bulge]
        self.spec = SceneSpec(
            robot=task.robot,
            start=(float(start[0]), float(start[1]), float(start[2])),
            goal=(float(goal[0]), float(goal[1]), float(goal[2])),
            e_tol=task.e_tol_m,
            phi_norm=task.wheel_speed_limit_rad_s,
            extent=world_extent(xs, ys, task.robot),
            title=f"{task.robot.name} · {robots.backend.name} · "
            f"{pose_label(start[0], start[1], math.degrees(start[2]))} → "
            f"{pose_label(goal[0], goal[1], math.degrees(goal[2]))}",
        )
        if human:
            import matplotlib.pyplot as plt

            self.figure: Figure = plt.figure(figsize=FIGSIZE_IN, dpi=_DPI)
        else:
            self.figure = Figure(figsize=FIGSIZE_IN, dpi=_DPI)
            FigureCanvasAgg(self.figure)
        self.scene = RunScene(self.spec, self.figure, blit=not human)
        self.scene.draw_background()
        self.add(robots)

    def add(self, robots: Robots) -> None:
        """Extend the trail by robot 0's pose now."""
        truth = robots.backend.ground_truth()[0]
        self.trail.append((float(truth[0]), float(truth[1])))

    def frame(self, robots: Robots) -> NDArray[np.uint8] | None:
        """Draw robot 0 now: the RGB frame (height, width, 3), or None once shown in the
        window (``human``)."""
        pose, goal, sent = robots.backend.ground_truth()[0], robots.goals[0], robots.sent[0]
        e_x, e_y, e_yaw, _ = pose_error(*pose, *goal)
        reached = bool(robots.task.success(goal_vectors(pose[None]), goal_vectors(goal[None]))[0])
        trail = np.array(self.trail)
        state = FrameState(
            t=float(robots.time_s[0]), x=float(pose[0]), y=float(pose[1]), yaw=float(pose[2]),
            e_x=float(e_x), e_y=float(e_y), e_yaw=float(e_yaw),
            mode="reached" if reached else "translate",
            phi_r=float(sent[0]), phi_l=float(sent[1]),
            phi_r_n=float(sent[0]), phi_l_n=float(sent[1]),
            trail_x=trail[:, 0], trail_y=trail[:, 1], pace="gymnasium",
        )  # fmt: skip
        if not self.scene.contains(float(pose[0]), float(pose[1])):
            xs = [*trail[:, 0], self.spec.goal[0]]
            ys = [*trail[:, 1], self.spec.goal[1]]
            self.scene.set_extent(world_extent(xs, ys, self.spec.robot))
        if not self.human:
            return self.scene.render(state)
        import matplotlib.pyplot as plt

        self.scene.update(state)
        self.figure.canvas.draw_idle()
        plt.pause(1e-3)
        return None

    def close(self) -> None:
        """Close the window (``human``)."""
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.figure)
