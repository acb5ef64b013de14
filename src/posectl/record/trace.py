"""The trace: one row per control step, kept in memory and written as CSV.

Rows are appended as whole tuples, so a run interrupted at any moment leaves a
consistent trace behind.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..control.controller import ControlStep
from ..geometry import Pose
from ..robot import DiffDriveRobot

__all__ = ["CORE_COLUMNS", "Trace", "path_deviation", "polyline_distances"]

CORE_COLUMNS = (
    "t",  # simulated time, s
    "x", "y", "yaw",  # localized pose the controller saw: m, m, rad
    "e_x", "e_y", "e_yaw", "theta",  # errors (m, m, rad) and bearing (rad)
    "xc_dot", "yc_dot", "yawc_dot",  # pose control output: m/s, m/s, rad/s
    "v", "omega",  # body velocity from the generator: m/s, rad/s
    "phi_r", "phi_l",  # wheel speeds before normalization, rad/s
    "phi_r_n", "phi_l_n",  # wheel speeds sent to the motors, rad/s
    "mode",  # translate | rotate | reached | stop
)  # fmt: skip
"""The columns every trace has, in order; backends add their own after these."""

MODES = ("translate", "rotate", "reached", "stop")


class Trace:
    """Per-step records of a run.

    Parameters
    ----------
    extra_columns : sequence of str
        Names of the backend's extra columns (see ``Backend.extras``), after the
        core columns.
    """

    def __init__(self, extra_columns: Sequence[str] = ()) -> None:
        self.columns: tuple[str, ...] = CORE_COLUMNS + tuple(extra_columns)
        self._rows: list[tuple[float | str, ...]] = []

    def record(self, t: float, pose: Pose, step: ControlStep, extras: Mapping[str, float]) -> None:
        """Append the row of one control step."""
        e, task, w = step.error, step.task, step.wheels
        row: tuple[float | str, ...] = (
            t, pose.x, pose.y, pose.yaw, e.e_x, e.e_y, e.e_yaw, e.theta,
            task.xc_dot, task.yc_dot, task.yawc_dot, w.v, w.omega, w.phi_r, w.phi_l,
            step.phi_r_n, step.phi_l_n, step.mode,
            *(extras[name] for name in self.columns[len(CORE_COLUMNS):]),
        )  # fmt: skip
        self._rows.append(row)

    def __len__(self) -> int:
        return len(self._rows)

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """One numeric column as an array (``mode`` is numbered as in :data:`MODES`)."""
        index = self.columns.index(name)
        if name == "mode":
            return np.array([MODES.index(str(row[index])) for row in self._rows], dtype=float)
        return np.array([row[index] for row in self._rows], dtype=float)

    def modes(self) -> list[str]:
        """The ``mode`` column."""
        index = self.columns.index("mode")
        return [str(row[index]) for row in self._rows]

    def has(self, name: str) -> bool:
        """True when the trace has column ``name``."""
        return name in self.columns

    def rows(self) -> Iterable[tuple[float | str, ...]]:
        """The rows, in column order."""
        return iter(self._rows)

    def write_csv(self, path: Path) -> None:
        """Write the trace as CSV with a header (floats written exactly, repr)."""
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(self.columns)
            for row in self._rows:
                writer.writerow([repr(v) if isinstance(v, float) else v for v in row])

    @classmethod
    def read_csv(cls, path: Path) -> Trace:
        """Read a trace written by :meth:`write_csv`."""
        with path.open(newline="") as stream:
            reader = csv.reader(stream)
            header = next(reader)
            if tuple(header[: len(CORE_COLUMNS)]) != CORE_COLUMNS:
                # The caller names the file: this says only what is wrong in it.
                raise ValueError(f"unexpected header; expected {', '.join(CORE_COLUMNS[:4])}, …")
            trace = cls(header[len(CORE_COLUMNS) :])
            mode_index = header.index("mode")
            for row in reader:
                trace._rows.append(
                    tuple(v if i == mode_index else float(v) for i, v in enumerate(row))
                )
        return trace

    def true_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Ground-truth x (m), y (m) and yaw (rad) columns: ``x_true``/``y_true``/
        ``yaw_true`` where the backend records them (localization differs from the truth),
        else the localized ``x``/``y``/``yaw``. What the robot really did."""
        if self.has("x_true"):
            return self["x_true"], self["y_true"], self["yaw_true"]
        return self["x"], self["y"], self["yaw"]

    def path_length(self) -> float:
        """Length of the travelled (ground-truth) path, metres: the sum of the segments
        between rows."""
        if len(self) < 2:
            return 0.0
        x, y, _ = self.true_pose()
        return float(np.sum(np.hypot(np.diff(x), np.diff(y))))

    def sent_velocity(
        self, robot: DiffDriveRobot
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Forward speed v (m/s) and yaw rate omega (rad/s) as sent to the motors: the
        forward kinematics of the normalized wheel speeds ``phi_r_n``/``phi_l_n``."""
        phi_r, phi_l = self["phi_r_n"], self["phi_l_n"]
        r, half_track = robot.wheel_radius, robot.half_track
        return r * (phi_r + phi_l) / 2.0, r * (phi_r - phi_l) / (2.0 * half_track)

    def max_wheel_speed(self) -> float:
        """Largest wheel speed sent to the motors, rad/s."""
        if not self._rows:
            return 0.0
        return float(max(np.max(np.abs(self["phi_r_n"])), np.max(np.abs(self["phi_l_n"]))))


def polyline_distances(
    points: NDArray[np.float64], line: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance (m) from each of ``points`` (n x 2, m) to the polyline ``line`` (m x 2, m)."""
    if len(line) == 1:
        return np.asarray(np.linalg.norm(points - line[0], axis=1))
    start, end = line[:-1], line[1:]
    along = end - start
    length2 = np.maximum(np.einsum("ij,ij->i", along, along), 1e-18)
    rel = points[:, None, :] - start[None, :, :]
    t = np.clip(np.einsum("nmj,mj->nm", rel, along) / length2, 0.0, 1.0)
    nearest = start[None, :, :] + t[..., None] * along[None, :, :]
    return np.asarray(np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1))


def path_deviation(a: Trace, b: Trace) -> float:
    """Hausdorff distance between the ground-truth paths of two traces, metres: the
    farthest any point of either path lies from the other path (as polylines)."""
    xa, ya, _ = a.true_pose()
    xb, yb, _ = b.true_pose()
    pa, pb = np.column_stack([xa, ya]), np.column_stack([xb, yb])
    return float(max(polyline_distances(pa, pb).max(), polyline_distances(pb, pa).max()))
