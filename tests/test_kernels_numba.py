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
