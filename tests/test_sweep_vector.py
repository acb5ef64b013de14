"""The vectorized engine's loop: compiled, it runs the same kernels as NumPy runs them
on arrays, robot by robot and step by step."""

from __future__ import annotations

import numpy as np
from sweep_toy_law import MODES, TOY, toy_step

from posectl.compiled import OUTPUTS, run_robots
from posectl.control.checks import progress_update
from posectl.record.metric_row import metrics_result, metrics_row, metrics_start
from posectl.robot import arc_step

R, L = 0.0975, 0.1655


def _numpy_loop(starts, goals, params, settings):  # type: ignore[no-untyped-def]
    """The engine's loop written with the same kernels on arrays of N robots."""
    n = len(starts)
    x, y, yaw = (starts[:, k].copy() for k in range(3))
    gx, gy, gyaw = goals.T
    dt, time_limit, factor, stall, margin, radius, half, _ = settings.T  # no accel limit
    count = np.zeros(n)
    metrics = metrics_start(np.zeros(n))
    start_distance = np.hypot(gx - x, gy - y)
    limit = np.where(factor > 0.0, factor * start_distance + margin, np.inf)
    threshold = np.where((factor > 0.0) & (stall > 0.0), stall - 1e-9, np.inf)
    best, since = start_distance.copy(), np.zeros(n)
    running = np.ones(n, dtype=bool)
    steps, reason = np.zeros(n), np.zeros(n)
    codes = np.array([1.0, 2.0, 0.0, 0.0])
    resting = np.array([m == "rotate" for m in MODES])
    while running.any():
        t = steps * dt
        phi_r, phi_l, mode, done, scale, count, _ = toy_step(x, y, yaw, gx, gy, gyaw, count,
                                                             *params.T)  # fmt: skip
        new_best, new_since, grew, stalled = progress_update(np.hypot(gx - x, gy - y),
            resting[mode], dt * scale, limit, best, since, threshold)  # fmt: skip
        diverged = grew | stalled
        end = np.where(done, 1, np.where(diverged, 3, np.where(t >= time_limit - 1e-9, 2, 0)))
        end = np.where(running, end, 0)
        best = np.where(running & ~done, new_best, best)
        since = np.where(running & ~done, new_since, since)
        stopping = end > 0
        last = np.where(end == 1, 2, 3)
        row_r = np.where(stopping, 0.0, phi_r)
        row_l = np.where(stopping, 0.0, phi_l)
        row_mode = codes[np.where(stopping, last, mode)]
        updated = metrics_row(metrics, t, x, y, yaw, row_r, row_l, row_mode, radius, half)
        metrics = tuple(np.where(running, u, m) for u, m in zip(updated, metrics, strict=True))
        reason = np.where(stopping, end, reason)
        moving = running & ~stopping
        v, omega = radius * (phi_r + phi_l) / 2.0, radius * (phi_r - phi_l) / (2.0 * half)
        nx, ny, nyaw = arc_step(x, y, yaw, v, omega, dt)
        x, y, yaw = (np.where(moving, a, b) for a, b in ((nx, x), (ny, y), (nyaw, yaw)))
        steps = steps + moving
        running = moving
    return np.column_stack([steps, reason, steps * settings[:, 0], x, y, yaw,
                            *metrics_result(metrics)])  # fmt: skip


def test_the_compiled_loop_runs_the_kernels_as_numpy_does() -> None:
    rng = np.random.default_rng(11)
    n = 300
    starts = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    goals = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    starts[0] = goals[0]  # already there
    params = np.column_stack([rng.uniform(0.2, 2.0, n), np.full(n, 0.02), np.full(n, R),
                              np.full(n, L), rng.uniform(2.0, 10.0, n)])  # fmt: skip
    settings = np.tile([0.05, 40.0, 3.0, 15.0, 1.0, R, L, 0.0], (n, 1))
    settings[: n // 3, 1] = 2.0  # some time out
    compiled = run_robots(TOY, starts, goals, params, settings)
    expected = _numpy_loop(starts, goals, params, settings)
    assert compiled.shape == (n, len(OUTPUTS))
    compiled = compiled[:, : expected.shape[1]]  # the progress check's end state aside
    assert np.array_equal(compiled[:, :2], expected[:, :2])  # steps and reasons
    assert np.allclose(compiled, expected, rtol=1e-9, atol=1e-9)
    reasons = set(compiled[:, 1])
    assert {1.0, 2.0} <= reasons and compiled[0, 0] == 0
