"""What the test double shares with CoppeliaSim: ``sim`` constants, its error texts, the
simulated P3DX's numbers."""

from __future__ import annotations

__all__ = ["CONSTANTS", "P3DX_MODEL_FILE", "StandinError"]

# sim constants, copied independently of the backend's own table from
# CoppeliaRobotics/zmqRemoteApi clients/cpp/RemoteAPIObjects.h.
CONSTANTS: dict[str, int] = {
    "handle_world": -1,
    "handle_all": -2,
    "handle_parent": -11,
    "handle_scene": -12,
    "handle_app": -13,
    "handleflag_addmultiple": 0x1000000,
    "object_shape_type": 0,
    "object_joint_type": 1,
    "object_dummy_type": 4,
    "object_proximitysensor_type": 5,
    "object_script_type": 17,
    "drawing_points": 0,
    "drawing_lines": 1,
    "drawing_linestrip": 8,
    "drawing_cyclic": 4096,
    "modelproperty_scripts_inactive": 512,
    "modelproperty_not_model": 0xF000,
    "stringparam_modeldefaultdir": 133,
    "jointfloatparam_maxvel": 2036,
    "primitiveshape_plane": 1,
    "primitiveshape_disc": 2,
    "primitiveshape_cuboid": 3,
    "primitiveshape_spheroid": 4,
    "primitiveshape_cylinder": 5,
    "shapeintparam_static": 3003,
    "shapeintparam_respondable": 3004,
    "colorcomponent_ambient_diffuse": 0,
    "intparam_program_version": 1,
    "intparam_stop_request_counter": 29,
    "intparam_program_revision": 30,
    "intparam_program_full_version": 39,
    "simulation_stopped": 0,
    "simulation_paused": 8,
    "simulation_advancing": 16,
    "simulation_advancing_running": 17,
    "simulation_advancing_lastbeforepause": 19,
    "simulation_advancing_lastbeforestop": 22,
}
C = CONSTANTS
STOPPED, PAUSED, RUNNING, LAST_BEFORE_STOP = 0, 8, 17, 22
SHAPE, JOINT, DUMMY, SENSOR, SCRIPT = 0, 1, 4, 5, 17
NOT_MODEL = 0xF000
SCRIPTS_INACTIVE = 512

MODELS_DIR = "/opt/CoppeliaSim/models"
P3DX_MODEL_FILE = MODELS_DIR + "/robots/mobile/pioneer p3dx.ttm"
"""What ``sim.getStringParam(sim.stringparam_modeldefaultdir) + '/robots/mobile/pioneer
p3dx.ttm'`` gives here; ``sim.loadModel`` knows only this file."""

# The simulated P3DX (the numbers course code uses; the model file itself is binary).
WHEEL_RADIUS = 0.0975  # m
HALF_TRACK = 0.1655  # m, half the 0.331 m wheel separation
BASE_HEIGHT = 0.1388  # m, height of the base object's origin above the floor
MOTOR_MAX_SPEED = 12.3  # rad/s, jointfloatparam_maxvel of the motor joints
SCRIPT_SPEED = 2.0  # rad/s, the stock Braitenberg script's v0 with no obstacle seen

SHAPE_BB_POSE_SINCE = 4_080_000
"""``sim.getShapeBB`` returns (size, pose) from 4.8; before, the size alone."""

PROPERTY_API_SINCE = 4_080_000
"""The property API (``sim.getIntProperty(sim.handle_app, 'productVersionNb')``...) from 4.8."""

DEFAULT_VERSION = 4_100_000
"""The CoppeliaSim the test double is by default: 4.10.0-rev0 (major·10⁶ + minor·10⁴ +
patch·100 + revision, as ``sim.intparam_program_full_version`` says)."""

REFUSED = "refused by the test server (told to refuse this call)."

LUA_LINE = 1193
"""CoppeliaSim prefixes errors raised in a sim function with the calling Lua line
("1193: in sim.getObject: object does not exist, ..."); clients match substrings."""

OBJECT_MISSING = "object does not exist."
PATH_MISSING = "object does not exist, or alias/path is ill formatted."
WRONG_TYPE = "one of the function's argument type is not correct."
WRONG_SIZE = "incorrect table size."
NOT_JOINT = "object is not a joint."
NOT_SHAPE = "object is not a shape."
FILE_MISSING = "file not found."
INVALID_ARGUMENT = "invalid argument."
V1_MISMATCH = "The client ZeroMQ remote API version does not match CoppeliaSim's version"


class StandinError(Exception):
    """An error a ``sim`` function raises (its message is CoppeliaSim's text)."""
