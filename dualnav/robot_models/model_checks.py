r"""Checking a robot description against its Pinocchio model (EQUATIONS.md §D.1).

Every name the description gives exists (a missing one is listed with the closest names
and the ones that exist), the extra frames are added, arm and finger joints lie on their
chains base to tip, one frame per hand and per fingertip; at the neutral configuration
each heading lies along the work plane, each fingertip inside its default set, and each
planar finger can move in its finger plane.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

from dualnav.errors import (
    DualnavWarning,
    FrameNotFound,
    RobotDescriptionError,
    format_names,
    suggest,
)
from dualnav.robot_models.description import (
    FingerDescription,
    HandDescription,
    RobotDescription,
)

__all__ = [
    "MIN_HEADING_PROJECTION",
    "MIN_IN_PLANE_FRACTION",
    "check_finger_mobility",
    "check_hands",
    "check_neutral_states",
    "neutral_configuration",
]

MIN_HEADING_PROJECTION = 0.1
"""Smallest norm of the heading axis projected on the work plane at the neutral
configuration (below it the heading angle of §D.1 is ill-conditioned)."""


def check_hands(model: pin.Model, description: RobotDescription, source: str) -> None:
    """One frame per hand and per fingertip; each hand's names and chains (adds frames)."""
    tips: dict[str, str] = {}
    for i, hand in enumerate(description.hands):
        for j, finger in enumerate(hand.fingers):
            where = f"hands[{i}].fingers[{j}]"
            if finger.tip_frame in tips:
                raise RobotDescriptionError(
                    f"{source}: {where}.tip_frame = {finger.tip_frame!r} is also "
                    f"{tips[finger.tip_frame]}'s: expected one fingertip frame per finger"
                )
            tips[finger.tip_frame] = where
    frames: dict[str, int] = {}
    for i, hand in enumerate(description.hands):
        if hand.frame in frames:
            raise RobotDescriptionError(
                f"{source}: hands[{i}].frame = {hand.frame!r} is also hands[{frames[hand.frame]}]"
                "'s frame: expected one frame per hand"
            )
        frames[hand.frame] = i
        _check_hand(model, source, f"hands[{i}]", hand)


def _frame_not_found(model: pin.Model, source: str, where: str, name: str) -> FrameNotFound:
    """The error for a missing frame: the closest names, then every frame, links first.

    The frames Pinocchio makes for the joints come last: a long list cut at its limit then
    still shows the links and the description's own frames, where hand and tip frames are.
    """
    frames = list(model.frames)[1:]
    joints = pin.FrameType.JOINT
    names = [f.name for f in frames if f.type != joints] + [
        f.name for f in frames if f.type == joints
    ]
    return FrameNotFound(
        f"{source}: {where} = {name!r}: no such frame in the model{suggest(name, names)}; "
        "its frames are: " + format_names(names)
    )


def _joint(model: pin.Model, source: str, where: str, name: str) -> int:
    if not model.existJointName(name):
        if model.existFrame(name, pin.FrameType.FIXED_JOINT):
            raise RobotDescriptionError(
                f"{source}: {where} = {name!r} is a fixed joint in the URDF: expected a "
                "movable (revolute or prismatic) joint"
            )
        names = list(model.names)[1:]
        raise FrameNotFound(
            f"{source}: {where} = {name!r}: no such joint in the model"
            f"{suggest(name, names)}; its movable joints are: " + format_names(names)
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
    between = [j for j in model.supports[tip_joint] if j not in hand_support]
    missing = [str(model.names[j]) for j in between if j not in ids]
    if missing:
        # the QP moves every joint of the model; only the start's pre-shaping (and the
        # viewer) go by this list, so a shorter list is legal but rarely meant
        warnings.warn(
            f"{source}: {where}.joints = {list(finger.joints)} leaves out the joints "
            f"{missing} between the hand and the fingertip {finger.tip_frame!r}: the QP "
            "moves them, the start's pre-shaping of this finger does not",
            DualnavWarning,
            stacklevel=2,
        )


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


def neutral_configuration(
    model: pin.Model, description: RobotDescription, source: str
) -> np.ndarray:
    """The SRDF posture (or Pinocchio's neutral) clipped into the limits, then ``[neutral]``."""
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


def check_neutral_states(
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


#: Below this fraction of a fingertip's motion in its finger plane (planar fingers), at the
#: neutral configuration, the finger plane is reported as probably wrong.
MIN_IN_PLANE_FRACTION = 0.1


def check_finger_mobility(
    model: pin.Model, description: RobotDescription, q: np.ndarray, source: str
) -> None:
    """Warn about a planar finger whose joints cannot move its tip in its finger plane.

    Law (12) asks for velocities in the finger plane (§D.2); joints that move the tip only
    along the plane's normal leave the finger where it is (a ``finger_plane_x`` / ``_y``
    that is not the plane the finger flexes in).
    """
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for i, hand in enumerate(description.hands):
        if hand.finger_model != "planar":
            continue
        hand_id = model.getFrameId(hand.frame)
        rotation = data.oMf[hand_id].rotation
        hand_support = set(model.supports[model.frames[hand_id].parentJoint])
        plane = np.array([hand.finger_plane_x, hand.finger_plane_y])
        for j, finger in enumerate(hand.fingers):
            tip_id = model.getFrameId(finger.tip_frame)
            tip_joint = model.frames[tip_id].parentJoint
            columns = [
                model.joints[k].idx_v for k in model.supports[tip_joint] if k not in hand_support
            ]
            jacobian = pin.getFrameJacobian(
                model, data, tip_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            relative = rotation.T @ jacobian[:3, columns]  # finger joints: the hand is still
            total = float(np.linalg.norm(relative))
            in_plane = float(np.linalg.norm(plane @ relative))
            if total == 0.0 or in_plane < MIN_IN_PLANE_FRACTION * total:
                warnings.warn(
                    f"{source}: hands[{i}].fingers[{j}] ({hand.name}.{finger.name}): at the "
                    f"neutral configuration its joints move the tip {finger.tip_frame!r} "
                    + (
                        "not at all"
                        if total == 0.0
                        else f"{in_plane / total:.1%} in the finger plane (finger_plane_x = "
                        f"{hand.finger_plane_x.tolist()}, finger_plane_y = "
                        f"{hand.finger_plane_y.tolist()}), the rest along its normal"
                    )
                    + ": law (12) acts in that plane, so the finger will barely move; "
                    "expected the plane the finger flexes in",
                    DualnavWarning,
                    stacklevel=2,
                )
