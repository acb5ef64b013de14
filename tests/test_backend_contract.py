"""One contract test over every backend (kinematic, MuJoCo, CoppeliaSim through the test
server): reset, time, localize, command, step, stop, extras, close, N handling."""

from __future__ import annotations

import numpy as np
import pytest

from posectl import load_config
from posectl.backends import make_backend
from posectl.backends.base import Backend
from posectl.backends.check import BackendContractError, check_backend
from posectl.backends.kinematic import KinematicBackend
from posectl.geometry import Pose
from posectl.robot import P3DX
from posectl.testing.coppeliasim import Standin


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"wheel_accel_limit": 30.0, "noise_xy": 0.001, "noise_yaw": 0.5},
    ],
    ids=["ideal", "accel-and-noise"],
)
def test_the_kinematic_backend_keeps_the_contract(settings: dict[str, float]) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}, "kinematic": settings})
    check_backend(make_backend(config), places_robots=not settings)
    # N robots at once.
    starts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, -1.0], [-3.0, 0.5, 3.0]])
    check_backend(make_backend(config), starts=starts, places_robots=not settings)


@pytest.mark.parametrize("localization", ["truth", "odometry"])
def test_the_mujoco_backend_keeps_the_contract(localization: str) -> None:
    config = load_config(overrides={"run": {"backend": "mujoco"},
                                    "mujoco": {"localization": localization}})  # fmt: skip
    check_backend(make_backend(config))
    # N robots at once, in groups of 1 to 4 on two threads (9 = 4 + 4 + 1).
    from posectl.backends.mujoco import from_config

    starts = np.column_stack([np.arange(9.0), np.linspace(-1.0, 1.0, 9), np.linspace(-3, 3, 9)])
    check_backend(from_config(config, threads=2, group=4), starts=starts)


@pytest.mark.parametrize("place_robot", [False, True])
def test_the_coppeliasim_backend_keeps_the_contract(place_robot: bool) -> None:
    with Standin(robot_pose=Pose(0.1, 0.2, 0.3), goal=Pose(1.0, 0.0, 0.0)) as server:
        config = load_config(overrides={
            "run": {"backend": "coppeliasim"},
            "coppeliasim": {"host": "127.0.0.1", "port": server.port, "goal_object": "/Goal",
                            "place_robot": place_robot},
        })  # fmt: skip
        check_backend(make_backend(config), places_robots=place_robot)


def test_a_backend_that_breaks_the_contract_is_named() -> None:
    class Backwards(KinematicBackend):
        def command(self, wheels: np.ndarray) -> None:
            super().command(-np.asarray(wheels))

    with pytest.raises(BackendContractError, match="did not drive forward"):
        check_backend(Backwards(P3DX))

    class Forgetful(KinematicBackend):
        @property
        def time(self) -> float:
            return 0.0

    with pytest.raises(BackendContractError, match=r"time: 0\.0 after 1 steps"):
        check_backend(Forgetful(P3DX))

    class Unbounded(Backend):
        pass

    with pytest.raises(TypeError):
        Unbounded()  # type: ignore[abstract]
