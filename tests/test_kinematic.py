"""The exact kinematic simulator: arcs in closed form, acceleration limit, seeded noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from posectl.backends.kinematic import KinematicBackend, integrate_arc
from posectl.geometry import Pose
from posectl.robot import P3DX


def test_quarter_circle_is_exact() -> None:
    # v = 1 m/s, omega = 1 rad/s for pi/2 s: a quarter of the unit circle centred at (0, 1).
    end = integrate_arc(Pose(0.0, 0.0, 0.0), 1.0, 1.0, math.pi / 2)
    assert (end.x, end.y, end.yaw) == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-12)


def test_straight_line_and_turn_in_place() -> None:
    assert integrate_arc(Pose(1.0, 2.0, math.pi / 2), 0.5, 0.0, 2.0) == Pose(
        1.0 + 1.0 * math.cos(math.pi / 2), 3.0, math.pi / 2
    )
    turned = integrate_arc(Pose(1.0, 2.0, 0.0), 0.0, 2.0, 0.5)
    assert (turned.x, turned.y, turned.yaw) == pytest.approx((1.0, 2.0, 1.0))


@given(
    st.floats(min_value=-2, max_value=2),
    st.floats(min_value=-6, max_value=6),
    st.floats(min_value=0.001, max_value=0.2),
)
def test_two_half_steps_equal_one_step(v: float, omega: float, dt: float) -> None:
    # An exact integrator composes: no Euler error accumulates with the step size.
    start = Pose(3.0, -1.0, 0.3)
    once = integrate_arc(start, v, omega, dt)
    twice = integrate_arc(integrate_arc(start, v, omega, dt / 2), v, omega, dt / 2)
    assert (once.x, once.y) == pytest.approx((twice.x, twice.y), abs=1e-12)
    assert math.cos(once.yaw - twice.yaw) == pytest.approx(1.0, abs=1e-12)


def test_backend_contract() -> None:
    backend = KinematicBackend(P3DX, dt=0.05)
    assert Pose.from_row(backend.reset(Pose(1.0, 1.0, 0.0).as_row())[0]) == Pose(1.0, 1.0, 0.0)
    backend.command(np.array([[10.0, 10.0]]))
    for _ in range(20):
        backend.step()
    assert backend.time == pytest.approx(1.0)
    assert backend.localize()[0, 0] == pytest.approx(1.0 + 0.975)  # R * 10 rad/s for 1 s
    backend.reset(None)  # stays where it stands, time back to 0
    assert backend.time == 0.0 and backend.localize()[0, 0] == pytest.approx(1.975)


def test_acceleration_limit_ramps_each_wheel() -> None:
    backend = KinematicBackend(P3DX, dt=0.05, wheel_accel_limit=20.0)
    backend.reset(Pose(0.0, 0.0, 0.0).as_row())
    backend.command(np.array([[10.0, -3.0]]))
    speeds = []
    for _ in range(12):
        backend.step()
        speeds.append((backend.extras()["phi_r_meas"][0], backend.extras()["phi_l_meas"][0]))
    assert speeds[0] == pytest.approx((1.0, -1.0))  # 20 rad/s^2 * 0.05 s
    assert speeds[2] == pytest.approx((3.0, -3.0))
    assert speeds[-1] == pytest.approx((10.0, -3.0))


def test_noise_is_seeded_and_truth_stays_exact() -> None:
    def readings(seed: int) -> list[tuple[float, float]]:
        backend = KinematicBackend(P3DX, noise_xy=0.01, noise_yaw=0.01, seed=seed)
        backend.reset(Pose(0.0, 0.0, 0.0).as_row())
        out = []
        for _ in range(5):
            backend.step()
            seen = Pose.from_row(backend.localize()[0])
            truth = Pose.from_row(backend.ground_truth()[0])
            assert truth == Pose(0.0, 0.0, 0.0)
            out.append((seen.x, seen.y))
        return out

    assert readings(3) == readings(3)
    assert readings(3) != readings(4)
    assert all(abs(x) < 0.06 and abs(y) < 0.06 for x, y in readings(3))
    assert any(abs(x) > 1e-4 for x, _ in readings(3))


def test_n_robots_at_once_move_as_each_alone() -> None:
    rng = np.random.default_rng(5)
    starts = rng.uniform(-1.0, 1.0, (50, 3))
    wheels = rng.uniform(-10.0, 10.0, (50, 2))
    batch = KinematicBackend(P3DX, dt=0.05, wheel_accel_limit=30.0)
    batch.reset(starts)
    assert batch.n == 50
    batch.command(wheels)
    for _ in range(7):
        batch.step()
    for index in range(50):
        alone = KinematicBackend(P3DX, dt=0.05, wheel_accel_limit=30.0)
        alone.reset(starts[index : index + 1])
        alone.command(wheels[index : index + 1])
        for _ in range(7):
            alone.step()
        assert np.array_equal(alone.ground_truth()[0], batch.ground_truth()[index])
    with pytest.raises(ValueError, match="shape"):
        batch.command(np.zeros((3, 2)))
