"""The runs of a chunk in batches: runs that share everything but per-robot values.

The batch engines step many robots together; what may differ from robot to robot is
what the controller takes as arrays (the gains, tolerances and phi_norm: per-robot
parameters of the contract) and, for the vectorized engine, what its loop takes per
robot (time limit, progress check, dt, R and L). Every other setting (formulation,
projection, tolerance policy, backend settings) must be the same within a batch: the
runs are grouped by it.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from ..cases import Case
from ..config import Config
from ..control.laws import LAWS
from .axes import point_config
from .plan import Chunk

__all__ = ["CONTROLLER_ARRAYS", "Batch", "batches"]

CONTROLLER_ARRAYS = (
    ("control", "e_tol"), ("control", "yaw_tol"), ("control", "phi_norm"),
    *(
        (law.section, f.name)
        for law in LAWS.values()
        for f in fields(law.gains)
        if isinstance(f.default, float) and f.name != "phi_norm"
    ),
)  # fmt: skip
"""The settings a controller takes per robot (arrays of shape (N,),
:func:`posectl.jobs.control_parts`): the goal check and wheel limit of every law and
each law's numeric gains (the lecture law's in ``[control]``, the others' in
``[control.NAME]``)."""


@dataclass(frozen=True)
class Batch:
    """Runs of a chunk that one batch can run.

    Attributes
    ----------
    offsets : ndarray of int
        Positions of the runs within the chunk.
    configs : list of Config
        Each run's configuration: its point's (start and goal are the case's).
    cases : list of Case
        Each run's case.
    """

    offsets: NDArray[np.int64]
    configs: list[Config]
    cases: list[Case]

    @property
    def config(self) -> Config:
        """The first run's configuration: what the runs share."""
        return self.configs[0]

    def values(self, section: str, key: str) -> NDArray[np.float64]:
        """Each run's ``[section] key``, shape (N,)."""
        return np.array([getattr(getattr(c, section), key) for c in self.configs], dtype=float)


def _shared(config: Config, per_robot: Sequence[tuple[str, str]]) -> str:
    table = config.to_dict()
    for section, key in per_robot:
        table[section].pop(key, None)
    table["run"].pop("start", None)
    table["run"].pop("goal", None)
    return json.dumps(table, sort_keys=True)


def batches(chunk: Chunk, per_robot: Sequence[tuple[str, str]], size: int = 0) -> Iterator[Batch]:
    """The chunk's runs grouped by everything but ``per_robot``, in batches of at most
    ``size`` runs (0: no limit), each in run order."""
    runs = np.arange(chunk.start, chunk.stop, dtype=np.int64)
    count = len(chunk.cases)
    first = chunk.first_point
    points = range(first, chunk.point_of(chunk.stop - 1) + 1) if chunk.runs else range(0)
    # once per point: building a configuration is slow
    configs = [point_config(chunk.base, chunk.axes, chunk.values[p - first]) for p in points]
    if all(place in per_robot for axis in chunk.axes for place in axis.places):
        group = np.zeros(len(configs), dtype=np.int64)  # the points differ per robot only
    else:
        keys: dict[str, int] = {}
        group = np.array(
            [keys.setdefault(_shared(c, per_robot), len(keys)) for c in configs], dtype=np.int64
        )
    point = runs // count - first
    of_run = group[point]
    for g in range(int(group.max()) + 1 if len(group) else 0):
        members = np.flatnonzero(of_run == g)
        step = size or len(members)
        for begin in range(0, len(members), step):
            part = members[begin : begin + step]
            yield Batch(
                part.astype(np.int64),
                [configs[p] for p in point[part].tolist()],
                [chunk.cases[c] for c in (runs[part] % count).tolist()],
            )
