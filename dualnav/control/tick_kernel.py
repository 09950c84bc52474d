r"""Stages 1-3 of a tick and the QP's assembly in one compiled call (EQUATIONS.md §D).

:func:`commands_and_qp` runs, in the order of :meth:`~dualnav.control.Controller.step`'s
stages, the compiled functions each stage calls on its own: the hands' stage of law (7)
(:func:`~dualnav.control.targets.hand_commands`), the fingertips' stage
(:func:`~dualnav.control.targets.finger_commands`) and the QP's assembly
(:func:`~dualnav.kinematics.term_kernel.assemble_terms`), then the QP's minimizer with its
violated bounds held (:func:`~dualnav.kinematics.qp_unconstrained.bounded_minimizer`, the
default backend's first pass: its solution when it satisfies the KKT conditions, checked
again by :func:`~dualnav.kinematics.solve_ik` as any solver's). Between them nothing is done
that the stages do not do: the commands and targets are written into the tasks'
parameters, which are the views of the array the assembly reads
(:meth:`~dualnav.kinematics.IKProblem.compiled_inputs`). One call from Python instead of
three, and none of the glue between them.

It returns :data:`SOLVED` or :data:`ASSEMBLED` when every hand and every fingertip was
commanded and every term evaluated; otherwise the stage that did not finish, and the
controller runs the tick stage by stage (whose Python methods name the hand, the
fingertip or the term, and hold the agents that must be held).

numba caches this module's compiled code by this file alone: after changing one of the
functions it calls (in other files), clear ``dualnav/control/__pycache__``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dualnav.control.targets import HANDS_DONE, finger_commands, hand_commands
from dualnav.kinematics.qp_unconstrained import bounded_minimizer
from dualnav.kinematics.term_kernel import assemble_terms
from dualnav.kinematics.term_plan import OK

__all__ = [
    "ASSEMBLED",
    "FINGERS_HELD",
    "HANDS_HELD",
    "SOLVED",
    "TERM_FAILED",
    "commands_and_qp",
]

#: :func:`commands_and_qp` commanded every agent, assembled the QP and solved it.
SOLVED = -1
#: It commanded every agent and assembled the QP, whose solution is not the minimizer's
#: (the solver must solve it).
ASSEMBLED = 0
#: A hand's state or law could not be evaluated (nothing after it was done).
HANDS_HELD = 1
#: A fingertip's law could not be evaluated (the QP was not assembled).
FINGERS_HELD = 2
#: A term of the QP could not be evaluated (its arrays are incomplete).
TERM_FAILED = 3


@njit(cache=True)
def commands_and_qp(  # noqa: D417 - the arguments are the three functions', described there
    placements: np.ndarray,
    joint: np.ndarray,
    q: np.ndarray,
    damping: float,
    states: np.ndarray,
    controls: np.ndarray,
    phi: np.ndarray,
    goals: np.ndarray,
    hand_status: np.ndarray,
    positions: np.ndarray,
    finger_controls: np.ndarray,
    hand_frames: np.ndarray,
    hand_parameters: tuple,
    hand_law: np.ndarray,
    max_speed: float,
    max_turn_rate: float,
    tips: np.ndarray,
    tip_hands: np.ndarray,
    bases: np.ndarray,
    spans: np.ndarray,
    finger_laws: tuple,
    finger_gains: tuple,
    finger_max_speed: float,
    feedforward: np.ndarray,
    finger_phi: np.ndarray,
    finger_status: np.ndarray,
    finger_values: np.ndarray,
    finger_others: np.ndarray,
    dt: float,
    minimize: bool,
    factor: np.ndarray,
    last: np.ndarray,
    x: np.ndarray,
    layout: np.ndarray,
    ints: np.ndarray,
    consts: np.ndarray,
    live: np.ndarray,
    masks: np.ndarray,
    P: np.ndarray,
    c: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    values: np.ndarray,
    columns: np.ndarray,
) -> tuple[int, int, int]:
    r"""The hands' and fingertips' stages, then the QP's assembly and its minimizer.

    Args:
        placements, joint, q: the configuration's frame placements, joint Jacobians and
            ``q`` (:meth:`~dualnav.kinematics.IKProblem.compiled_inputs`' state).
        damping: ``\mu`` of the QP.
        states, controls, phi, goals, hand_status: outputs of
            :func:`~dualnav.control.targets.hand_commands`.
        positions, finger_controls: outputs of
            :func:`~dualnav.control.targets.finger_commands`.
        hand_frames ... max_turn_rate: ``hand_commands``' other arguments
            (``hand_parameters``: the twist tasks' ``compiled_parameters``).
        tips ... finger_others: ``finger_commands``' other arguments (``feedforward``:
            the fingertip task's, ``(F, 3)``).
        dt: the control period [s].
        minimize: try the minimizer (the solver's own first pass: ``daqp``'s).
        factor, last, x: :func:`~dualnav.kinematics.qp_unconstrained.bounded_minimizer`'s
            scratch ``(nv, nv)``, ``(nv,)`` and its output ``(nv,)``.
        layout ... columns: the problem's arrays for
            :func:`~dualnav.kinematics.term_kernel.assemble_terms`
            (:meth:`~dualnav.kinematics.IKProblem.compiled_inputs`).

    Returns:
        ``(code, status, term)``: :data:`SOLVED` (the QP's solution in ``x``),
        :data:`ASSEMBLED` or the stage that did not finish;
        ``assemble_terms``' ``(status, term)`` (``(OK, -1)`` unless :data:`TERM_FAILED`).
    """
    done = hand_commands(
        placements,
        hand_frames,
        hand_parameters,
        hand_law,
        max_speed,
        max_turn_rate,
        states,
        controls,
        phi,
        goals,
        hand_status,
    )
    if done != HANDS_DONE:
        return HANDS_HELD, OK, -1
    for i in range(hand_status.shape[0]):
        if hand_status[i] != 0:  # the law's OK: every hand evaluated
            return HANDS_HELD, OK, -1
    if finger_commands(
        placements,
        tips,
        tip_hands,
        bases,
        spans,
        finger_laws,
        finger_gains,
        finger_max_speed,
        dt,
        positions,
        finger_controls,
        feedforward,
        finger_phi,
        finger_status,
        finger_values,
        finger_others,
    ):
        return FINGERS_HELD, OK, -1
    status, term = assemble_terms(
        layout,
        ints,
        consts,
        live,
        masks,
        joint,
        placements,
        q,
        dt,
        damping,
        P,
        c,
        G,
        h,
        lb,
        ub,
        values,
        columns,
    )
    if status != OK:
        return TERM_FAILED, status, term
    if minimize and bounded_minimizer(P, c, G, h, lb, ub, factor, last, x):
        return SOLVED, OK, -1
    return ASSEMBLED, OK, -1
