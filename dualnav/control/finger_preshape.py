r"""Start the fingers inside the sets a scenario gives them (EQUATIONS.md §B.3, §D.4).

Law (12) is defined only inside a fingertip's allowed set (its obstacle function is
positive there). A scenario may give a finger a sector or cone that the robot's neutral
posture does not reach into, e.g. SCENARIOS.md §2's ``left.index`` sector centred at 30°
on the bundled robot, whose index finger rests at 2°. When the scenario does not set that
finger's joints in ``[initial] joints``, :func:`preshape_fingers` moves them (damped least
squares on the finger's own joints, within their limits) so that the fingertip starts
inside its set, at the point of the set nearest its neutral position pulled a fifth of the
way in from the bounds, and says so with a :class:`~dualnav.errors.DualnavWarning`. A
finger it cannot bring inside is left as it is: the controller then reports it as starting
outside its set.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from dualnav.errors import DualnavWarning
from dualnav.kinematics import Configuration, FingerConstraint, FingertipCone, FingertipSector

#: How far inside its bounds the pre-shaped fingertip is aimed: this fraction of the radial
#: width and of the half angle.
INSET = 0.2
MAX_ITERATIONS = 100
DAMPING = 1e-6  # [m^2], of the damped least-squares step
MAX_JOINT_STEP = 0.2  # [rad] per iteration


def preshape_fingers(
    robot: Any,
    hands: list[Any],
    tips: list[FingertipSector | FingertipCone],
    labels: list[str],
    q: np.ndarray,
    fixed_joints: set[str],
) -> tuple[np.ndarray, set[str]]:
    """``q`` with the joints of each finger starting outside its set moved inside it.

    Args:
        robot: the loaded robot.
        hands: its hand descriptions (their fingers in the order of ``tips``).
        tips: every fingertip's set, as built for the QP.
        labels: ``hand.finger`` of each tip, for the messages.
        q: the start configuration, shape ``(nq,)`` (not modified).
        fixed_joints: joints the scenario sets itself: their fingers are not moved.

    Returns:
        The new start configuration (a copy), and the labels of the fingers it could not
        bring inside their sets.
    """
    if not tips:
        return q, set()
    model = robot.model
    constraint = FingerConstraint(tips)
    configuration = Configuration(model, q=q)
    outside = np.flatnonzero(constraint.compute_set_margins(configuration).min(axis=1) <= 0.0)
    fingers = [finger for hand in hands for finger in hand.fingers]
    q = q.copy()
    unreachable: set[str] = set()
    for i in outside.tolist():
        joints = fingers[i].joints
        if fixed_joints & set(joints):
            continue
        moved = _reach_inside(model, constraint, i, tips[i], q, joints)
        if moved is None:
            unreachable.add(labels[i])
            continue
        q = moved
        values = ", ".join(f"{name} = {q[_q_index(model, name)]:.4f}" for name in joints)
        warnings.warn(
            f"fingers.{labels[i]}: the fingertip starts outside its allowed set in the "
            f"robot's start posture; it starts pre-shaped inside it: {values} [rad or m] (set "
            "them in [initial] joints to choose another start)",
            DualnavWarning,
            stacklevel=2,
        )
    return q, unreachable


def _q_index(model: Any, joint: str) -> int:
    return int(model.joints[model.getJointId(joint)].idx_q)


def _target(tip: FingertipSector | FingertipCone, local: np.ndarray) -> np.ndarray:
    """The point of ``tip``'s set nearest ``local``, pulled in by :data:`INSET`."""
    inset = INSET * (tip.d_max - tip.d_min)
    rho = float(np.clip(np.linalg.norm(local), tip.d_min + inset, tip.d_max - inset))
    limit = (1.0 - INSET) * tip.half_angle
    if isinstance(tip, FingertipSector):
        angle = math.atan2(local[1], local[0])
        offset = math.remainder(angle - tip.center, 2.0 * math.pi)
        angle = tip.center + float(np.clip(offset, -limit, limit))
        return np.array([rho * math.cos(angle), rho * math.sin(angle)])
    n = np.asarray(tip.direction, float) / np.linalg.norm(tip.direction)
    side = local - (local @ n) * n
    theta = math.atan2(float(np.linalg.norm(side)), float(local @ n))
    if theta <= limit:
        direction = local / max(float(np.linalg.norm(local)), 1e-12)
    else:  # turn towards the axis, in the plane of the axis and the fingertip
        u = side / float(np.linalg.norm(side))
        direction = math.cos(limit) * n + math.sin(limit) * u
    return rho * direction


def _reach_inside(
    model: Any,
    constraint: FingerConstraint,
    i: int,
    tip: FingertipSector | FingertipCone,
    q: np.ndarray,
    joints: tuple[str, ...],
) -> np.ndarray | None:
    """``q`` with finger ``i``'s joints moved so that its tip is inside, or ``None``."""
    ids = [model.getJointId(name) for name in joints]
    iq = [int(model.joints[j].idx_q) for j in ids]
    iv = [int(model.joints[j].idx_v) for j in ids]
    lower, upper = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    dim = tip.dimension
    configuration = Configuration(model, q=q)
    fingertips = constraint.fingertip_set
    target = _target(tip, fingertips.positions(configuration)[i, :dim])
    q = q.copy()
    for _ in range(MAX_ITERATIONS):
        error = target - fingertips.positions(configuration)[i, :dim]
        jacobian = fingertips.jacobians(configuration)[i, :dim][:, iv]
        step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + DAMPING * np.eye(dim), error)
        step *= min(1.0, MAX_JOINT_STEP / max(float(np.abs(step).max()), 1e-300))
        q[iq] = np.clip(q[iq] + step, lower, upper)
        configuration.update(q)
        if float(np.linalg.norm(error)) < 1e-6:
            break
    inside = constraint.compute_set_margins(configuration)[i].min() > 0.0
    return q if inside else None
