r"""Which hand poses an arm can reach: a small inverse kinematics for checking robots.

Used to check a robot description (is a work-plane pose reachable with the palm parallel to
the plane?) and to compute neutral configurations; not the controller (that is the QP of
EQUATIONS.md §D.3). The solver is damped least squares on the arm joints only,

.. math::
    \Delta q = -J^T (J J^T + \lambda I)^{-1} e,\qquad
    e = \log_6\!\big(T_{hand}^{-1} T^*\big),\quad J = -J_{\log_6}\,J_{hand}^{local},

with each step clipped to ``max_step`` [rad] and ``q`` clipped into the joint limits after
every step, optionally plus a null-space pull towards a posture.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dualnav.robot_models.description import HandDescription, WorkPlane
from dualnav.robot_models.robot import Robot

FloatArray = NDArray[np.float64]


def hand_rotation(hand: HandDescription, heading: FloatArray, normal: FloatArray) -> FloatArray:
    r"""Rotation of ``hand``'s frame that points its heading axis along ``heading``.

    The finger-plane normal ``f_x x f_y`` goes to ``normal`` (a unit vector orthogonal to
    ``heading``); the heading axis is first made orthogonal to that normal in the hand frame.

    Returns:
        ``R_world_hand``, shape ``(3, 3)``.
    """
    n_hand = hand.finger_plane_normal / np.linalg.norm(hand.finger_plane_normal)
    a_hand = hand.heading_axis - (hand.heading_axis @ n_hand) * n_hand
    a_hand /= np.linalg.norm(a_hand)
    in_hand = np.column_stack([a_hand, np.cross(n_hand, a_hand), n_hand])
    in_world = np.column_stack([heading, np.cross(normal, heading), normal])
    return in_world @ in_hand.T


def plane_target(
    hand: HandDescription, plane: WorkPlane, x: float, y: float, theta: float
) -> pin.SE3:
    """Hand pose at work-plane state ``(x, y, theta)`` [m, m, rad], palm parallel to the plane.

    The plane's origin must be set (``plane.origin`` is not ``None``).
    """
    if plane.origin is None:
        raise ValueError("plane_target needs a work plane with an origin")
    heading = np.cos(theta) * plane.x_axis + np.sin(theta) * plane.y_axis
    position = plane.origin + x * plane.x_axis + y * plane.y_axis
    return pin.SE3(hand_rotation(hand, heading, plane.normal), position)


def solve_hand_pose(
    robot: Robot,
    hand: HandDescription,
    target: pin.SE3,
    q_start: FloatArray,
    *,
    max_iterations: int = 150,
    tolerance: float = 1e-9,
    damping: float = 1e-6,
    max_step: float = 0.5,
    posture: FloatArray | None = None,
    posture_gain: float = 0.0,
) -> tuple[FloatArray, bool]:
    """Move ``hand``'s arm joints so that the hand frame reaches ``target``.

    Args:
        robot: the robot.
        hand: one of its hands.
        target: desired hand pose in the world frame.
        q_start: start configuration, shape ``(nq,)``; other joints keep their values.
        max_iterations: iteration limit.
        tolerance: convergence threshold on ``|e|`` (twist units [m, rad]).
        damping: ``lambda``.
        max_step: largest joint step per iteration [rad].
        posture: optional configuration the null space is pulled towards, shape ``(nq,)``.
        posture_gain: gain of that pull per iteration (0: none).

    Returns:
        ``(q, converged)``: the last configuration (inside the limits) and whether the
        pose error fell below ``tolerance``.
    """
    model = robot.model
    data = model.createData()
    frame = robot.frame_id(hand.frame)
    iq, iv = robot.q_indices(hand.arm_joints), robot.v_indices(hand.arm_joints)
    lower, upper = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    q = np.array(q_start, dtype=float)
    for _ in range(max_iterations):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, frame)
        error_pose = data.oMf[frame].actInv(target)
        error = pin.log6(error_pose).vector
        if np.linalg.norm(error) < tolerance:
            return q, True
        jacobian = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL)[:, iv]
        jacobian = -pin.Jlog6(error_pose.inverse()) @ jacobian
        gram = jacobian @ jacobian.T + damping * np.eye(6)
        step = -jacobian.T @ np.linalg.solve(gram, error)
        if posture is not None and posture_gain > 0.0:
            null = np.eye(len(iq)) - np.linalg.pinv(jacobian) @ jacobian
            step += posture_gain * null @ (posture[iq] - q[iq])
        q[iq] = np.clip(q[iq] + np.clip(step, -max_step, max_step), lower, upper)
    return q, False


def reachable(
    robot: Robot, hand: HandDescription, target: pin.SE3, seeds: Sequence[FloatArray]
) -> FloatArray | None:
    """A configuration reaching ``target`` from the first seed that converges, or ``None``."""
    for seed in seeds:
        q, converged = solve_hand_pose(robot, hand, target, seed)
        if converged:
            return q
    return None


def default_seeds(
    robot: Robot, hand: HandDescription, count: int = 8, seed: int = 0
) -> list[FloatArray]:
    """The neutral configuration plus ``count - 1`` random arm configurations (seeded).

    The random arm joints are drawn in the middle 70 % of each joint's range (within pi of
    the neutral for a joint without position limits, a continuous joint).
    """
    rng = np.random.default_rng(seed)
    iq = robot.q_indices(hand.arm_joints)
    lower = robot.model.lowerPositionLimit[iq]
    upper = robot.model.upperPositionLimit[iq]
    bounded = (np.abs(lower) < 1e10) & (np.abs(upper) < 1e10)
    neutral = np.asarray(robot.q_neutral)[iq]
    middle = np.where(bounded, (lower + upper) / 2, neutral)
    half = np.where(bounded, 0.35 * (upper - lower), np.pi)
    seeds = [np.array(robot.q_neutral)]
    for _ in range(count - 1):
        q = np.array(robot.q_neutral)
        q[iq] = rng.uniform(middle - half, middle + half)
        seeds.append(q)
    return seeds
