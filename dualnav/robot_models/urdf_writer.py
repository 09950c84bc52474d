"""A minimal URDF writer for robots made of primitive shapes (boxes, cylinders, spheres).

The structure is plain data (:class:`Shape`, :class:`Link`, :class:`Joint`); :func:`urdf_text`
writes it deterministically: floats with ``repr`` (exact round trip), elements in the
order given, named materials declared once at the top. Each link's inertia is that of a
solid first shape.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """A primitive visual + collision shape of a link.

    Attributes:
        kind: ``"box"`` (size = edge lengths x, y, z [m]), ``"cylinder"`` (size = radius,
            length [m], along the shape's z axis) or ``"sphere"`` (size = radius [m]).
        size: see ``kind``.
        xyz: shape origin in the link frame [m].
        rpy: shape orientation in the link frame [rad].
        material: name of a material given to :func:`urdf_text`.
    """

    kind: str
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    material: str = "light_grey"


@dataclass(frozen=True)
class Link:
    """A link: its name, mass [kg] and shapes (the first one carries the inertia)."""

    name: str
    mass: float
    shapes: tuple[Shape, ...]


@dataclass(frozen=True)
class Joint:
    """A URDF joint. ``axis is None`` means fixed; limits are unused then."""

    name: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 | None = None
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0


def _f(value: float) -> str:
    return repr(float(value))


def _v(values: tuple[float, ...]) -> str:
    return " ".join(_f(v) for v in values)


def _origin(xyz: Vec3, rpy: Vec3) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def _geometry(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_v(shape.size)}"/>'
    if shape.kind == "cylinder":
        return f'<cylinder radius="{_f(shape.size[0])}" length="{_f(shape.size[1])}"/>'
    return f'<sphere radius="{_f(shape.size[0])}"/>'


def _inertia(shape: Shape, mass: float) -> tuple[float, float, float]:
    """Principal moments of a solid primitive about its centre, in the shape frame [kg m^2]."""
    if shape.kind == "box":
        x, y, z = shape.size
        return (
            mass * (y * y + z * z) / 12,
            mass * (x * x + z * z) / 12,
            mass * (x * x + y * y) / 12,
        )
    if shape.kind == "cylinder":
        r, h = shape.size
        side = mass * (3 * r * r + h * h) / 12
        return (side, side, mass * r * r / 2)
    moment = 0.4 * mass * shape.size[0] ** 2
    return (moment, moment, moment)


def _link_xml(link: Link) -> list[str]:
    first = link.shapes[0]
    ixx, iyy, izz = _inertia(first, link.mass)
    lines = [
        f'  <link name="{link.name}">',
        "    <inertial>",
        f"      {_origin(first.xyz, first.rpy)}",
        f'      <mass value="{_f(link.mass)}"/>',
        f'      <inertia ixx="{_f(ixx)}" ixy="0.0" ixz="0.0" iyy="{_f(iyy)}" iyz="0.0" '
        f'izz="{_f(izz)}"/>',
        "    </inertial>",
    ]
    for shape in link.shapes:
        lines += [
            "    <visual>",
            f"      {_origin(shape.xyz, shape.rpy)}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            f'      <material name="{shape.material}"/>',
            "    </visual>",
        ]
    for shape in link.shapes:
        lines += [
            "    <collision>",
            f"      {_origin(shape.xyz, shape.rpy)}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            "    </collision>",
        ]
    return lines + ["  </link>"]


def _joint_xml(joint: Joint) -> list[str]:
    kind = "fixed" if joint.axis is None else "revolute"
    lines = [
        f'  <joint name="{joint.name}" type="{kind}">',
        f'    <parent link="{joint.parent}"/>',
        f'    <child link="{joint.child}"/>',
        f"    {_origin(joint.xyz, joint.rpy)}",
    ]
    if joint.axis is not None:
        lines += [
            f'    <axis xyz="{_v(joint.axis)}"/>',
            f'    <limit lower="{_f(joint.lower)}" upper="{_f(joint.upper)}" '
            f'velocity="{_f(joint.velocity)}" effort="{_f(joint.effort)}"/>',
        ]
    return lines + ["  </joint>"]


def urdf_text(
    name: str,
    materials: tuple[tuple[str, tuple[float, float, float, float]], ...],
    links: tuple[Link, ...],
    joints: tuple[Joint, ...],
    comment: str = "",
) -> str:
    """The URDF of robot ``name``: materials (name, RGBA), then links, then joints."""
    lines = ['<?xml version="1.0"?>']
    if comment:
        lines.append(f"<!-- {comment} -->")
    lines.append(f'<robot name="{name}">')
    for material, rgba in materials:
        lines.append(f'  <material name="{material}"><color rgba="{_v(rgba)}"/></material>')
    for link in links:
        lines += _link_xml(link)
    for joint in joints:
        lines += _joint_xml(joint)
    return "\n".join([*lines, "</robot>", ""])
