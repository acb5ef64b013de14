"""The kernels compile with numba from their one source (posectl.kernels), and
importing posectl does not import numba."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from posectl.kernels import jitable, register_with_numba, select


@jitable
def _sample_law(e_x: float, e_y: float, yaw: float, k1: float, inside: bool) -> tuple[float, float]:
    theta = np.arctan2(e_y, e_x)
    turn = np.arctan2(np.sin(theta - yaw), np.cos(theta - yaw))
    return select(inside, 0.0, k1 * e_x), select(inside, 0.0, turn)


def test_importing_posectl_and_its_command_line_leaves_numba_alone() -> None:
    code = "import sys, posectl, posectl.cli, posectl.sweep; print('numba' in sys.modules)"
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert shown.stdout.strip() == "False"


def test_a_kernel_gives_the_same_numbers_compiled_and_on_arrays() -> None:
    import numba

    register_with_numba()

    @numba.njit
    def per_robot(e_x, e_y, yaw, k1, inside):  # type: ignore[no-untyped-def]
        out = np.empty((len(e_x), 2))
        for i in range(len(e_x)):
            out[i, 0], out[i, 1] = _sample_law(e_x[i], e_y[i], yaw[i], k1[i], inside[i])
        return out

    rng = np.random.default_rng(3)
    e_x, e_y, yaw = rng.uniform(-3, 3, (3, 1000))
    k1 = rng.uniform(0.1, 2.0, 1000)
    inside = rng.random(1000) < 0.3
    batch = np.column_stack(_sample_law(e_x, e_y, yaw, k1, inside))
    compiled = per_robot(e_x, e_y, yaw, k1, inside)
    assert np.allclose(compiled, batch, rtol=1e-14, atol=1e-15)
    assert np.all(compiled[inside] == 0.0)
    register_with_numba()  # idempotent


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all((a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))))


def test_the_compiled_shortcuts_give_numpys_bits() -> None:
    """fmod and remainder (exact shortcuts), maximum and minimum (no NaN cases) compiled
    equal NumPy's on arrays bit for bit, signed zeros and the edges of |x| < 2y included."""
    import numba

    from posectl.kernels import fmod, maximum, minimum, remainder

    register_with_numba()

    @numba.njit
    def each(x, y):  # type: ignore[no-untyped-def]
        out = np.empty((4, len(x)))
        for i in range(len(x)):
            out[0, i] = fmod(x[i], y[i])
            out[1, i] = remainder(x[i], y[i])
            out[2, i] = maximum(x[i], y[i])
            out[3, i] = minimum(x[i], y[i])
        return out

    two_pi = 2.0 * np.pi
    edges = [0.0, -0.0, two_pi, -two_pi, 2 * two_pi, -2 * two_pi, np.pi, -np.pi, 1e-300,
             -1e-320, 1e300, np.nextafter(two_pi, 0), np.nextafter(-two_pi, 0),
             np.nextafter(2 * two_pi, 0), -np.nextafter(2 * two_pi, 0)]  # fmt: skip
    x = np.concatenate([np.random.default_rng(5).uniform(-20.0, 20.0, 100_000), edges])
    x = np.concatenate([x, np.pi - x])
    for y_value in (two_pi, 1.0, 3.0):
        y = np.full_like(x, y_value)
        compiled = each(x, y)
        assert _same_bits(compiled[0], np.fmod(x, y))
        assert _same_bits(compiled[1], np.remainder(x, y))
        assert _same_bits(compiled[2], np.maximum(x, y))
        assert _same_bits(compiled[3], np.minimum(x, y))
    zeros = np.array([0.0, -0.0, -0.0, 0.0])
    other = np.array([-0.0, 0.0, -0.0, 0.0])
    assert _same_bits(each(zeros, other)[2], np.maximum(zeros, other))
    assert _same_bits(each(zeros, other)[3], np.minimum(zeros, other))
