r"""The arithmetic of each compiled term's kind, and the cost's accumulation (EQUATIONS.md §D.3).

One function per kind of :mod:`~dualnav.kinematics.term_plan` (the hand's planar twist, its
height and tilt hold, the fingertips, the posture, the joint bounds, the fingers' barrier
rows), each reading its term's slices of integers, constants and parameters and writing
into the QP's arrays; :func:`~dualnav.kinematics.term_kernel.assemble_terms` calls them in
order. They call the same compiled functions as the classes' own Python methods (the hand
states of :mod:`~dualnav.kinematics.agent_states`, the fingertip states of
:mod:`~dualnav.kinematics.fingertip_states`, the sector functions, the barrier rows, the
exact position bounds), so the arithmetic has one implementation.

numba caches this module's compiled code by this file alone: after changing one of the
functions it calls (in other files), clear ``dualnav/kinematics/__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.kinematics.agent_states import (
    MIN_HEADING_PROJECTION,
    _hand_state_into,
    _out_of_plane_into,
)
from dualnav.kinematics.fingertip_states import relative_jacobians, relative_states
from dualnav.kinematics.limits.joint_limits import position_bounds
from dualnav.kinematics.limits.limit import barrier_rows
from dualnav.kinematics.limits.sector_functions import sector_constraints_into
from dualnav.kinematics.tasks.hand_frame_task import frame_map_rows
from dualnav.kinematics.term_plan import HEADING_UNDEFINED, OK

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def add_weighted_gram(
    A: FloatArray,
    w: FloatArray,
    b: FloatArray,
    P: FloatArray,
    c: FloatArray,
    columns: IntArray,
) -> None:
    r"""``P += A^T W A`` and ``c -= A^T W b`` in place, ``W = diag(w)``, row by row.

    Each row contributes only on its nonzero columns (a fingertip's Jacobian row is
    nonzero on its finger's joints, a posture row on one joint), so the cost is the sum of
    the squared row supports, not ``rows * nv^2``. The upper triangle is accumulated;
    :func:`assemble_terms` (and :class:`~dualnav.kinematics.qp_problem.IKProblem` after
    the Python terms) mirrors it, so ``P`` is exactly symmetric.

    Args:
        A: the task Jacobian rows, ``(m, nv)``.
        w: the row weights, ``(m,)``.
        b: the target rates, ``(m,)``.
        P: ``(nv, nv)``, updated (upper triangle).
        c: ``(nv,)``, updated.
        columns: scratch, ``(nv,)`` integers.
    """
    m, n = A.shape
    for r in range(m):
        support = 0
        for j in range(n):
            if A[r, j] != 0.0:
                columns[support] = j
                support += 1
        weight, target = w[r], b[r]
        if not math.isfinite(weight * target):  # as A^T W b would: the whole c is NaN
            for j in range(n):
                c[j] = math.nan
            continue
        for a in range(support):
            ja = columns[a]
            scaled = weight * A[r, ja]
            c[ja] -= scaled * target
            for k in range(a, support):
                jb = columns[k]
                P[ja, jb] += scaled * A[r, jb]


@njit(cache=True)
def mirror_upper(P: FloatArray) -> None:
    """Copy the upper triangle of ``P`` to the lower one, in place."""
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            P[j, i] = P[i, j]


@njit(cache=True)
def _frame_term(
    frame: int,
    rows: FloatArray,
    target: FloatArray,
    weights: FloatArray,
    masks: FloatArray,
    joint: FloatArray,
    placements: FloatArray,
    P: FloatArray,
    c: FloatArray,
    columns: IntArray,
) -> None:
    """A hand-frame task's rows ``M [J^v; J^w]`` (``M``: ``rows``) into the cost."""
    jacobian = np.empty((rows.shape[0], joint.shape[1]))
    frames = np.empty(1, dtype=np.int64)
    frames[0] = frame
    frame_map_rows(rows.reshape((1, rows.shape[0], 6)), frames, masks, joint, placements, jacobian)
    add_weighted_gram(jacobian, weights, target, P, c, columns)


@njit(cache=True)
def hand_twist_term(ints, live, masks, joint, placements, P, c, columns) -> int:
    """A :class:`~dualnav.kinematics.PlanarTwistTask` into the cost.

    ints ``[frame]``; live ``[w (3), commanded, u, omega, v_ff (3), a_H, o_w, e_x, e_y,
    e_z (3 each)]``.
    """
    frame = ints[0]
    placement = placements[frame]
    rotation = placement[0:9].reshape((3, 3)).T  # column-major R
    state, rows = np.empty(3), np.empty((3, 6))
    norm2 = _hand_state_into(
        placement[9:12], rotation, live[9:12], live[15:18], live[18:21], live[12:15], state, rows
    )
    if norm2 < MIN_HEADING_PROJECTION * MIN_HEADING_PROJECTION:
        return HEADING_UNDEFINED
    target = np.empty(3)
    if live[3] != 0.0:  # a unicycle command (u, omega) at the measured theta
        u = live[4]
        target[0], target[1], target[2] = u * math.cos(state[2]), u * math.sin(state[2]), live[5]
    else:
        target[:] = live[6:9]
    _frame_term(frame, rows, target, live[0:3], masks, joint, placements, P, c, columns)
    return OK


@njit(cache=True)
def plane_hold_term(ints, live, masks, joint, placements, P, c, columns) -> int:
    """A :class:`~dualnav.kinematics.PlaneHoldTask` into the cost.

    ints ``[frame]``; live ``[w (3), v_ff (3), K, z_ref, o_w, e_x, e_y, e_z, b_ref (3 each)]``.
    """
    frame = ints[0]
    placement = placements[frame]
    rotation = placement[0:9].reshape((3, 3)).T
    value, rows = np.empty(3), np.empty((3, 6))
    _out_of_plane_into(
        placement[9:12],
        rotation,
        live[20:23],
        live[11:14],
        live[14:17],
        live[17:20],
        live[8:11],
        value,
        rows,
    )
    value[0] -= live[7]
    target = live[3:6] - live[6] * value
    _frame_term(frame, rows, target, live[0:3], masks, joint, placements, P, c, columns)
    return OK


@njit(cache=True)
def fingertip_jacobians(ints, consts, masks, joint, placements, count):
    """Positions ``B r_H`` ``(N, 3)`` and Jacobians ``(N, 3, nv)`` of ``count`` fingertips."""
    tips, hands = ints[0:count], ints[count : 2 * count]
    bases = consts[0 : 9 * count].reshape((count, 3, 3))
    local, to_local = np.empty((count, 3)), np.empty((count, 3, 3))
    offsets = np.empty((count, 3))
    relative_states(placements, tips, hands, bases, local, to_local, offsets)
    jacobian = np.empty((count, 3, joint.shape[1]))
    relative_jacobians(joint, placements, tips, to_local, masks, jacobian)
    return local, jacobian


@njit(cache=True)
def fingertips_term(ints, consts, live, masks, joint, placements, P, c, columns) -> int:
    """:class:`~dualnav.kinematics.FingertipTasks` of ``N`` tips into the cost.

    ints ``[tips, hands]``; consts ``[B (9 N)]``; live ``[w (3 N), v_ff (3 N), K,
    r_ref (3 N, NaN: none)]``.
    """
    count = ints.shape[0] // 2
    local, jacobian = fingertip_jacobians(ints, consts, masks, joint, placements, count)
    rows = 3 * count
    target = live[rows : 2 * rows].copy()
    gain, references = live[2 * rows], live[2 * rows + 1 : 3 * rows + 1]
    flat = local.reshape(rows)
    for r in range(rows):  # v_ff - K (B r_H - r_ref) on the referenced rows (not NaN)
        if references[r] == references[r]:
            target[r] = live[rows + r] - gain * (flat[r] - references[r])
    add_weighted_gram(jacobian.reshape((rows, joint.shape[1])), live[0:rows], target, P, c, columns)
    return OK


@njit(cache=True)
def posture_term(live, q, P, c) -> int:
    """A :class:`~dualnav.kinematics.PostureTask` on 1-DoF joints into the cost.

    live ``[w (nv), v_ff (nv), K, q_ref (nv)]``: the identity rows with
    ``v^* = v_ff - K (q - q_ref)``.
    """
    n = q.shape[0]
    gain = live[2 * n]
    for j in range(n):
        weight, target = live[j], live[n + j] - gain * (q[j] - live[2 * n + 1 + j])
        if not math.isfinite(weight * target):  # as add_weighted_gram
            for k in range(n):
                c[k] = math.nan
            continue
        c[j] -= weight * target
        P[j, j] += weight
    return OK


@njit(cache=True)
def joint_bounds_term(ints, consts, live, q, dt, lb, ub) -> int:
    """The bounds of :class:`~dualnav.kinematics.JointLimits`, tightening ``lb``, ``ub``.

    ints ``[idx_q, idx_v (2 n each)]``; consts ``[limits, finite limits, inward (2 n
    each)]``; live ``[kappa, velocity limit (nv), vmax (2 n)]``.
    """
    count = ints.shape[0] // 2
    nv = lb.shape[0]
    vmax = live[1 : 1 + nv]
    lower, upper = -vmax, vmax.copy()
    position_bounds(
        q,
        ints[0:count],
        ints[count : 2 * count],
        consts[0:count],
        consts[count : 2 * count],
        consts[2 * count : 3 * count],
        live[1 + nv : 1 + nv + count],
        live[0] / dt,
        dt,
        lower,
        upper,
    )
    for j in range(nv):  # the tightest bounds, as np.maximum / np.minimum (NaN wins)
        if lower[j] > lb[j] or lower[j] != lower[j]:
            lb[j] = lower[j]
        if upper[j] < ub[j] or upper[j] != upper[j]:
            ub[j] = upper[j]
    return OK


@njit(cache=True)
def finger_rows_term(ints, consts, live, masks, joint, placements, dt, G, h, values) -> int:
    """The rows of a :class:`~dualnav.kinematics.FingerConstraint` of ``N`` tips.

    ints ``[tips, hands, kinds]``; consts ``[B (9 N), centre, d_theta, d_theta^2, d_min^2,
    d_max^2 (N each), n (3 N)]``; live ``[alpha, offsets (3 N)]``. Writes ``c`` to
    ``values`` ``(3 N,)``.
    """
    count = ints.shape[0] // 3
    local, jacobian = fingertip_jacobians(ints, consts, masks, joint, placements, count)
    s = 9 * count
    per = consts[s : s + 5 * count]
    direction = consts[s + 5 * count : s + 8 * count].reshape((count, 3))
    gradients = np.zeros((count, 3, 3))
    sector_constraints_into(
        local,
        ints[2 * count : 3 * count],
        per[0:count],
        per[count : 2 * count],
        per[2 * count : 3 * count],
        per[3 * count : 4 * count],
        per[4 * count : 5 * count],
        direction,
        True,
        values.reshape((count, 3)),
        gradients,
    )
    nv = joint.shape[1]
    chain = np.empty((3 * count, nv))  # grad_p c  B R_H^T (...): the chain rule
    for i in range(count):
        for k in range(3):
            for j in range(nv):
                chain[3 * i + k, j] = (
                    gradients[i, k, 0] * jacobian[i, 0, j] + gradients[i, k, 1] * jacobian[i, 1, j]
                ) + gradients[i, k, 2] * jacobian[i, 2, j]
    barrier_rows(chain, values, live[1 : 1 + 3 * count], live[0] / dt, G, h)
    return OK
