"""A URDF of the P3DX with a run's wheel radius R and half track L, for ``/robot_description``.

The body is a box of the robot's outline (``body_length`` x ``body_width``), centred on
the wheel axle as posectl draws it; ``base_link`` is the midpoint of the axle on the
floor (the pose posectl controls), the wheels are cylinders of radius R on continuous
joints at y = ±L (so the wheel separation is 2L, docs/derivation.md), their axes along
y, positive driving the robot forward. A caster keeps the body level; it is fixed
(the viewers need no transform for it).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..robot import DiffDriveRobot

__all__ = ["BASE_FRAME", "WHEEL_JOINTS", "p3dx_urdf", "wheel_link", "wheels_of_urdf"]

BASE_FRAME = "base_link"
"""The robot's frame: the midpoint of the wheel axle, x forward, z up."""

WHEEL_JOINTS = ("right_wheel_joint", "left_wheel_joint")
"""The wheel joints (right, left), as named in ``/joint_states``."""


def wheel_link(joint: str) -> str:
    """The link a wheel joint moves (``right_wheel_joint`` → ``right_wheel``)."""
    return joint.removesuffix("_joint")


_BODY_HEIGHT_M = 0.217  # the P3DX's body: 485 x 381 x 217 mm
_WHEEL_WIDTH_M = 0.047
_CASTER_RADIUS_M = 0.0375


def _origin(parent: ET.Element, xyz: tuple[float, float, float], rpy: str = "0 0 0") -> None:
    ET.SubElement(parent, "origin", xyz=" ".join(repr(value) for value in xyz), rpy=rpy)


def _link(robot: ET.Element, name: str, geometry: tuple[str, dict[str, str]],
          xyz: tuple[float, float, float], rgba: str, rpy: str = "0 0 0") -> None:  # fmt: skip
    link = ET.SubElement(robot, "link", name=name)
    visual = ET.SubElement(link, "visual")
    _origin(visual, xyz, rpy)
    shape = ET.SubElement(visual, "geometry")
    ET.SubElement(shape, geometry[0], geometry[1])
    material = ET.SubElement(visual, "material", name=f"{name}_colour")
    ET.SubElement(material, "color", rgba=rgba)


def p3dx_urdf(robot: DiffDriveRobot) -> str:
    """The URDF (XML text) of ``robot``: its R (m) and L (m) as the wheels' radius and
    half separation, its outline as the body."""
    r, half_track = robot.wheel_radius, robot.half_track
    root = ET.Element("robot", name=robot.name.replace(" ", "_"))
    ET.SubElement(root, "link", name=BASE_FRAME)
    body_z = r + _BODY_HEIGHT_M / 2 - 0.05
    box = f"{robot.body_length!r} {robot.body_width!r} {_BODY_HEIGHT_M!r}"
    _link(root, "chassis", ("box", {"size": box}), (0.0, 0.0, 0.0), "0.8 0.1 0.1 1")
    joint = ET.SubElement(root, "joint", name="chassis_joint", type="fixed")
    ET.SubElement(joint, "parent", link=BASE_FRAME)
    ET.SubElement(joint, "child", link="chassis")
    _origin(joint, (0.0, 0.0, body_z))
    cylinder = {"radius": repr(r), "length": repr(_WHEEL_WIDTH_M)}
    for name, side in zip(WHEEL_JOINTS, (-1.0, 1.0), strict=True):
        link = wheel_link(name)
        # the cylinder's axis is its z: turned onto y
        _link(root, link, ("cylinder", cylinder), (0.0, 0.0, 0.0), "0.1 0.1 0.1 1",
              f"{math.pi / 2!r} 0 0")  # fmt: skip
        joint = ET.SubElement(root, "joint", name=name, type="continuous")
        ET.SubElement(joint, "parent", link=BASE_FRAME)
        ET.SubElement(joint, "child", link=link)
        _origin(joint, (0.0, side * half_track, r))
        ET.SubElement(joint, "axis", xyz="0 1 0")
    sphere = {"radius": repr(_CASTER_RADIUS_M)}
    _link(root, "caster", ("sphere", sphere), (0.0, 0.0, 0.0), "0.3 0.3 0.3 1")
    joint = ET.SubElement(root, "joint", name="caster_joint", type="fixed")
    ET.SubElement(joint, "parent", link=BASE_FRAME)
    ET.SubElement(joint, "child", link="caster")
    _origin(joint, (-0.4 * robot.body_length, 0.0, _CASTER_RADIUS_M))
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def wheels_of_urdf(text: str) -> tuple[float, float] | None:
    """(R m, L m) read back from a URDF: the radius of the right wheel's cylinder and
    the distance of its joint from ``base_link``'s x axis; None when the URDF has no
    such wheel (another robot's description)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return None
    right, _ = WHEEL_JOINTS
    joint = root.find(f"joint[@name='{right}']")
    link = root.find(f"link[@name='{wheel_link(right)}']")
    if joint is None or link is None:
        return None
    origin, cylinder = joint.find("origin"), link.find("visual/geometry/cylinder")
    if origin is None or cylinder is None:
        return None
    try:
        y = float(origin.get("xyz", "").split()[1])
        radius = float(cylinder.get("radius", ""))
    except (IndexError, ValueError):
        return None
    return radius, abs(y)
