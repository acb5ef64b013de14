"""The ``sim`` functions of the test double, each answering as CoppeliaSim's does (its
argument checks and error texts)."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from ...geometry import Pose
from .constants import (
    DUMMY,
    FILE_MISSING,
    INVALID_ARGUMENT,
    JOINT,
    MODELS_DIR,
    NOT_JOINT,
    NOT_SHAPE,
    OBJECT_MISSING,
    P3DX_MODEL_FILE,
    PATH_MISSING,
    SHAPE,
    SHAPE_BB_POSE_SINCE,
    WRONG_SIZE,
    WRONG_TYPE,
    C,
    StandinError,
)
from .maths import Matrix, from_euler, from_quaternion, to_euler, to_quaternion
from .world import Drawing, SceneObject, World


def _floats(value: Any, size: int) -> list[float]:
    if not isinstance(value, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise StandinError(WRONG_TYPE)
    if len(value) < size:
        raise StandinError(WRONG_SIZE)
    return [float(v) for v in value[:size]]


def _int(value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise StandinError(WRONG_TYPE)
    return value


def _vector_and_frame(args: tuple[Any, ...]) -> tuple[Any, Any]:
    """(value, relative-to) of a set-pose call in either argument order.

    CoppeliaSim 4.7's order is ``(handle, value, relative)``; the older
    ``(handle, relative, value)`` is still accepted.
    """
    second = args[1] if len(args) > 1 else None
    third = args[2] if len(args) > 2 else None
    if isinstance(second, list):
        return second, -1 if third is None else third
    return third, second


class SimApi:
    """The ``sim`` functions; each returns the tuple of its return values."""

    def __init__(self, world: World, stats: Counter[str]) -> None:
        self.w = world
        self.stats = stats

    def functions(self) -> dict[str, Callable[..., tuple[Any, ...]]]:
        return {name[2:]: getattr(self, name) for name in dir(self) if name.startswith("f_")}

    # objects
    def f_getObject(self, path: Any, options: Any = None) -> tuple[Any, ...]:
        if not isinstance(path, str):
            raise StandinError(WRONG_TYPE)
        options = options if isinstance(options, dict) else {}
        handle = self.w.find(path, int(options.get("index") or 0))
        if handle == -1 and not options.get("noError"):
            raise StandinError(PATH_MISSING)
        return (handle,)

    def f_getObjectAlias(self, handle: Any, options: Any = -1) -> tuple[Any, ...]:
        obj = self.w.get(handle)
        if options in (1, 2):
            return (self.w.path(obj.handle),)
        return (obj.alias,)

    def f_setObjectAlias(self, handle: Any, alias: Any) -> tuple[Any, ...]:
        if not isinstance(alias, str):
            raise StandinError(WRONG_TYPE)
        self.w.get(handle).alias = re.sub(r"[^A-Za-z0-9_]", "_", alias) or "_"
        return ()

    def f_getObjectType(self, handle: Any) -> tuple[Any, ...]:
        return (self.w.get(handle).kind,)

    def f_getObjectParent(self, handle: Any) -> tuple[Any, ...]:
        return (self.w.get(handle).parent,)

    def f_setObjectParent(
        self, handle: Any, parent: Any, keep_in_place: Any = True
    ) -> tuple[Any, ...]:
        obj = self.w.get(handle)
        if parent != -1:
            self.w.get(parent)
        rotation, position = self.w.world(obj.handle)
        obj.parent = parent
        if keep_in_place is not False:
            self.w.set_world(obj.handle, rotation, position)
        return ()

    def f_getObjectsInTree(self, base: Any, kind: Any = -2, options: Any = 0) -> tuple[Any, ...]:
        kind = -2 if kind is None else _int(kind)
        options = 0 if options is None else _int(options)
        if base == C["handle_scene"]:
            found = [o for o in self.w.scene_order() if not options & 2 or o.parent == -1]
        else:
            root = self.w.get(base)
            found = list(self.w.tree(root.handle))
            if options & 2:
                found = [root, *self.w.children(root.handle)]
            if options & 1:
                found = found[1:]
        return ([o.handle for o in found if kind == -2 or o.kind == kind],)

    def f_removeObjects(self, handles: Any) -> tuple[Any, ...]:
        if not isinstance(handles, list):
            raise StandinError(WRONG_TYPE)
        for handle in handles:
            self.w.get(handle)
        for handle in handles:
            self.w.remove(handle)
        return ()

    # poses
    def f_getObjectPosition(self, handle: Any, relative: Any = -1) -> tuple[Any, ...]:
        _, position = self.w.relative_pose(handle, relative)
        return ([float(v) for v in position],)

    def f_getObjectOrientation(self, handle: Any, relative: Any = -1) -> tuple[Any, ...]:
        rotation, _ = self.w.relative_pose(handle, relative)
        return (to_euler(rotation),)

    def f_getObjectQuaternion(self, handle: Any, relative: Any = -1) -> tuple[Any, ...]:
        rotation, _ = self.w.relative_pose(handle, relative)
        return (to_quaternion(rotation),)

    def f_getObjectPose(self, handle: Any, relative: Any = -1) -> tuple[Any, ...]:
        rotation, position = self.w.relative_pose(handle, relative)
        return ([float(v) for v in position] + to_quaternion(rotation),)

    def f_getObjectMatrix(self, handle: Any, relative: Any = -1) -> tuple[Any, ...]:
        rotation, position = self.w.relative_pose(handle, relative)
        m = np.hstack([rotation, position.reshape(3, 1)])
        return ([float(v) for v in m.reshape(-1)],)

    def _set(
        self, handle: Any, relative: Any, rotation: Matrix | None, position: Matrix | None
    ) -> None:
        obj = self.w.get(handle)
        frame_r, frame_p = self.w.frame(obj.handle, relative)
        world_r, world_p = self.w.world(obj.handle)
        if rotation is not None:
            world_r = frame_r @ rotation
        if position is not None:
            world_p = frame_p + frame_r @ position
        self.w.set_world(obj.handle, world_r, world_p)

    def f_setObjectPosition(self, handle: Any, *args: Any) -> tuple[Any, ...]:
        value, relative = _vector_and_frame((handle, *args))
        self._set(handle, relative, None, np.array(_floats(value, 3)))
        return ()

    def f_setObjectOrientation(self, handle: Any, *args: Any) -> tuple[Any, ...]:
        value, relative = _vector_and_frame((handle, *args))
        self._set(handle, relative, from_euler(_floats(value, 3)), None)
        return ()

    def f_setObjectPose(self, handle: Any, *args: Any) -> tuple[Any, ...]:
        value, relative = _vector_and_frame((handle, *args))
        pose = _floats(value, 7)
        self._set(handle, relative, from_quaternion(pose[3:]), np.array(pose[:3]))
        return ()

    # joints
    def _joint(self, handle: Any) -> SceneObject:
        obj = self.w.get(handle)
        if obj.kind != JOINT:
            raise StandinError(NOT_JOINT)
        return obj

    def f_setJointTargetVelocity(self, handle: Any, velocity: Any, *rest: Any) -> tuple[Any, ...]:
        joint = self._joint(handle)
        if not isinstance(velocity, int | float) or isinstance(velocity, bool):
            raise StandinError(WRONG_TYPE)
        joint.joint_target_velocity = float(velocity)
        return ()

    def f_getJointTargetVelocity(self, handle: Any) -> tuple[Any, ...]:
        return (self._joint(handle).joint_target_velocity,)

    def f_getJointVelocity(self, handle: Any) -> tuple[Any, ...]:
        return (self._joint(handle).joint_velocity,)

    def f_getJointPosition(self, handle: Any) -> tuple[Any, ...]:
        return (self._joint(handle).joint_angle,)

    def f_getObjectFloatParam(self, handle: Any, param: Any) -> tuple[Any, ...]:
        obj = self.w.get(handle)
        if param == C["jointfloatparam_maxvel"] and obj.kind == JOINT:
            return (obj.joint_max_velocity,)
        raise StandinError(INVALID_ARGUMENT)

    def f_getObjectInt32Param(self, handle: Any, param: Any) -> tuple[Any, ...]:
        return (self.w.get(handle).int_params.get(_int(param), 0),)

    def f_setObjectInt32Param(self, handle: Any, param: Any, value: Any) -> tuple[Any, ...]:
        self.w.get(handle).int_params[_int(param)] = _int(value)
        return ()

    # shapes and models
    def f_getShapeBB(self, handle: Any) -> tuple[Any, ...]:
        obj = self.w.get(handle)
        if obj.kind != SHAPE:
            raise StandinError(NOT_SHAPE)
        if self.w.version < SHAPE_BB_POSE_SINCE:
            return (list(obj.size),)
        return (list(obj.size), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])

    def f_setShapeColor(self, handle: Any, name: Any, component: Any, rgb: Any) -> tuple[Any, ...]:
        obj = self.w.get(handle)
        if obj.kind != SHAPE:
            raise StandinError(NOT_SHAPE)
        obj.color = _floats(rgb, 3)
        return ()

    def f_createDummy(self, size: Any) -> tuple[Any, ...]:
        return (self.w.add_object("Dummy", DUMMY),)

    def f_createPrimitiveShape(self, kind: Any, sizes: Any, options: Any = 0) -> tuple[Any, ...]:
        names = {1: "Plane", 2: "Disc", 3: "Cuboid", 4: "Sphere", 5: "Cylinder"}
        if _int(kind) not in names:
            raise StandinError(INVALID_ARGUMENT)
        sx, sy, sz = _floats(sizes, 3)
        handle = self.w.add_object(names[kind], SHAPE, size=(sx, sy, sz))
        # A new primitive shape is dynamic and respondable until told otherwise.
        self.w.objects[handle].int_params.update({C["shapeintparam_static"]: 0,
                                                 C["shapeintparam_respondable"]: 1})  # fmt: skip
        return (handle,)

    def f_loadModel(self, filename: Any, *rest: Any) -> tuple[Any, ...]:
        if not isinstance(filename, str):
            raise StandinError(WRONG_TYPE)
        if filename != P3DX_MODEL_FILE:
            raise StandinError(FILE_MISSING)
        return (self.w.add_p3dx(Pose(0.0, 0.0, 0.0), legacy=False),)

    def f_getModelProperty(self, handle: Any) -> tuple[Any, ...]:
        return (self.w.get(handle).model_property,)

    def f_setModelProperty(self, handle: Any, prop: Any) -> tuple[Any, ...]:
        self.w.get(handle).model_property = _int(prop)
        return ()

    def f_getInt32Param(self, param: Any) -> tuple[Any, ...]:
        version = self.w.version
        values = {
            C["intparam_program_full_version"]: version,
            C["intparam_program_version"]: version // 100,
            C["intparam_program_revision"]: version % 100,
            C["intparam_stop_request_counter"]: self.w.stop_requests,
        }
        if param not in values:
            raise StandinError(INVALID_ARGUMENT)
        return (values[param],)

    def f_getIntProperty(self, target: Any, name: Any, options: Any = None) -> tuple[Any, ...]:
        """The property API (4.8+), for the one property posectl reads."""
        if _int(target) != C["handle_app"] or not isinstance(name, str):
            raise StandinError(WRONG_TYPE)
        if name != "productVersionNb":
            raise StandinError(INVALID_ARGUMENT)
        return (self.w.version,)

    def f_getStringParam(self, param: Any) -> tuple[Any, ...]:
        if param == C["stringparam_modeldefaultdir"]:
            return (MODELS_DIR,)
        raise StandinError(INVALID_ARGUMENT)

    # simulation
    def f_getSimulationState(self) -> tuple[Any, ...]:
        return (self.w.state,)

    def f_getSimulationTime(self) -> tuple[Any, ...]:
        return (self.w.time,)

    def f_getSimulationTimeStep(self) -> tuple[Any, ...]:
        return (self.w.dt,)

    def f_startSimulation(self) -> tuple[Any, ...]:
        return (self.w.request_start(),)

    def f_pauseSimulation(self) -> tuple[Any, ...]:
        return (self.w.request_pause(),)

    def f_stopSimulation(self, wait: Any = None) -> tuple[Any, ...]:
        return (self.w.request_stop(),)

    # drawing objects
    def f_addDrawingObject(
        self, kind: Any, size: Any, tolerance: Any, parent: Any, max_items: Any, color: Any = None,
        *rest: Any,
    ) -> tuple[Any, ...]:  # fmt: skip
        handle = next(self.w._drawing_handles)
        count = _int(max_items) or 1000
        self.w.drawings[handle] = Drawing(
            _int(kind), float(size), _int(parent), count, _floats(color, 3) if color else None
        )
        return (handle,)

    def f_addDrawingObjectItem(self, handle: Any, data: Any) -> tuple[Any, ...]:
        base = _int(handle) & ~C["handleflag_addmultiple"]
        drawing = self.w.drawings.get(base)
        if drawing is None:
            raise StandinError(OBJECT_MISSING)
        if data is None:
            drawing.items.clear()
            return (1,)
        width = {0: 3, 1: 6, 8: 3}.get(drawing.kind & 0xFF, 3)
        if not isinstance(data, list):
            raise StandinError(WRONG_TYPE)
        values = _floats(data, max(width, len(data)))
        chunks = [values[i : i + width] for i in range(0, len(values) - width + 1, width)]
        if not handle & C["handleflag_addmultiple"]:
            chunks = chunks[:1]
        if (
            len(drawing.items) + len(chunks) > drawing.max_items
            and not drawing.kind & C["drawing_cyclic"]
        ):
            chunks = chunks[: max(0, drawing.max_items - len(drawing.items))]
        drawing.items.extend(chunks)
        del drawing.items[: max(0, len(drawing.items) - drawing.max_items)]
        return (1 if chunks else 0,)

    def f_removeDrawingObject(self, handle: Any) -> tuple[Any, ...]:
        if self.w.drawings.pop(_int(handle), None) is None:
            raise StandinError(OBJECT_MISSING)
        return ()
