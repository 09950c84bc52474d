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
parameters, and those tasks' parameters copied into the array the assembly reads (the
tick's copy of every task's, :meth:`~dualnav.kinematics.IKProblem.compiled_inputs`). One
call from Python instead of three, and none of the glue between them.

:class:`CompiledTick` keeps a controller's arguments of the call between ticks (all but
the tick's own arrays are the same objects from tick to tick) and makes the call.
It returns :data:`SOLVED` or :data:`ASSEMBLED` when every hand and every fingertip was
commanded and every term evaluated; otherwise the stage that did not finish, and the
controller runs the tick stage by stage (whose Python methods name the hand, the
fingertip or the term, and hold the agents that must be held).

numba caches this module's compiled code by this file alone: after changing one of the
functions it calls (in other files), clear ``dualnav/control/__pycache__``.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np
from numba import njit
from numba.core.errors import TypingError

from dualnav.control.targets import HANDS_DONE, finger_commands, hand_commands
from dualnav.kinematics.qp import ACTIVE_TOLERANCE, CheckedSolution
from dualnav.kinematics.qp_problem import slacks_and_clip
from dualnav.kinematics.qp_unconstrained import bounded_minimizer
from dualnav.kinematics.term_kernel import assemble_terms, gather_parameters
from dualnav.kinematics.term_plan import OK

_PARAMETERS = operator.attrgetter("compiled_parameters")

__all__ = [
    "ASSEMBLED",
    "CompiledTick",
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
    slacks: np.ndarray,
    tolerance: float,
    parameters: tuple,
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
) -> tuple[int, int, int, float, int]:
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
            (``hand_parameters``: the twist tasks' ``compiled_parameters``, the commands
            written into them).
        tips ... finger_others: ``finger_commands``' other arguments (``feedforward``
            ``(F, 3)``: a view of the fingertip task's ``compiled_parameters``, the targets
            written into it).
        dt: the control period [s].
        minimize: try the minimizer (the solver's own first pass: ``daqp``'s).
        factor, last, x: :func:`~dualnav.kinematics.qp_unconstrained.bounded_minimizer`'s
            scratch ``(nv, nv)``, ``(nv,)`` and its output ``(nv,)``.
        slacks, tolerance: output ``(2 nv + m,)`` and the active tolerance of the check
            of the minimizer's solution (:func:`~dualnav.kinematics.qp_problem.slacks_and_clip`,
            which clips ``x``: :func:`~dualnav.kinematics.solve_ik`'s check of a solution).
        parameters: every term's owner's ``compiled_parameters`` (among them the arrays
            the stages wrote to), copied into ``live`` after the stages
            (:func:`~dualnav.kinematics.term_kernel.gather_parameters`).
        layout ... columns: the problem's arrays for
            :func:`~dualnav.kinematics.term_kernel.assemble_terms`
            (:meth:`~dualnav.kinematics.IKProblem.compiled_inputs`).

    Returns:
        ``(code, status, term, violation, active)``: :data:`SOLVED` (the QP's solution in
        ``x``, its slacks in ``slacks``), :data:`ASSEMBLED` or the stage that did not
        finish; ``assemble_terms``' ``(status, term)`` (``(OK, -1)`` unless
        :data:`TERM_FAILED`); ``slacks_and_clip``'s ``(violation, active)`` for
        :data:`SOLVED` (else ``(0, 0)``).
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
        return HANDS_HELD, OK, -1, 0.0, 0
    for i in range(hand_status.shape[0]):
        if hand_status[i] != 0:  # the law's OK: every hand evaluated
            return HANDS_HELD, OK, -1, 0.0, 0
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
        return FINGERS_HELD, OK, -1, 0.0, 0
    # every task's parameters (with what the stages wrote) into the assembly's copy of them
    gather_parameters(parameters, layout, live)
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
        return TERM_FAILED, status, term, 0.0, 0
    if minimize and bounded_minimizer(P, c, G, h, lb, ub, factor, last, x):
        violation, active = slacks_and_clip(x, lb, ub, G, h, tolerance, slacks)
        return SOLVED, OK, -1, violation, active
    return ASSEMBLED, OK, -1, 0.0, 0


class CompiledTick:
    """A controller's :func:`commands_and_qp`: its arguments, kept between ticks.

    For law (7) with the built-in twist and fingertip tasks and a QP of compiled terms
    only, once its first tick has laid the QP out. The arguments that do not change from
    tick to tick are made again whenever one of what they are made of is replaced: the
    problem's arrays, the solver, the controller's laws (``hand_nav``, ``finger_laws``),
    its scenario, its ``dt``, its tasks and constraint, a task's parameter array.

    Args:
        controller: the :class:`~dualnav.control.Controller` whose stages it runs.
    """

    def __init__(self, controller: Any) -> None:
        self.controller = controller
        nv = controller.robot.model.nv  # the minimizer's scratch
        self._minimizer = (np.empty((nv, nv)), np.empty(nv, dtype=np.int64), np.empty(nv))
        self._key: tuple = ()  # what the arguments below were made of
        self._arguments: tuple | None = None  # None: the call does not apply
        self._slacks = np.empty(0)  # the slacks of the minimizer's solution (_made's)

    def _sources(self, problem: Any, arrays: tuple, backend: Any) -> tuple:
        owner = self.controller
        task = owner.finger_task
        return (
            arrays,
            backend,
            owner.hand_nav,
            owner.scenario,
            owner.dt,
            *owner.finger_laws,  # (law, fingertips) pairs: a new pair for a new law
            task,
            task._feedforward,
            owner.finger_constraint,
            *owner.twist_tasks,
            *map(_PARAMETERS, problem.plan.owners),  # the arrays the call reads and writes
        )

    def commands(self, config: Any, ik: Any) -> tuple[Any, ...] | None:
        """Stages 1-3 and the QP's assembly at ``config``, and the minimizer's solution.

        Returns what ``Controller.command_hands`` and ``command_fingers`` return, the QP
        of ``ik`` (a :class:`~dualnav.kinematics.PreparedIK`) assembled at ``config``, and
        its solution when the solver's first pass (``daqp``'s minimizer) finds it here
        (else ``None``); ``None`` when the call does not apply, or when an agent must be
        held or a term could not be evaluated (the stages then run one by one, and report
        it, or raise).
        """
        owner = self.controller
        task = owner.finger_task
        if owner._hand_ids is None or owner._tip_ids is None or task is None:
            return None
        damping, dt = owner.scenario.qp["damping"], owner.dt
        problem = ik.problem
        # None: a bad dt or damping too; the call copies the parameters itself
        compiled = problem.compiled_inputs(config, dt, damping, copy_parameters=False)
        if compiled is None:
            return None
        (joint, placements, q), arrays = compiled
        backend = ik.backend(owner.scenario.solver, {})
        sources = self._sources(problem, arrays, backend)
        if len(sources) != len(self._key) or not all(map(operator.is_, sources, self._key)):
            self._key, self._arguments = sources, self._made(problem, arrays, backend)
        if self._arguments is None:
            return None
        n_h, n_f = len(owner.hands), len(owner.fingers)
        # every entry written by the call, except the 3-D columns of planar fingers' controls
        states, controls, phi, goals = (
            np.empty((n_h, 3)),
            np.empty((n_h, 2)),
            np.empty(n_h),
            np.empty((n_h, 3)),
        )
        positions, finger_controls = np.empty((n_f, 3)), np.zeros((n_f, owner._finger_dim))
        try:
            code, term_status, term, violation, active = commands_and_qp(
                placements,
                joint,
                q,
                damping,
                states,
                controls,
                phi,
                goals,
                np.empty(n_h, dtype=np.int64),
                positions,
                finger_controls,
                *self._arguments,
            )
        except TypingError:  # an array kept above changed in place (made read-only): numba
            self._arguments = None  # refuses it before running; the stages, until a new key
            return None
        if code not in (SOLVED, ASSEMBLED):
            return None
        problem.compiled_assembled(config, dt, term_status, term)
        solution = None
        if code == SOLVED:  # checked where it was found; the slacks are read at once
            x = self._minimizer[2].copy()  # the result's own
            solution = CheckedSolution(x, self._slacks, violation, active)
        finger_phi = owner._finger_status[0].copy()
        return states, controls, phi, goals, positions, finger_controls, finger_phi, solution

    def _made(self, problem: Any, arrays: tuple, backend: Any) -> tuple | None:
        """:func:`commands_and_qp`' arguments after the tick's own arrays.

        ``None`` when a task the stages write to is not in the problem's plan (its
        parameters would not be copied where the assembly reads them), or when the
        owners' parameters are not arrays the call can copy
        (:meth:`~dualnav.kinematics.term_plan.TermPlan.parameters`).
        """
        owner = self.controller
        sc, constraint, task = owner.scenario, owner.finger_constraint, owner.finger_task
        plan = problem.plan
        parameters = plan.parameters()
        planned = {id(term_owner) for term_owner in plan.owners}
        written = [task, *owner.twist_tasks]
        if not parameters or any(id(written_to) not in planned for written_to in written):
            return None
        self._slacks = np.empty(2 * problem.c.size + problem.h.size)  # the solution's
        return (
            owner._hand_ids,
            tuple(twist.compiled_parameters for twist in owner.twist_tasks),
            owner.hand_nav.kernel_args,
            sc.hand_max_speed,
            sc.hand_max_turn_rate,
            *owner._tip_ids,
            constraint.fingertip_set.bases,
            owner._finger_spans,
            tuple(law.packed_args for law, _ in owner.finger_laws),
            tuple(-law.params.K for law, _ in owner.finger_laws),
            sc.finger_max_speed,
            task._feedforward.reshape(-1, 3),
            *owner._finger_status,
            owner.dt,
            backend.first_pass_minimizer,
            *self._minimizer,
            self._slacks,
            ACTIVE_TOLERANCE,
            parameters,
            *arrays,
        )
