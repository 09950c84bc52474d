r"""Loading a robot: bundled names or description files, checked against the model, cached.

:func:`load_robot` reads a robot description (schema:
:mod:`dualnav.robot_models.description_file`), loads the URDF with Pinocchio (fixed base),
adds the description's extra frames (``frame_parent``/``tip_parent``), checks every name
and the kinematic tree, computes the neutral configuration and checks that the neutral
agent states are well defined (EQUATIONS.md §D.1): the heading axis is not normal to the
work plane, and each fingertip lies inside its default sector (§B.3, §D.4).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from dualnav.errors import FrameNotFound, RobotDescriptionError, format_names
from dualnav.robot_models.description import (
    FingerDescription,
    HandDescription,
    RobotDescription,
)
from dualnav.robot_models.description_file import read_description
from dualnav.robot_models.robot import Robot
from dualnav.robot_models.urdf_model import apply_srdf, build_models

_DATA = Path(__file__).parent / "data"
BUNDLED: dict[str, Path] = {
    "dualnav-bimanual": _DATA / "dualnav_bimanual" / "dualnav_bimanual.toml",
    "alex_psyonic_hands": _DATA / "alex_psyonic_hands.toml",
    "baxter": _DATA / "baxter.toml",
}
"""Bundled robot names and their description files."""

MIN_HEADING_PROJECTION = 0.1
"""Smallest norm of the heading axis projected on the work plane at the neutral
configuration (below it the heading angle of §D.1 is ill-conditioned)."""


def list_robots() -> list[str]:
    """Names of the bundled robots, accepted by :func:`load_robot`."""
    return list(BUNDLED)


def resolve_robot(name_or_path: str | Path) -> Path:
    """The description file of a bundled robot name or of a path to a robot TOML.

    Raises:
        RobotDescriptionError: neither a bundled name nor an existing file.
    """
    if isinstance(name_or_path, str) and name_or_path in BUNDLED:
        return BUNDLED[name_or_path].resolve()
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        raise RobotDescriptionError(
            f"robot {str(name_or_path)!r}: not a bundled robot ({', '.join(BUNDLED)}) "
            "and not a robot description file"
        )
    return path.resolve()


def load_robot(name_or_path: str | Path) -> Robot:
    """Load a bundled robot (:func:`list_robots`) or a robot description TOML file.

    Each file is loaded once and cached (keyed on its resolved path); repeated calls return
    the same :class:`Robot`.

    Raises:
        RobotDescriptionError: bad description, URDF, SRDF, limits, tree or neutral.
        FrameNotFound: a frame or joint named by the description does not exist.
    """
    return _load_cached(resolve_robot(name_or_path))


@functools.cache
def _load_cached(path: Path) -> Robot:
    return build_robot(read_description(path), str(path))


def _frame_not_found(model: pin.Model, source: str, where: str, name: str) -> FrameNotFound:
    names = [frame.name for frame in model.frames][1:]
    return FrameNotFound(
        f"{source}: {where} = {name!r}: no such frame in the model; its frames are: "
        + format_names(names)
    )


def _joint(model: pin.Model, source: str, where: str, name: str) -> int:
    if not model.existJointName(name):
        raise FrameNotFound(
            f"{source}: {where} = {name!r}: no such joint in the model; its joints are: "
            + format_names(list(model.names)[1:])
        )
    return int(model.getJointId(name))


def _frame(model: pin.Model, source: str, where: str, name: str) -> pin.Frame:
    if not model.existFrame(name):
        raise _frame_not_found(model, source, where, name)
    return model.frames[model.getFrameId(name)]


def _add_frame(
    model: pin.Model,
    source: str,
    keys: tuple[str, str],
    name: str,
    parent_name: str,
    offset: np.ndarray | None,
) -> None:
    """Add operational frame ``name`` at ``offset`` [m] in frame ``parent_name``.

    ``keys`` are the description keys of the new frame's name and of its parent.
    """
    parent = _frame(model, source, keys[1], parent_name)
    if model.existFrame(name):
        raise RobotDescriptionError(
            f"{source}: {keys[0]} = {name!r}: the model already has a frame of that name; "
            "expected a new name"
        )
    if offset is None:  # the value objects guarantee an offset beside a parent
        raise RobotDescriptionError(f"{source}: {keys[0]}: a parent frame needs an offset")
    placement = parent.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
    model.addFrame(
        pin.Frame(
            name,
            parent.parentJoint,
            model.getFrameId(parent_name),
            placement,
            pin.FrameType.OP_FRAME,
        )
    )


def _check_hand(model: pin.Model, source: str, where: str, hand: HandDescription) -> None:
    if hand.frame_parent is not None:
        keys = (f"{where}.frame", f"{where}.frame_parent")
        _add_frame(model, source, keys, hand.frame, hand.frame_parent, hand.frame_offset)
    hand_joint = _frame(model, source, f"{where}.frame", hand.frame).parentJoint
    hand_support = set(model.supports[hand_joint])
    ids = []
    for k, name in enumerate(hand.arm_joints):
        joint = _joint(model, source, f"{where}.arm_joints[{k}]", name)
        if joint not in hand_support:
            raise RobotDescriptionError(
                f"{source}: {where}.arm_joints[{k}] = {name!r}: this joint does not move the "
                f"hand frame {hand.frame!r}: expected a joint between the base and the hand"
            )
        ids.append(joint)
    _check_chain_order(model, source, f"{where}.arm_joints", ids, "base to hand")
    for i, finger in enumerate(hand.fingers):
        _check_finger(model, source, f"{where}.fingers[{i}]", hand, finger, hand_support)


def _check_finger(
    model: pin.Model,
    source: str,
    where: str,
    hand: HandDescription,
    finger: FingerDescription,
    hand_support: set[int],
) -> None:
    if finger.tip_parent is not None:
        keys = (f"{where}.tip_frame", f"{where}.tip_parent")
        _add_frame(model, source, keys, finger.tip_frame, finger.tip_parent, finger.tip_offset)
    tip_joint = _frame(model, source, f"{where}.tip_frame", finger.tip_frame).parentJoint
    tip_support = set(model.supports[tip_joint])
    hand_joint = model.frames[model.getFrameId(hand.frame)].parentJoint
    if hand_joint not in tip_support:
        raise RobotDescriptionError(
            f"{source}: {where}.tip_frame = {finger.tip_frame!r} is not below the hand frame "
            f"{hand.frame!r} in the kinematic tree: expected a fingertip of that hand"
        )
    ids = []
    for k, name in enumerate(finger.joints):
        joint = _joint(model, source, f"{where}.joints[{k}]", name)
        if joint not in tip_support or joint in hand_support:
            raise RobotDescriptionError(
                f"{source}: {where}.joints[{k}] = {name!r} is not between the hand frame "
                f"{hand.frame!r} and the fingertip {finger.tip_frame!r}: expected a joint "
                "of that finger"
            )
        ids.append(joint)
    _check_chain_order(model, source, f"{where}.joints", ids, "base to tip")


def _check_chain_order(model: pin.Model, source: str, key: str, ids: list[int], order: str) -> None:
    """Refuse a chain's joints listed twice or child before parent.

    Pinocchio numbers the joints of a chain increasingly from the root.
    """
    if ids != sorted(set(ids)):
        listed = [str(model.names[j]) for j in ids]
        expected = [str(model.names[j]) for j in sorted(set(ids))]
        raise RobotDescriptionError(
            f"{source}: {key} = {listed}: expected each joint once, {order}: {expected}"
        )


def _neutral(model: pin.Model, description: RobotDescription, source: str) -> np.ndarray:
    q = pin.neutral(model)
    posture = description.reference_posture
    if posture is not None:
        names = sorted(str(item.key()) for item in model.referenceConfigurations)
        if posture not in names:
            raise RobotDescriptionError(
                f"{source}: reference_posture = {posture!r}: no such posture in the SRDF; "
                f"expected one of: {format_names(names)}"
            )
        q = np.array(model.referenceConfigurations[posture], dtype=float)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    q = np.clip(q, lower, upper)
    for name, value in description.neutral.items():
        joint = model.joints[_joint(model, source, "neutral key", name)]
        lo, up = lower[joint.idx_q], upper[joint.idx_q]
        if not (math.isfinite(value) and lo <= value <= up):
            raise RobotDescriptionError(
                f"{source}: neutral.{name} = {value!r}: outside the joint limits [{lo:g}, {up:g}]"
            )
        q[joint.idx_q] = value
    return q


def _check_neutral_states(
    model: pin.Model, description: RobotDescription, q: np.ndarray, source: str
) -> None:
    """The neutral heading is well defined and each fingertip lies inside its sector."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    plane = description.work_plane
    for i, hand in enumerate(description.hands):
        hand_pose = data.oMf[model.getFrameId(hand.frame)]
        axis = hand_pose.rotation @ hand.heading_axis
        projected = axis - (axis @ plane.normal) * plane.normal
        if np.linalg.norm(projected) < MIN_HEADING_PROJECTION:
            raise RobotDescriptionError(
                f"{source}: hands[{i}].heading_axis = {hand.heading_axis.tolist()}: at the "
                f"neutral configuration it is (nearly) normal to the work plane (projected "
                f"length {np.linalg.norm(projected):.3g}): expected an axis along the plane"
            )
        for j, finger in enumerate(hand.fingers):
            tip = data.oMf[model.getFrameId(finger.tip_frame)].translation
            r = hand_pose.rotation.T @ (tip - hand_pose.translation)
            s = finger.sector
            if hand.finger_model == "planar":
                x, y = float(r @ hand.finger_plane_x), float(r @ hand.finger_plane_y)
                rho = math.hypot(x, y)
                wrapped = math.atan2(y, x) - math.radians(s.center_deg) + math.pi
                angle = math.degrees(wrapped % (2 * math.pi) - math.pi)
            else:
                n = finger.direction
                if n is None:  # the description reader requires it for 3-D fingers
                    raise RobotDescriptionError(
                        f"{source}: hands[{i}].fingers[{j}]: a 3-D finger needs a direction"
                    )
                rho = float(np.linalg.norm(r))
                angle = math.degrees(math.atan2(np.linalg.norm(np.cross(r, n)), r @ n))
            if not (s.d_min < rho < s.d_max and abs(angle) < s.half_angle_deg):
                raise RobotDescriptionError(
                    f"{source}: hands[{i}].fingers[{j}].sector: the neutral fingertip "
                    f"{finger.tip_frame!r} is at rho = {rho:.4f} m, angle = {angle:.2f} deg, "
                    f"outside d_min = {s.d_min:g}, d_max = {s.d_max:g}, half_angle_deg = "
                    f"{s.half_angle_deg:g}: expected the neutral fingertip inside its sector"
                )


def build_robot(description: RobotDescription, source: str = "") -> Robot:
    """Load ``description``'s URDF and check the description against it (no caching).

    Args:
        description: the robot description.
        source: name used in error messages (default: the description's name).
    """
    source = source or description.name
    model, collision_model, visual_model = build_models(
        description.urdf, description.package_dirs, source
    )
    if description.srdf is not None:
        apply_srdf(model, collision_model, description.srdf, source)
    for i, hand in enumerate(description.hands):
        _check_hand(model, source, f"hands[{i}]", hand)
    q = _neutral(model, description, source)
    _check_neutral_states(model, description, q, source)
    return Robot(model, collision_model, visual_model, description, q)
