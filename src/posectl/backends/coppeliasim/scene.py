"""The handout's scene, built in a running CoppeliaSim: a P3DX at the start pose and a
simple goal object, with a visible heading, at the goal pose.

Running it again moves the robot and the goal instead of adding others, so it can be
used to set up one case after another.
"""

from __future__ import annotations

import contextlib
import logging
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...errors import BackendError
from ...geometry import Pose
from .objects import measure_geometry, place_robot
from .remote import SIM, Remote, RemoteError

if TYPE_CHECKING:
    from ...config import CoppeliaSimSettings

__all__ = ["P3DX_MODEL", "SceneReport", "build_scene"]

log = logging.getLogger(__name__)

P3DX_MODEL = "/robots/mobile/pioneer p3dx.ttm"
"""The model file, relative to CoppeliaSim's model folder (``stringparam_modeldefaultdir``)."""

DEFAULT_GOAL_PATH = "/Goal"
_GOAL_DISC = (0.30, 0.30, 0.01)  # m: a flat disc on the floor...
_GOAL_ARROW = (0.20, 0.04, 0.012)  # m: ...and an arrow along its x axis, the heading
_GOAL_COLOR = [0.1, 0.8, 0.2]
_ARROW_COLOR = [0.9, 0.1, 0.1]
_ROOT_ALIAS = re.compile(r"^/([A-Za-z0-9_]+)$")
LEGACY_P3DX = "/Pioneer_p3dx"
"""The P3DX of scenes saved before CoppeliaSim 4.3 (the unique-alias path finds it anywhere)."""


@dataclass(frozen=True)
class SceneReport:
    """What :func:`build_scene` did.

    Attributes
    ----------
    robot_path, goal_path : str
        Paths of the robot base and the goal object (give them to ``posectl run``).
    robot_action : str
        ``loaded`` (the model was loaded) or ``moved`` (it was there already).
    goal_action : str
        ``created`` or ``moved``.
    start, goal : Pose
        Where the robot's wheel axle and the goal now are (m, m, rad).
    script_neutralised : bool
        True when the model's scripts were made inactive by this call.
    """

    robot_path: str
    robot_action: str
    goal_path: str
    goal_action: str
    start: Pose
    goal: Pose
    script_neutralised: bool

    def lines(self) -> list[str]:
        """One line per object, for printing."""
        script = "; its stock script made inactive" if self.script_neutralised else ""
        return [
            f"robot {self.robot_path}: {self.robot_action} at {_shown(self.start)}{script}",
            f"goal {self.goal_path}: {self.goal_action} at {_shown(self.goal)}",
        ]


def _shown(pose: Pose) -> str:
    return f"x {pose.x:.3f} m, y {pose.y:.3f} m, yaw {pose.yaw_deg:.1f}°"


def build_scene(settings: CoppeliaSimSettings, start: Pose, goal: Pose) -> SceneReport:
    """Put the P3DX at ``start`` and the goal object at ``goal`` in a running CoppeliaSim.

    Parameters
    ----------
    settings : CoppeliaSimSettings
        Host, port, timeouts; ``robot`` is the robot's path (loaded from the model
        file when absent), ``goal_object`` the goal's (``/Goal`` when empty).
    start : Pose
        Pose of the robot's wheel axle midpoint (m, m, rad).
    goal : Pose
        Goal pose (m, m, rad): the goal object's origin and the heading of its x axis.

    Raises
    ------
    BackendError
        CoppeliaSim cannot be reached, its simulation is not stopped, or the model
        cannot be loaded.
    """
    goal_path = settings.goal_object or DEFAULT_GOAL_PATH
    goal_alias = _ROOT_ALIAS.match(goal_path)
    robot_alias = _ROOT_ALIAS.match(settings.robot)
    remote = Remote(settings.host, settings.port, settings.connect_timeout, settings.call_timeout)
    try:
        state = int(remote.call("getSimulationState"))
        if state != SIM.simulation_stopped:
            raise BackendError(
                "the simulation is running in CoppeliaSim: stop it first (posectl scene edits "
                "the scene, and CoppeliaSim puts objects back where they were when it stops)",
                reason="simulation-running",
            )
        robot = remote.call("getObject", settings.robot, {"noError": True})
        robot_action = "moved"
        if not isinstance(robot, int) or robot < 0:
            if robot_alias is None:
                raise BackendError(
                    f"no robot at {settings.robot!r}, and posectl scene loads the P3DX only at a "
                    "path of one alias, like /PioneerP3DX",
                    reason="missing-object",
                )
            legacy = remote.call("getObject", LEGACY_P3DX, {"noError": True})
            if isinstance(legacy, int) and legacy >= 0:
                raise BackendError(
                    f"the scene holds a Pioneer P3DX from before CoppeliaSim 4.3 at "
                    f"{remote.call('getObjectAlias', legacy, 2)}, and posectl scene would load a "
                    f"second one: use it (posectl run --robot {LEGACY_P3DX} --left-motor "
                    f"{LEGACY_P3DX}_leftMotor --right-motor {LEGACY_P3DX}_rightMotor; for posectl "
                    "scene the same paths as robot, left_motor, right_motor in [coppeliasim] of "
                    "--config), or remove it from the scene",
                    reason="legacy-robot",
                )
            robot = _load_p3dx(remote)
            if remote.call("getObjectAlias", robot, -1) != robot_alias.group(1):
                remote.call("setObjectAlias", robot, robot_alias.group(1))
            robot_action = "loaded"
        robot_path = str(remote.call("getObjectAlias", robot, 2))
        _place_robot(remote, settings, robot, start)
        neutralised = _neutralise(remote, robot)
        handle = remote.call("getObject", goal_path, {"noError": True})
        goal_action = "moved"
        if not isinstance(handle, int) or handle < 0:
            if goal_alias is None:
                raise BackendError(
                    f"no goal object at {goal_path!r}, and posectl scene creates one only at a "
                    "path of one alias, like /Goal",
                    reason="missing-object",
                )
            handle = _create_goal(remote, goal_alias.group(1), goal)
            goal_action = "created"
        else:
            z = float(remote.call("getObjectPosition", handle, SIM.handle_world)[2])
            remote.call("setObjectPosition", handle, [goal.x, goal.y, z], SIM.handle_world)
            remote.call("setObjectOrientation", handle, [0.0, 0.0, goal.yaw], SIM.handle_world)
        return SceneReport(
            robot_path, robot_action, str(remote.call("getObjectAlias", handle, 2)), goal_action,
            start, goal, neutralised,
        )  # fmt: skip
    finally:
        remote.close()


def _load_p3dx(remote: Remote) -> int:
    folder = str(remote.call("getStringParam", SIM.stringparam_modeldefaultdir))
    path = folder.rstrip("/") + P3DX_MODEL
    try:
        return int(remote.call("loadModel", path))
    except RemoteError as exc:
        raise BackendError(
            f"CoppeliaSim could not load the Pioneer P3DX model {path!r}: {exc.server_message}",
            reason="backend-error",
        ) from None


def _place_robot(remote: Remote, settings: CoppeliaSimSettings, robot: int, start: Pose) -> None:
    """Move the base so that its wheel axle's midpoint is at ``start``, on the floor as it
    stood (:func:`~posectl.backends.coppeliasim.objects.place_robot`); the base's origin
    when the motors are not found."""
    axle = (0.0, 0.0, 0.0)
    left = remote.call("getObject", settings.left_motor, {"noError": True})
    right = remote.call("getObject", settings.right_motor, {"noError": True})
    if isinstance(left, int) and isinstance(right, int) and left >= 0 and right >= 0:
        axle = measure_geometry(remote, robot, left, right).axle_in_base
    place_robot(remote, robot, axle, start)


def _neutralise(remote: Remote, robot: int) -> bool:
    """Make the model's scripts inactive (the stock one drives the motors); True if changed."""
    prop = int(remote.call("getModelProperty", robot))
    if (prop & SIM.modelproperty_not_model) == SIM.modelproperty_not_model:
        return False
    if prop & SIM.modelproperty_scripts_inactive:
        return False
    remote.call("setModelProperty", robot, prop | SIM.modelproperty_scripts_inactive)
    return True


def _create_goal(remote: Remote, alias: str, goal: Pose) -> int:
    """A flat green disc with a red arrow along its x axis (static, not respondable).

    The disc is the goal; its colour and the arrow only show it: refused, they give one
    warning and the goal stays."""
    disc = _static_shape(remote, SIM.primitiveshape_cylinder, _GOAL_DISC)
    remote.call("setObjectAlias", disc, alias)
    remote.call("setObjectPosition", disc, [goal.x, goal.y, _GOAL_DISC[2] / 2], SIM.handle_world)
    remote.call("setObjectOrientation", disc, [0.0, 0.0, goal.yaw], SIM.handle_world)
    arrow: int | None = None
    try:
        remote.call("setShapeColor", disc, None, SIM.colorcomponent_ambient_diffuse, _GOAL_COLOR)
        arrow = _static_shape(remote, SIM.primitiveshape_cuboid, _GOAL_ARROW)
        remote.call("setObjectAlias", arrow, alias + "Heading")
        remote.call("setObjectPosition", arrow, [_GOAL_ARROW[0] / 2, 0.0, _GOAL_DISC[2] / 2], disc)
        remote.call("setObjectOrientation", arrow, [0.0, 0.0, 0.0], disc)
        remote.call("setShapeColor", arrow, None, SIM.colorcomponent_ambient_diffuse, _ARROW_COLOR)
        remote.call("setObjectParent", arrow, disc, True)
    except RemoteError as exc:
        log.warning(
            "posectl: warning: the goal /%s is there, but its colour or heading arrow is not (%s)",
            alias, exc,
        )  # fmt: skip
        if arrow is not None:
            with contextlib.suppress(RemoteError):
                remote.call("removeObjects", [arrow])
    return disc


def _static_shape(remote: Remote, kind: int, size: tuple[float, float, float]) -> int:
    shape = int(remote.call("createPrimitiveShape", kind, list(size), 0))
    # Static and not respondable: the robot drives onto the goal, it does not push it.
    remote.call("setObjectInt32Param", shape, SIM.shapeintparam_static, 1)
    remote.call("setObjectInt32Param", shape, SIM.shapeintparam_respondable, 0)
    return shape
