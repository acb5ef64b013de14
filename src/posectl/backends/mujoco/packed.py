"""Several P3DX robots in one MuJoCo model: the physics a batch steps its robots in.

MuJoCo's cost of one ``mj_step`` of the single P3DX model (about 6 µs) is a third fixed
cost per call; a model holding G copies of the robot shares it, so that one step of G
robots costs about 4 µs each (docs/mujoco.md). :func:`packed_model` builds that model
from the single model's MJCF (``mujoco.MjSpec``): the world of the single model (its
floor, light, options and defaults) and G copies of its robot, the ``chassis`` body's
subtree with its joints, geoms and motors, attached under the prefixes ``r0/`` … so
that robot k's coordinates are the k-th block of each MjData array, in the single
model's order (:class:`RobotBlock`).

The robots never touch one another; each touches the world as in the single model:
no geom collides by its contype/conaffinity bits, and each pair of a robot's geom and a
world geom whose bits let them touch in the single model is an explicit ``<pair>``
with the contact parameters MuJoCo itself mixes for that contact
(:func:`contact_parameters` reads them off MuJoCo's collision detection in the single
model), which also skips the broad phase. Constraint islands are off (one solve for the whole
model is cheaper than finding the islands at each step). A robot's own geoms are not
paired: in the P3DX only the three tyres collide, and they never meet.

The robots of a model share its solver's iterations, so a robot's motion agrees with
its single run to about 1e-14 m rather than bit for bit (tests/test_mujoco_batch.py).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from ...errors import BackendError

__all__ = ["ROBOT_BODY", "RobotBlock", "contact_parameters", "packed_model"]

ROBOT_BODY = "chassis"
"""The body whose subtree is the robot (the rest of the MJCF is its world)."""

_PROBE_MARGIN_M = 1e6
"""The margin that makes every pair of geoms that may touch report a contact."""


@dataclass(frozen=True, slots=True)
class RobotBlock:
    """The sizes of one robot's block of each MjData array, and where its chassis'
    free joint starts in its qpos block.

    Attributes
    ----------
    nq, nv, na, nu : int
        Positions, velocities (and warm start), actuator activations, controls.
    free_qpos : int
        Offset of the chassis' free joint (x, y, z, quaternion) in the qpos block.
    """

    nq: int
    nv: int
    na: int
    nu: int
    free_qpos: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> RobotBlock:
        """The block of the single model's robot (the whole single model's state)."""
        return cls(model.nq, model.nv, model.na, model.nu,
                   int(model.joint(ROBOT_BODY).qposadr[0]))  # fmt: skip


def contact_parameters(model: mujoco.MjModel, g1: int, g2: int) -> dict[str, object]:
    """The parameters of the contact between geoms ``g1`` and ``g2`` of a compiled
    model as MuJoCo's own collision detection mixes them for a contact found by the
    geoms' bits, as keyword values of an ``MjsPair``.

    Nothing of MuJoCo's mixing rules is restated here (they change between releases:
    4.2 dropped ``geom_solmix`` from ``MjModel``). MuJoCo computes them: the two geoms
    are made to touch in a copy of the model (``g1``'s margin widened so that its
    collision function reports a contact at any distance), and the contact's condim,
    friction, solref, solreffriction, solimp and adhesion are read off ``mj_forward``'s
    contact list; the margin and the gap are left undefined (NaN), which MuJoCo's
    compiler fills from the geoms as its collision detection does.

    Raises
    ------
    BackendError
        When MuJoCo reports no contact between the two geoms (a pair it cannot collide).
    """
    probe = copy.copy(model)
    probe.geom_margin[g1] = _PROBE_MARGIN_M
    data = mujoco.MjData(probe)
    mujoco.mj_forward(probe, data)
    found = [c for c in range(data.ncon) if {int(g) for g in data.contact.geom[c]} == {g1, g2}]
    if not found:
        raise BackendError(
            f"this MJCF does not pack: MuJoCo finds no contact between geoms "
            f"{model.geom(g1).name!r} and {model.geom(g2).name!r}"
        )
    contact = data.contact[found[0]]
    parameters: dict[str, object] = {
        "condim": int(contact.dim),
        "friction": [float(f) for f in contact.friction],
        "solref": [float(r) for r in contact.solref],
        "solreffriction": [float(r) for r in contact.solreffriction],
        "solimp": [float(i) for i in contact.solimp],
        "margin": math.nan,
        "gap": math.nan,
    }
    if hasattr(contact, "adhesion"):  # MuJoCo 4's adhesion, carried by the pair
        parameters["adhesion"] = float(contact.adhesion)
    return parameters


def _collides(model: mujoco.MjModel, g1: int, g2: int) -> bool:
    """Whether the bits of geoms ``g1`` and ``g2`` let them touch."""
    return bool(model.geom_contype[g1] & model.geom_conaffinity[g2]) or bool(
        model.geom_contype[g2] & model.geom_conaffinity[g1]
    )


def packed_model(single: mujoco.MjModel, xml: str, robots: int) -> mujoco.MjModel:
    """A model of ``robots`` copies of ``single``'s robot on its world (module doc).

    ``single`` is the compiled single model of the MJCF text ``xml``; its physics step
    and its motors' control ranges (which the backend may set after compiling) are
    carried over. Models are compiled once per process and shared: do not change them.

    Raises
    ------
    BackendError
        When the single model's world has state of its own (anything but static geoms:
        it would be shared by all robots) or a colliding geom has no name.
    """
    ranges = tuple(map(float, single.actuator_ctrlrange.ravel()))
    return _compiled(xml, robots, float(single.opt.timestep), ranges)


@lru_cache(maxsize=8)
def _robot(xml: str) -> tuple[RobotBlock, tuple[tuple[str, str, dict[str, object]], ...]]:
    """The robot of the MJCF ``xml``: its block, and its (world geom, robot geom, contact
    parameters) pairs; checked once per MJCF, whatever the number of robots."""
    single = mujoco.MjModel.from_xml_string(xml)
    robot = single.body(ROBOT_BODY).id
    in_robot = [_in_subtree(single, int(single.geom_bodyid[g]), robot) for g in range(single.ngeom)]
    joints_outside = any(
        not _in_subtree(single, int(single.jnt_bodyid[j]), robot) for j in range(single.njnt)
    )
    if joints_outside or (single.nmocap or single.neq or single.ntendon or single.nsensor
                          or single.npair or single.nexclude or single.nplugin):  # fmt: skip
        raise BackendError("this MJCF does not pack: its world must hold only static geoms")
    pairs: list[tuple[str, str, dict[str, object]]] = []
    for w in range(single.ngeom):
        for g in range(single.ngeom):
            if in_robot[g] and not in_robot[w] and _collides(single, w, g):
                names = single.geom(w).name, single.geom(g).name
                if not all(names):
                    raise BackendError("this MJCF does not pack: its colliding geoms need names")
                pairs.append((*names, contact_parameters(single, w, g)))
    return RobotBlock.of(single), tuple(pairs)


@lru_cache(maxsize=32)
def _compiled(xml: str, robots: int, timestep: float, ranges: tuple[float, ...]) -> mujoco.MjModel:
    block, pairs = _robot(xml)
    parent = mujoco.MjSpec.from_string(xml)
    parent.delete(parent.body(ROBOT_BODY))
    for actuator in list(parent.actuators):
        parent.delete(actuator)
    for geom in parent.worldbody.geoms:
        geom.contype = geom.conaffinity = 0
    for k in range(robots):
        child = mujoco.MjSpec.from_string(xml)
        for geom in child.geoms:
            geom.contype = geom.conaffinity = 0
        parent.worldbody.add_frame().attach_body(child.body(ROBOT_BODY), f"r{k}/", "")
        for world, geom, parameters in pairs:
            parent.add_pair(geomname1=world, geomname2=f"r{k}/{geom}", **parameters)
    model = parent.compile()
    model.opt.timestep = timestep
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    model.actuator_ctrlrange[:] = np.tile(np.reshape(ranges, (-1, 2)), (robots, 1))
    # robot k's coordinates: the k-th block of each array
    sizes = (model.nq, model.nv, model.nu, model.na)
    starts = [model.joint(f"r{k}/{ROBOT_BODY}").qposadr[0] for k in range(robots)]
    if sizes != (robots * block.nq, robots * block.nv, robots * block.nu, robots * block.na) or (
        starts != [k * block.nq + block.free_qpos for k in range(robots)]
    ):
        raise BackendError("this MJCF does not pack: its robot's coordinates are not one block")
    return model


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Whether ``body`` is ``root`` or one of its descendants."""
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False
