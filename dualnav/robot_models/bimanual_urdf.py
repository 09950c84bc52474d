r"""Generator of the bundled ``dualnav-bimanual`` URDF (primitive shapes only).

The robot: a torso fixed to the world (no free flyer; world X forward, Y left, Z up, the
torso frame at the world origin), two 7-revolute arms (shoulder pitch/roll/yaw, elbow,
wrist yaw/pitch/roll) and on each arm a hand with three planar fingers. The hand frame
``left_hand`` / ``right_hand`` sits at the palm centre: its +x axis is the heading (the
direction the hand points), its x-y plane is the palm plane, +z leaves the back of the hand.
Each finger is a chain of two revolute joints whose axes are normal to the palm, so the
fingertip frame (``left_index_tip``, ...) moves in the palm plane (EQUATIONS.md §B, §D.1).

The right arm is the mirror image of the left one in the world's x-z plane: positions
``(x, y, z) -> (x, -y, z)``, joint axes ``a -> -M a`` with ``M = diag(1, -1, 1)``, fixed
rotations ``(roll, pitch, yaw) -> (-roll, pitch, -yaw)``. The same joint values therefore
give mirrored poses, and both arms share their joint limits.

The URDF is written deterministically: floats with ``repr`` (exact round trip), elements in
a fixed order. Regenerate the shipped file with
``python -m dualnav.robot_models.bimanual_urdf``; a test checks that it is up to date.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from dualnav.robot_models.urdf_writer import Joint, Link, Shape, Vec3, urdf_text

SHOULDER = (0.0, 0.20, 1.25)
"""Left shoulder centre in the torso frame [m] (the three shoulder axes meet there)."""
UPPER_ARM = 0.42
"""Shoulder centre to elbow axis [m]."""
FOREARM = 0.40
"""Elbow axis to wrist centre [m] (the three wrist axes meet there)."""
HAND_OFFSET = 0.07
"""Wrist centre to palm centre (the hand frame origin) [m]."""
FINGER_BASE_RADIUS = 0.015
"""Distance of each finger's base joint from the palm centre [m]."""
FINGER_LINKS = (0.035, 0.03)
"""Proximal and distal finger link lengths [m]."""
FINGER_ZERO_OFFSET_DEG = -30.0
"""Angle of a straight finger relative to its base direction at joint 1 = 0 [deg]; the
distal joint only bends counter-clockwise, so a half-bent finger points along its base
direction."""
FINGERS = (("index", 0.0), ("middle", 40.0), ("thumb", -40.0))
"""Left-hand fingers: name and base direction in the palm plane [deg] (mirrored on the
right hand)."""

# Arm joints: name, axis (left arm, in the parent link at q = 0), lower, upper [rad],
# velocity [rad/s], effort [N m]. At q = 0 the arm hangs down and the palm faces back.
ARM_JOINTS: tuple[tuple[str, Vec3, float, float, float, float], ...] = (
    ("shoulder_pitch", (0.0, 1.0, 0.0), -3.0, 1.0, 2.0, 80.0),
    ("shoulder_roll", (1.0, 0.0, 0.0), -0.8, 2.6, 2.0, 80.0),
    ("shoulder_yaw", (0.0, 0.0, 1.0), -2.6, 2.6, 2.5, 50.0),
    ("elbow", (0.0, 1.0, 0.0), -2.8, 0.0, 2.5, 50.0),
    ("wrist_yaw", (0.0, 0.0, 1.0), -2.9, 2.9, 3.0, 15.0),
    ("wrist_pitch", (0.0, 1.0, 0.0), -1.6, 1.6, 3.0, 15.0),
    ("wrist_roll", (1.0, 0.0, 0.0), -1.6, 1.6, 3.0, 15.0),
)
FINGER_JOINT_LIMITS = ((-math.radians(40.0), math.radians(40.0)), (0.0, math.radians(110.0)))
"""Finger joint 1 (base) and joint 2 (distal) position limits [rad]."""
FINGER_VELOCITY = 3.0
"""Finger joint velocity limit [rad/s]."""
FINGER_EFFORT = 1.0
"""Finger joint effort limit [N m]."""

MATERIALS = (
    ("dark_grey", (0.25, 0.25, 0.28, 1.0)),
    ("light_grey", (0.75, 0.75, 0.78, 1.0)),
    ("blue", (0.15, 0.35, 0.75, 1.0)),
    ("orange", (0.95, 0.55, 0.15, 1.0)),
    ("red", (0.85, 0.15, 0.15, 1.0)),
)


_ALONG_X = (0.0, math.pi / 2, 0.0)  # rpy turning a cylinder's z axis onto the link's x axis


def _left_arm() -> tuple[list[Link], list[Joint]]:
    links: list[Link] = []
    joints: list[Joint] = []
    parent = "torso"
    for i, (name, axis, lower, upper, velocity, effort) in enumerate(ARM_JOINTS):
        xyz: Vec3 = {0: SHOULDER, 3: (0.0, 0.0, -UPPER_ARM), 4: (0.0, 0.0, -FOREARM)}.get(
            i, (0.0, 0.0, 0.0)
        )
        child = f"left_{name}_link"
        joints.append(
            Joint(
                f"left_{name}",
                parent,
                child,
                xyz,
                (0.0, 0.0, 0.0),
                axis,
                lower,
                upper,
                velocity,
                effort,
            )
        )
        if name == "shoulder_yaw":
            shape = Shape(
                "cylinder", (0.045, UPPER_ARM), (0.0, 0.0, -UPPER_ARM / 2), material="blue"
            )
            links.append(Link(child, 2.5, (shape, Shape("sphere", (0.06,), material="dark_grey"))))
        elif name == "elbow":
            shape = Shape("cylinder", (0.04, FOREARM), (0.0, 0.0, -FOREARM / 2), material="blue")
            links.append(Link(child, 1.8, (shape, Shape("sphere", (0.05,), material="dark_grey"))))
        else:
            links.append(Link(child, 0.4, (Shape("sphere", (0.045,), material="dark_grey"),)))
        parent = child
    joints.append(
        Joint(
            "left_hand_joint",
            parent,
            "left_hand",
            (0.0, 0.0, -HAND_OFFSET),
            (0.0, math.pi / 2, 0.0),
        )
    )
    palm = Shape("box", (0.07, 0.08, 0.02), (-0.01, 0.0, 0.0), material="dark_grey")
    links.append(Link("left_hand", 0.5, (palm,)))
    l1, l2 = FINGER_LINKS
    (lo1, up1), (lo2, up2) = FINGER_JOINT_LIMITS
    for finger, direction_deg in FINGERS:
        c = math.radians(direction_deg)
        base = (FINGER_BASE_RADIUS * math.cos(c), FINGER_BASE_RADIUS * math.sin(c), 0.0)
        colour = "red" if finger == "thumb" else "orange"
        joints += [
            Joint(
                f"left_{finger}_joint1",
                "left_hand",
                f"left_{finger}_link1",
                base,
                (0.0, 0.0, c + math.radians(FINGER_ZERO_OFFSET_DEG)),
                (0.0, 0.0, 1.0),
                lo1,
                up1,
                FINGER_VELOCITY,
                FINGER_EFFORT,
            ),
            Joint(
                f"left_{finger}_joint2",
                f"left_{finger}_link1",
                f"left_{finger}_link2",
                (l1, 0.0, 0.0),
                (0.0, 0.0, 0.0),
                (0.0, 0.0, 1.0),
                lo2,
                up2,
                FINGER_VELOCITY,
                FINGER_EFFORT,
            ),
            Joint(
                f"left_{finger}_tip_joint",
                f"left_{finger}_link2",
                f"left_{finger}_tip",
                (l2, 0.0, 0.0),
            ),
        ]
        links += [
            Link(
                f"left_{finger}_link1",
                0.02,
                (Shape("cylinder", (0.007, l1), (l1 / 2, 0.0, 0.0), _ALONG_X, colour),),
            ),
            Link(
                f"left_{finger}_link2",
                0.015,
                (Shape("cylinder", (0.006, l2), (l2 / 2, 0.0, 0.0), _ALONG_X, colour),),
            ),
            Link(f"left_{finger}_tip", 0.005, (Shape("sphere", (0.007,), material=colour),)),
        ]
    return links, joints


def _mirror_name(name: str) -> str:
    return "right_" + name.removeprefix("left_")


def _mirror_xyz(v: Vec3) -> Vec3:
    return (v[0], -v[1], v[2])


def _mirror_rpy(v: Vec3) -> Vec3:
    return (-v[0], v[1], -v[2])


def _mirror_axis(v: Vec3) -> Vec3:
    return (-v[0], v[1], -v[2])  # an axial vector: a -> det(M) M a = -M a


def _mirror_link(link: Link) -> Link:
    shapes = tuple(replace(s, xyz=_mirror_xyz(s.xyz), rpy=_mirror_rpy(s.rpy)) for s in link.shapes)
    return Link(_mirror_name(link.name), link.mass, shapes)


def _mirror_joint(joint: Joint) -> Joint:
    parent = joint.parent if joint.parent == "torso" else _mirror_name(joint.parent)
    return replace(
        joint,
        name=_mirror_name(joint.name),
        parent=parent,
        child=_mirror_name(joint.child),
        xyz=_mirror_xyz(joint.xyz),
        rpy=_mirror_rpy(joint.rpy),
        axis=None if joint.axis is None else _mirror_axis(joint.axis),
    )


def robot_structure() -> tuple[tuple[Link, ...], tuple[Joint, ...]]:
    """All links and joints of ``dualnav-bimanual``: torso, left arm, right arm (mirrored)."""
    torso = Link(
        "torso",
        30.0,
        (
            Shape("box", (0.22, 0.30, 0.55), (0.0, 0.0, 1.075), material="light_grey"),
            Shape("cylinder", (0.08, 0.8), (0.0, 0.0, 0.4), material="dark_grey"),
            Shape("box", (0.5, 0.5, 0.04), (0.0, 0.0, 0.02), material="dark_grey"),
            Shape("sphere", (0.1,), (0.0, 0.0, 1.47), material="light_grey"),
        ),
    )
    left_links, left_joints = _left_arm()
    links = (torso, *left_links, *(_mirror_link(link) for link in left_links))
    joints = (*left_joints, *(_mirror_joint(joint) for joint in left_joints))
    return links, joints


def urdf_xml() -> str:
    """The ``dualnav-bimanual`` URDF as a string (deterministic)."""
    links, joints = robot_structure()
    comment = "Generated by dualnav.robot_models.bimanual_urdf: do not edit by hand."
    return urdf_text("dualnav_bimanual", MATERIALS, links, joints, comment)


SHIPPED_URDF = Path(__file__).parent / "data" / "dualnav_bimanual" / "dualnav_bimanual.urdf"
"""Where the package ships the generated URDF."""


def write_urdf(path: Path = SHIPPED_URDF) -> Path:
    """Write :func:`urdf_xml` to ``path`` (default: the shipped file) and return ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_xml(), encoding="utf-8")
    return path


if __name__ == "__main__":
    print(write_urdf())
