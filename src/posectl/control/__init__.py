"""Pose control: the controller contract and the lecture's system, one small part per job."""

from .checks import GoalChecker, ProgressChecker, goal_reached, progress_update
from .contract import Command, Controller, ControllerBase, KernelForm
from .generator import (
    InverseKinematicsGenerator,
    PseudoInverseGenerator,
    ik_wheels,
    jacobian_pinv,
    pinv_wheels,
    wheel_jacobian,
)
from .law import PoseControlLaw, pose_control, pose_error
from .lecture import (
    FORMULATIONS,
    PROJECTIONS,
    TOLERANCES,
    LectureController,
    LectureGains,
    lecture_step,
    stability_warnings,
)
from .normalize import normalize
from .tolerance import LatchedTolerance, SquareTolerance, latched_inside, square_inside

__all__ = [
    "FORMULATIONS",
    "PROJECTIONS",
    "TOLERANCES",
    "Command",
    "Controller",
    "ControllerBase",
    "GoalChecker",
    "InverseKinematicsGenerator",
    "KernelForm",
    "LatchedTolerance",
    "LectureController",
    "LectureGains",
    "PoseControlLaw",
    "ProgressChecker",
    "PseudoInverseGenerator",
    "SquareTolerance",
    "goal_reached",
    "ik_wheels",
    "jacobian_pinv",
    "latched_inside",
    "lecture_step",
    "normalize",
    "pinv_wheels",
    "pose_control",
    "pose_error",
    "progress_update",
    "square_inside",
    "stability_warnings",
    "wheel_jacobian",
]
