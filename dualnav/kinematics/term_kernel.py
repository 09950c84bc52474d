r"""The built-in tasks and limits of a QP evaluated in one compiled call (EQUATIONS.md §D.3).

:class:`~dualnav.kinematics.qp_problem.IKProblem` asks each task and limit for a
:class:`~dualnav.kinematics.term_plan.CompiledTerm` (a kind code and its numbers, see
:mod:`~dualnav.kinematics.term_plan`); :func:`assemble_terms` then evaluates all of them at
the configuration's frame placements and joint Jacobians, accumulating the cost
``P += J^T W J``, ``c -= J^T W v^*``, writing the limits' rows of ``G \dot q \le h``
into their slices and tightening ``lb``, ``ub``; each kind's arithmetic is in
:mod:`~dualnav.kinematics.term_kinds`. Each kind calls the same
compiled functions as its class's own ``compute_rows`` / ``compute_qp_inequalities`` /
``compute_qp_bounds`` (the hand-state maps of :mod:`~dualnav.kinematics.agent_states`,
:func:`~dualnav.kinematics.tasks.hand_frame_task.frame_map_rows`, the fingertip states and
Jacobians of :mod:`~dualnav.kinematics.fingertip_states`, the sector functions, the barrier
rows and the exact position bounds): one implementation of the arithmetic, reached from
Python once per tick instead of once per task.

numba caches this module's compiled code by this file alone: after changing one of the
functions it calls (in other files: ``term_kinds.py`` and those it calls), clear
``dualnav/kinematics/__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.kinematics.term_kinds import (
    finger_rows_term,
    fingertips_term,
    hand_twist_term,
    joint_bounds_term,
    mirror_upper,
    plane_hold_term,
    posture_term,
)
from dualnav.kinematics.term_plan import (
    CONSTS,
    FINGER_ROWS,
    FINGERTIPS,
    HAND_TWIST,
    INTS,
    JOINT_BOUNDS,
    KIND,
    LIVE,
    MASKS,
    OK,
    PLANE_HOLD,
    POSTURE,
    ROW,
    ROWS,
    VALUES,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def assemble_terms(
    layout: IntArray,
    ints: IntArray,
    consts: FloatArray,
    live: FloatArray,
    masks: FloatArray,
    joint: FloatArray,
    placements: FloatArray,
    q: FloatArray,
    dt: float,
    damping: float,
    P: FloatArray,
    c: FloatArray,
    G: FloatArray,
    h: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    values: FloatArray,
    columns: IntArray,
) -> tuple[int, int]:
    r"""Every term of ``layout`` at one configuration, in order, into the QP's arrays.

    ``P`` is set to ``\mu I`` plus the tasks' ``J^T W J`` (upper triangle only: the caller
    adds its Python terms, then mirrors it), ``c`` to ``-\sum J^T W v^*``; ``lb``, ``ub`` start
    at ``-inf``, ``inf``; each limit writes its ``ROWS`` rows from row ``ROW``.

    Args:
        layout: one row per term: its kind, the starts of its slices of ``ints``,
            ``consts``, ``live``, ``masks`` (each ending where the next term's starts: a
            last row holds the ends), its first row in ``G`` and number of rows, the start
            of its ``values`` (the columns ``KIND, INTS, CONSTS, LIVE, MASKS, ROW, ROWS,
            VALUES``).
        ints: every term's integers, back to back.
        consts: every term's constants, back to back.
        live: every term's parameters (its owner's ``compiled_parameters``), back to back.
        masks: the terms' joint masks, ``(k, nv)``.
        joint: the joint Jacobians, ``(6, nv)``.
        placements: the frame placements, ``(nframes, 12)``.
        q: the configuration, ``(nq,)``.
        dt: the step [s].
        damping: ``\mu``.
        P: output, ``(nv, nv)``, symmetric (its upper triangle mirrored at the end).
        c: output, ``(nv,)``.
        G: output, ``(m, nv)``: the compiled limits' rows (the others' left as they are).
        h: output, ``(m,)``.
        lb: output, ``(nv,)``.
        ub: output, ``(nv,)``.
        values: output, the limits' constraint values (``VALUES`` offsets).
        columns: scratch, ``(nv,)`` integers.

    Returns:
        ``(status, term)``: :data:`~dualnav.kinematics.term_plan.OK` and -1, or the first
        failing term's status and index (the arrays are then incomplete).
    """
    n = P.shape[0]
    P[:, :] = 0.0
    for j in range(n):
        P[j, j] = damping
    c[:] = 0.0
    lb[:] = -math.inf
    ub[:] = math.inf
    for t in range(layout.shape[0] - 1):  # the last row: the ends of the last term's slices
        kind = layout[t, KIND]
        i0, i1 = layout[t, INTS], layout[t + 1, INTS]
        k0, k1 = layout[t, CONSTS], layout[t + 1, CONSTS]
        l0, l1 = layout[t, LIVE], layout[t + 1, LIVE]
        m0, m1 = layout[t, MASKS], layout[t + 1, MASKS]
        r0 = layout[t, ROW]
        r1 = r0 + layout[t, ROWS]
        t_ints, t_consts, t_live = ints[i0:i1], consts[k0:k1], live[l0:l1]
        t_masks = masks[m0:m1]
        if kind == HAND_TWIST:
            status = hand_twist_term(t_ints, t_live, t_masks, joint, placements, P, c, columns)
        elif kind == PLANE_HOLD:
            status = plane_hold_term(t_ints, t_live, t_masks, joint, placements, P, c, columns)
        elif kind == FINGERTIPS:
            status = fingertips_term(
                t_ints, t_consts, t_live, t_masks, joint, placements, P, c, columns
            )
        elif kind == POSTURE:
            status = posture_term(t_live, q, P, c)
        elif kind == JOINT_BOUNDS:
            status = joint_bounds_term(t_ints, t_consts, t_live, q, dt, lb, ub)
        elif kind == FINGER_ROWS:
            v0 = layout[t, VALUES]
            status = finger_rows_term(
                t_ints,
                t_consts,
                t_live,
                t_masks,
                joint,
                placements,
                dt,
                G[r0:r1],
                h[r0:r1],
                values[v0 : v0 + (r1 - r0)],
            )
        else:
            status = -1
        if status != OK:
            return status, t
    mirror_upper(P)  # the terms accumulate the upper triangle
    return OK, -1


@njit(cache=True)
def gather_parameters(parameters: tuple, layout: IntArray, live: FloatArray) -> None:
    """Every owner's parameters into ``live`` at its term's slice (``TermPlan.live``'s copy).

    Args:
        parameters: the owners' arrays (:meth:`~dualnav.kinematics.term_plan.TermPlan.parameters`:
            each of its term's size).
        layout: the plan's layout (the ``LIVE`` column: where each term's slice starts).
        live: output, ``(live_size,)``.
    """
    for t in range(len(parameters)):
        live[layout[t, LIVE] : layout[t + 1, LIVE]] = parameters[t]
