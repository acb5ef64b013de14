"""The Pioneer P3DX in a running CoppeliaSim, as a :class:`~posectl.backends.base.Backend`.

One control step is one simulation step, paced by ``sim.step()`` in stepping
mode (CoppeliaSim waits for the client), never by sleeping. Per step, the requests
are: ``sim.step`` (answered ``_*wait*_`` until the step advanced, each ``_*wait*_``
one more round trip: the real add-on repeats it for its 2 ms queue window),
``sim.getSimulationTime`` (which also tells that the simulation stopped or paused),
``sim.getObjectMatrix`` of the base (the whole pose in one call) and
``sim.setJointTargetVelocity`` for each wheel; the travelled path is sent to a
drawing object ten points at a time (decoration: refused, it is one warning).

The robot starts where it stands, or, given a start pose (``[coppeliasim]
place_robot``), is placed there first with the simulation stopped.

The scene is left as it was found: the model's scripts are made inactive for the
run and restored after it, the drawing object is removed, a simulation posectl
started is stopped (and one it found running is left running), a robot posectl
placed is put back where it stood, nothing is saved.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ...errors import BackendError
from ...geometry import Pose
from ...robot import DiffDriveRobot
from ..base import FloatArray, RunEnded, SingleRobotBackend
from .objects import Geometry, find_object, measure_geometry, place_robot, planar_pose
from .remote import SIM, Remote, RemoteError, held_message

if TYPE_CHECKING:
    from ...config import CoppeliaSimSettings

__all__ = ["CoppeliaSimBackend"]

log = logging.getLogger(__name__)

_STOPPING = (
    SIM.simulation_stopped,
    SIM.simulation_advancing_abouttostop,
    SIM.simulation_advancing_lastbeforestop,
)
_PAUSED = (SIM.simulation_paused, SIM.simulation_advancing_lastbeforepause)
_DRAW_BATCH = 10  # path points per addDrawingObjectItem call
_DRAW_SPACING = 0.005  # m between drawn path points
_POLL = 0.01  # s between state polls while CoppeliaSim starts, stops or is paused
PAUSED_LINE = "posectl: simulation paused in CoppeliaSim: waiting for play (Ctrl-C to stop)"
"""Said once per pause, as soon as a step or the attach finds the simulation paused."""


class CoppeliaSimBackend(SingleRobotBackend):
    """The P3DX of a CoppeliaSim scene, over the ZMQ remote API (protocol 2).

    Connecting happens here: the robot, its motors and the goal object are looked up,
    and R and L measured, so that a CoppeliaSim that is not there, too old, or a
    scene without these objects fails before the run, with a message saying why;
    with ``settings.place_robot``, so does a simulation that is running (the robot
    can only be placed while it is stopped).

    Parameters
    ----------
    settings : CoppeliaSimSettings
        Host, port, object paths, timeouts.
    robot : DiffDriveRobot
        The configured robot description; R and L measured in the scene replace its
        values unless ``settings.geometry`` is ``robot``.
    """

    name = "coppeliasim"
    in_process = False  # one CoppeliaSim, driven from this process

    def __init__(self, settings: CoppeliaSimSettings, robot: DiffDriveRobot) -> None:
        self.settings = settings
        self.remote = Remote(
            settings.host, settings.port, settings.connect_timeout, settings.call_timeout
        )
        try:
            self._base = find_object(self.remote, settings.robot, "robot base", "--robot")
            self._left = find_object(self.remote, settings.left_motor, "left motor", "--left-motor")
            self._right = find_object(
                self.remote, settings.right_motor, "right motor", "--right-motor"
            )
            self._goal = (
                find_object(self.remote, settings.goal_object, "goal object", "--goal-object")
                if settings.goal_object
                else None
            )
            self._geometry = measure_geometry(self.remote, self._base, self._left, self._right)
            self.dt = float(self.remote.call("getSimulationTimeStep"))
            self._joint_max_velocity = self._max_velocity()
            if settings.place_robot:
                self._check_stopped()
        except BaseException:
            self.remote.close()
            raise
        self.robot, self._geometry_source = _robot_from(robot, self._geometry, settings.geometry)
        self._axle = (
            self._geometry.axle_in_base if settings.geometry == "scene" else (0.0, 0.0, 0.0)
        )
        self._pose = Pose(0.0, 0.0, 0.0)
        self._floor_z = 0.0
        self._sim_time = self._t0 = 0.0
        self._started = False  # posectl started the simulation (and stops it)
        # sim.intparam_stop_request_counter right after posectl's start (None: unknown):
        # another stop request since (the stop button, another client) makes the
        # simulation running now someone else's, even if it was restarted.
        self._stops_at_start: int | None = None
        self._pause_said = False  # the paused line was said for the pause in progress
        self._stepping = False  # posectl holds a stepping level
        self._model_property: int | None = None  # the robot's, to restore
        # The base's world pose [x, y, z, qx, qy, qz, qw] before posectl first placed
        # it, to put it back at close (a stop restores the pose of the last start only).
        self._home: list[float] | None = None
        self._placed = False  # this run's robot was placed at its start
        self._drawing: int | None = None
        self._path: list[float] = []
        self._last_drawn: tuple[float, float] | None = None
        self._points_drawn = 0
        self._drawing_failed = ""  # why the path is not drawn (a warning said so), or ""
        self._steps = 0
        self._trips_at_reset = self._trips_at_step = 0
        self._requests_at_reset = self._requests_at_step = 0
        self._closed = False

    # -- Backend --------------------------------------------------------------------------

    def reset(self, starts: FloatArray | None) -> FloatArray:
        """The start policy: the robot starts where it stands in the scene, unless
        ``[coppeliasim] place_robot`` asks to place it at ``starts`` first."""
        if starts is not None:
            self.one_start(starts)  # one robot, even where its start is not used
        return super().reset(starts if self.settings.place_robot else None)

    def pace(self, wall_start: float) -> None:
        """CoppeliaSim paces itself (its real-time mode, its own stepping)."""

    def reset_pose(self, start: Pose | None) -> Pose:
        """Take over the robot, with the simulation running in stepping mode.

        ``start`` None: the robot starts where it stands. A stopped simulation is
        started (and stopped again by :meth:`close`); a running one is attached to
        and left running.

        ``start`` a pose (m, m, rad): the robot is first placed so that its wheel
        axle's midpoint is there (:func:`~.objects.place_robot`), which needs the
        simulation stopped; then it is started. A simulation that posectl started
        for an earlier run on this backend is stopped for that; one the user runs
        raises :class:`BackendError` (reason ``simulation-running``). :meth:`close`
        puts the robot back where it stood before the first placement.
        """
        if int(self.remote.call("getSimulationState")) in _STOPPING[1:]:
            self._release_stepping()  # the stop waits for this level's next step
        state = self._wait_state(lambda s: s not in _STOPPING[1:], "finish stopping", held=True)
        if start is not None:
            if state != SIM.simulation_stopped and self._ours():
                # Ours, from the last run on this backend: stopping it puts the robot
                # back at that run's start, and resets every stepping level.
                self.remote.call("stopSimulation")
                state = self._wait_state(lambda s: s == SIM.simulation_stopped, "stop")
                self._stepping = False
            if state != SIM.simulation_stopped:
                raise self._running_error()
            before = place_robot(self.remote, self._base, self._axle, start)
            if self._home is None:
                self._home = before
        self._placed = start is not None
        self._neutralise_script()
        # Stepping before the start: CoppeliaSim then waits for the first sim.step
        # instead of running steps of its own while this client catches up. A stop
        # resets every client's stepping level, so it is taken again for every run;
        # the stop button does not, and then the level is brought back to one.
        self.remote.take_stepping()
        self._stepping = True
        if state == SIM.simulation_stopped:
            # Marked first: should the request's reply be lost, close still stops it.
            self._started = True
            self._stops_at_start = None
            self.remote.call("startSimulation")
            self._wait_state(lambda s: bool(s & SIM.simulation_advancing), "start")
            self._stops_at_start = self._stop_requests()
        else:
            self._started = self._ours()  # an earlier run's, or one posectl attached to
        self._pause_said = False
        if state in _PAUSED:
            self._say_paused()
        self._create_drawing()
        self._sim_time = self._t0 = float(self.remote.call("getSimulationTime"))
        self._read_pose()
        self._steps = 0
        self._trips_at_reset = self._trips_at_step = self.remote.round_trips
        self._requests_at_reset = self._requests_at_step = self.remote.requests
        return self._pose

    def localize_pose(self) -> Pose:
        """The pose of the wheel axle's midpoint, read once per step (m, m, rad)."""
        return self._pose

    def command_wheels(self, phi_r: float, phi_l: float) -> None:
        self.remote.call("setJointTargetVelocity", self._right, float(phi_r))
        self.remote.call("setJointTargetVelocity", self._left, float(phi_l))

    def step(self) -> None:
        """Advance exactly one simulation step (``sim.step``), then read the pose.

        Raises :class:`RunEnded` (``simulation-stopped``) when the user stopped, or
        stopped and restarted, the simulation; waits while it is paused.
        """
        before = self._sim_time
        for _ in range(100):
            if not self.remote.step():
                self._held()
            now = float(self.remote.call("getSimulationTime"))
            if now > before:
                break
            state = int(self.remote.call("getSimulationState"))
            if now < before or state in _STOPPING:
                raise RunEnded(
                    "simulation-stopped",
                    f"the simulation was stopped in CoppeliaSim at t = {before - self._t0:.2f} s",
                )
            if state in _PAUSED:
                # Paused by the user: say so, and wait, however long, for play or stop.
                self._say_paused()
                state = self._wait_state(lambda s: s not in _PAUSED, "resume", timeout=math.inf)
                self._pause_said = False
                if state in _STOPPING:
                    raise RunEnded(
                        "simulation-stopped", "the simulation was stopped while it was paused"
                    )
            # Otherwise the start has not taken effect yet: step again.
        else:
            raise BackendError(
                f"the simulation of CoppeliaSim at {self.remote.endpoint} does not advance",
                reason="backend-error",
            )
        self._sim_time = now
        self._read_pose()
        self._draw()
        self._steps += 1
        self._trips_at_step = self.remote.round_trips
        self._requests_at_step = self.remote.requests

    @property
    def time(self) -> float:
        return self._sim_time - self._t0

    def goal_pose(self) -> Pose | None:
        """The pose of the goal object (its origin, and the heading of its x axis)."""
        if self._goal is None:
            return None
        return planar_pose(self._matrix(self._goal))

    def stop(self) -> None:
        if self.remote.usable:
            self.command_wheels(0.0, 0.0)

    def info(self) -> dict[str, Any]:
        steps = self._steps
        trips = self._trips_at_step - self._trips_at_reset
        requests = self._requests_at_step - self._requests_at_reset
        version = self.remote.version
        return {
            "endpoint": self.remote.endpoint,
            "protocol": 2,
            "coppeliasim_version": str(version) if version is not None else None,
            "robot_path": self.settings.robot,
            "left_motor_path": self.settings.left_motor,
            "right_motor_path": self.settings.right_motor,
            "goal_object_path": self.settings.goal_object or None,
            "dt_s": self.dt,
            "stepping": "synchronous: one sim.step per control step",
            "simulation": "started by posectl" if self._started else "attached (left running)",
            "start": (
                "robot placed at the start pose, put back where it stood after"
                if self._placed
                else "where the robot stood in the scene"
            ),
            "stock_script": (
                "neutralised for the run (model scripts inactive), restored after"
                if self._model_property is not None
                else "already inactive"
            ),
            "geometry_source": self._geometry_source,
            "measured_wheel_radius_m": self._geometry.wheel_radius,
            "measured_half_track_m": self._geometry.half_track,
            "axle_in_base_m": list(self._axle),
            "joint_max_velocity_rad_s": self._joint_max_velocity,
            "control_steps": steps,
            "round_trips_total": trips,
            "round_trips_per_step": trips / steps if steps else None,
            "requests_per_step": requests / steps if steps else None,
            "waits_per_step": (trips - requests) / steps if steps else None,
            "path_points_drawn": self._points_drawn,
            "path_drawing": f"not drawn: {self._drawing_failed}"
            if self._drawing_failed
            else "drawn",
        }

    def close(self) -> None:
        """Zero the wheels, remove the path, stop a simulation posectl started, restore
        the model's scripts, put a robot posectl placed back where it stood, release the
        connection. Never raises; safe to repeat."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self.remote.reopen(min(self.settings.connect_timeout, 2.0)):
                log.warning(
                    "posectl: warning: CoppeliaSim at %s does not answer: could not zero the "
                    "wheels, remove the drawn path or restore the scene",
                    self.remote.endpoint,
                )
                return
            self._restore()
        except BackendError as exc:
            log.warning("posectl: warning: while leaving CoppeliaSim: %s", exc)
        finally:
            self.remote.close()

    # -- inside ---------------------------------------------------------------------------

    def _restore(self) -> None:
        self.command_wheels(0.0, 0.0)
        if self._drawing is not None:
            self._cosmetic("removeDrawingObject", self._drawing)
            self._drawing = None
        ours = self._ours()
        if ours and int(self.remote.call("getSimulationState")) not in _STOPPING:
            self.remote.call("stopSimulation")  # also resets every stepping level
        self._release_stepping()
        state = self._wait_state(
            (lambda s: s == SIM.simulation_stopped) if ours else (lambda s: s not in _STOPPING[1:]),
            "stop" if ours else "finish stopping",
        )
        if self._model_property is not None:
            self.remote.call("setModelProperty", self._base, self._model_property)
            self._model_property = None
        if self._home is not None:
            # Only placed with the simulation stopped, which posectl then started and
            # has just stopped: CoppeliaSim has restored the placed pose, not this one.
            # A simulation restarted by the user is left alone, and the robot in it.
            if state == SIM.simulation_stopped:
                self.remote.call("setObjectPose", self._base, self._home, SIM.handle_world)
            else:
                log.warning(
                    "posectl: warning: the simulation was restarted in CoppeliaSim at %s and is "
                    "left running: the robot is not put back where it stood before the run",
                    self.remote.endpoint,
                )
            self._home = None

    def _release_stepping(self) -> None:
        """Give up posectl's stepping level. Needed in every case: the stop button keeps
        levels, and waits for the next step of every client that holds one (the last
        pass before a stop is a step), as does every later simulation."""
        if self._stepping:
            self.remote.call("setStepping", False)
            self._stepping = False

    def _held(self) -> None:
        """``sim.step`` did not return within the call timeout although CoppeliaSim kept
        answering; the remote ended this client (and its stepping level) to get out."""
        self._stepping = False
        state = int(self.remote.call("getSimulationState"))
        version = self.remote.version
        if state in _STOPPING and (version is None or version.stop_button_hangs_step):
            # CoppeliaSim 4.6.0-rev0..8 after the stop button: sim.step never returns.
            # Later, a stop in progress here is one that waits for the holder's step.
            raise RunEnded(
                "simulation-stopped",
                f"the simulation was stopped in CoppeliaSim at t = {self.time:.2f} s (the step "
                f"in progress did not return: CoppeliaSim {self.remote.version})",
            )
        raise BackendError(
            held_message(self.remote.endpoint, self.settings.call_timeout, self._ours()),
            reason="simulation-held",
        )

    def _stop_requests(self) -> int | None:
        """CoppeliaSim's count of stop requests (``sim.intparam_stop_request_counter``);
        None where it cannot be read."""
        return self.remote.int_param(
            "intparam_stop_request_counter", SIM.intparam_stop_request_counter
        )

    def _ours(self) -> bool:
        """True while the simulation is the one posectl started: no stop was requested
        since (a stop and a restart by the user make the running one theirs)."""
        if not self._started:
            return False
        if self._stops_at_start is None:
            return True  # the counter cannot be read: as before, posectl's until stopped
        return self._stop_requests() == self._stops_at_start

    def _say_paused(self) -> None:
        if not self._pause_said:
            self._pause_said = True
            log.warning(PAUSED_LINE)

    def _running_error(self) -> BackendError:
        return BackendError(
            "the robot cannot be placed while the simulation is running in CoppeliaSim at "
            f"{self.remote.endpoint}: stop the simulation first (or, with posectl run, leave "
            "out --start to start from where the robot stands)",
            reason="simulation-running",
        )

    def _check_stopped(self) -> None:
        """Fail now, before any run, when the robot is to be placed and the user's
        simulation is running or paused (the reset waits for one that is stopping)."""
        state = int(self.remote.call("getSimulationState"))
        if state not in _STOPPING:
            raise self._running_error()

    def _neutralise_script(self) -> None:
        """Make the robot model's scripts inactive (the stock one drives the motors).

        ``modelproperty_scripts_inactive`` covers the 4.7+ script objects and the
        legacy child scripts alike, and is undone exactly by restoring the property.
        """
        prop = int(self.remote.call("getModelProperty", self._base))
        is_model = (prop & SIM.modelproperty_not_model) != SIM.modelproperty_not_model
        if is_model and not prop & SIM.modelproperty_scripts_inactive:
            self.remote.call(
                "setModelProperty", self._base, prop | SIM.modelproperty_scripts_inactive
            )
            self._model_property = prop

    def _wait_state(
        self,
        done: Callable[[int], bool],
        what: str,
        timeout: float | None = None,
        held: bool = False,
    ) -> int:
        """Poll the simulation state until ``done(state)`` (at most ``timeout`` s, the
        call timeout by default); returns the state reached. ``held``: a stop that does
        not finish, posectl holding no level, is held by another client's (so said)."""
        limit = self.settings.call_timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        while True:
            state = int(self.remote.call("getSimulationState"))
            if done(state):
                return state
            if time.monotonic() > deadline:
                if held and state in _STOPPING[1:]:
                    raise BackendError(
                        held_message(self.remote.endpoint, limit, released=False),
                        reason="simulation-held",
                    )
                raise BackendError(
                    f"CoppeliaSim at {self.remote.endpoint} did not {what} its simulation "
                    f"within {limit:g} s (state {state})",
                    reason="backend-error",
                )
            time.sleep(_POLL)  # waiting for CoppeliaSim's own main loop, not pacing

    def _matrix(self, handle: int) -> list[float]:
        matrix = self.remote.call("getObjectMatrix", handle, SIM.handle_world)
        if not isinstance(matrix, list) or len(matrix) != 12:
            raise BackendError(f"sim.getObjectMatrix returned {matrix!r}", reason="backend-error")
        return [float(v) for v in matrix]

    def _read_pose(self) -> None:
        m = self._matrix(self._base)
        self._pose = planar_pose(m, self._axle)
        ax, ay, az = self._axle
        self._floor_z = m[11] + m[8] * ax + m[9] * ay + m[10] * az - self.robot.wheel_radius

    def _cosmetic(self, func: str, *args: Any, after_refusal: bool = False) -> Any:
        """A call that only decorates the scene (the drawn path): refused, it gives one
        warning and the drawing stops; the run goes on. A lost connection still ends it.
        ``after_refusal``: try it even after a refusal (to remove what was drawn)."""
        if self._drawing_failed and not after_refusal:
            return None
        try:
            return self.remote.call(func, *args)
        except RemoteError as exc:
            if not self._drawing_failed:
                self._drawing_failed = str(exc)
                log.warning(
                    "posectl: warning: the travelled path is not drawn in the scene (%s); the "
                    "run goes on without it", exc,
                )  # fmt: skip
            self._drawing, self._path = None, []
            return None

    def _create_drawing(self) -> None:
        if not self.remote.has("addDrawingObject") or self._drawing_failed:
            return
        if self._drawing is not None:  # the path of an earlier run on this backend
            self._cosmetic("removeDrawingObject", self._drawing)
        handle = self._cosmetic(
            "addDrawingObject", SIM.drawing_linestrip | SIM.drawing_cyclic, 3.0, 0.0,
            SIM.handle_world, 20000, [1.0, 0.5, 0.0],
        )  # fmt: skip
        self._drawing = int(handle) if isinstance(handle, int) else None
        self._path, self._last_drawn = [], None

    def _draw(self) -> None:
        """Add the pose to the travelled path; send the points ten at a time."""
        if self._drawing is None:
            return
        here = (self._pose.x, self._pose.y)
        if self._last_drawn is not None and math.dist(here, self._last_drawn) < _DRAW_SPACING:
            return
        self._last_drawn = here
        self._path += [here[0], here[1], self._floor_z + 0.005]
        if len(self._path) >= 3 * _DRAW_BATCH:
            points = len(self._path) // 3
            drawing = self._drawing
            self._cosmetic("addDrawingObjectItem", drawing | SIM.handleflag_addmultiple, self._path)
            if self._drawing is None:  # refused: remove what was drawn, if that works
                self._cosmetic("removeDrawingObject", drawing, after_refusal=True)
                return
            self._points_drawn += points
            self._path = []

    def _max_velocity(self) -> float | None:
        try:
            value = self.remote.call("getObjectFloatParam", self._right, SIM.jointfloatparam_maxvel)
        except BackendError:
            return None
        return float(value) if isinstance(value, int | float) else None


def _robot_from(
    configured: DiffDriveRobot, measured: Geometry, source: str
) -> tuple[DiffDriveRobot, dict[str, str]]:
    """The robot description to control with, and where R and L came from."""
    if source != "scene":
        return configured, {"wheel_radius": "robot settings", "half_track": "robot settings"}
    radius = measured.wheel_radius or configured.wheel_radius
    half_track = measured.half_track or configured.half_track
    origin = {
        "wheel_radius": "scene" if measured.wheel_radius else "robot settings (not measurable)",
        "half_track": "scene" if measured.half_track else "robot settings (not measurable)",
    }
    robot = DiffDriveRobot(
        configured.name,
        radius,
        half_track,
        configured.max_wheel_speed,
        configured.body_length,
        configured.body_width,
    )
    return robot, origin
