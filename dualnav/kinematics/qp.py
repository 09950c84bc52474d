r"""The differential-IK QP of one tick, in joint velocities (EQUATIONS.md §D.3).

.. math::
    \min_{\dot q}\ \sum_t w_t\,\|J_t\dot q - v^*_t\|^2 + \mu\|\dot q\|^2
    \quad\text{s.t.}\quad \underline{\dot q}\le\dot q\le\overline{\dot q},\quad G\dot q\le h ,

written for qpsolvers as ``\tfrac12\dot q^T P\dot q + c^T\dot q`` with
``P = \sum_t J_t^T W_t J_t + \mu I`` and ``c = -\sum_t J_t^T W_t v^*_t`` (the cost above, halved).

**Infeasibility policy.** When the problem is infeasible or the solver fails (no solution,
a non-finite one, or one violating the constraints by more than ``FEASIBILITY_TOLERANCE``),
:func:`solve_ik` solves the slack-relaxed problem

.. math::  \min\ \tfrac12\dot q^T P\dot q + c^T\dot q + \tfrac{\sigma}{2}\|s\|^2
    \quad\text{s.t.}\quad \underline{\dot q}\le\dot q\le\overline{\dot q},\quad
    G_{soft}\dot q - s \le h_{soft},\quad G_{hard}\dot q\le h_{hard},\quad s\ge0,

which keeps the joint limits (and any hard row) exact and relaxes the barrier rows with a
heavy penalty ``\sigma``. If that fails too, the command is zero velocity. It never raises
out of the loop and never returns NaN; the reason is reported in :class:`IKInfo`. Then the
safety step (:func:`~dualnav.kinematics.safe_step`) scales the command so that every
constraint holds exactly on the integrated configuration.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sparse
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.ik_result import OPTIMAL, RELAXED, ZERO, IKInfo, IKResult
from dualnav.kinematics.limits.limit import Limit
from dualnav.kinematics.safety import safe_step
from dualnav.kinematics.tasks.task import Task

FloatArray = NDArray[np.float64]

#: Largest constraint violation [velocity units] accepted from a solver.
FEASIBILITY_TOLERANCE = 1e-6
#: A row or bound within this distance of its limit is reported as active.
ACTIVE_TOLERANCE = 1e-7
#: Options making each backend exact enough (users may override any of them).
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    # No polishing: osqp 1.1 prints "Polishing not needed" to stdout whatever ``verbose`` says
    # when the active set is empty (osqp/osqp#785); tight tolerances give the accuracy instead.
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False, "max_iter": 100000},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 4000},
    "daqp": {},
}
#: The slack-relaxed problem is badly scaled (heavy slack penalty) and only needs to be
#: approximately least-violating: the safety step makes the result exact. Looser tolerances.
RELAXED_SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": False, "max_iter": 20000},
    "proxqp": {"eps_abs": 1e-6, "eps_rel": 0.0, "max_iter": 2000},
    "daqp": {},
}
SPARSE_SOLVERS = ("osqp", "scs", "clarabel", "piqp", "highs")


@dataclass(frozen=True)
class _Assembly:
    problem: qpsolvers.Problem
    row_names: tuple[str, ...]
    hard_rows: NDArray[np.bool_]


def _assemble(
    configuration: Configuration,
    tasks: Sequence[Task],
    limits: Sequence[Limit],
    dt: float,
    damping: float,
) -> _Assembly:
    if not (np.isfinite(dt) and dt > 0.0):
        raise InvalidParameter(f"dt = {dt!r}: expected a finite step > 0 [s]")
    if not (np.isfinite(damping) and damping >= 0.0):
        raise InvalidParameter(f"damping = {damping!r}: expected a finite value >= 0")
    nv = configuration.nv
    P = damping * np.eye(nv)
    c = np.zeros(nv)
    for task in tasks:
        task_P, task_c = task.compute_qp_objective(configuration)
        P += task_P
        c += task_c
    lb = ub = None
    rows_G, rows_h, names, hard = [], [], [], []
    for limit in limits:
        bounds = limit.compute_qp_bounds(configuration, dt)
        if bounds is not None:
            lb = bounds[0] if lb is None else np.maximum(lb, bounds[0])
            ub = bounds[1] if ub is None else np.minimum(ub, bounds[1])
        rows = limit.compute_qp_inequalities(configuration, dt)
        if rows is not None:
            rows_G.append(rows[0])
            rows_h.append(rows[1])
            names.extend(limit.row_names())
            hard.extend([limit.hard] * rows[1].size)
    G = np.vstack(rows_G) if rows_G else None
    h = np.concatenate(rows_h) if rows_h else None
    problem = qpsolvers.Problem(P, c, G, h, lb=lb, ub=ub)
    return _Assembly(problem, tuple(names), np.array(hard, dtype=bool))


def build_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    limits: Sequence[Limit],
    dt: float,
    damping: float = 1e-12,
) -> qpsolvers.Problem:
    r"""The QP of one tick, not solved (for inspection), as a dense ``qpsolvers.Problem``.

    Args:
        configuration: the current configuration (updated).
        tasks: the cost terms.
        limits: bounds and inequality rows.
        dt: control step [s] (enters the position bounds and the barrier rows).
        damping: ``\mu``, Tikhonov regularization of ``\dot q``.
    """
    return _assemble(configuration, tasks, limits, dt, damping).problem


def _check_solver(solver: str) -> None:
    if solver not in qpsolvers.available_solvers:
        raise InvalidParameter(
            f"QP solver {solver!r} is not installed; installed solvers: "
            + ", ".join(sorted(qpsolvers.available_solvers))
        )


def _violation(problem: qpsolvers.Problem, x: FloatArray) -> float:
    worst = 0.0
    if problem.G is not None:
        worst = max(worst, float(np.max(problem.G @ x - problem.h, initial=0.0)))
    if problem.lb is not None:
        worst = max(worst, float(np.max(problem.lb - x, initial=0.0)))
    if problem.ub is not None:
        worst = max(worst, float(np.max(x - problem.ub, initial=0.0)))
    return worst


def _run_solver(
    problem: qpsolvers.Problem, solver: str, options: dict[str, Any], check_rows: bool = True
) -> tuple[FloatArray | None, str]:
    """Solve; return ``(x, "")`` or ``(None, reason)``. Never raises.

    ``check_rows=False`` (relaxed problem) skips the check of the inequality rows, which
    hold only up to the slack anyway; the bounds are clipped by the caller.
    """
    if solver in SPARSE_SOLVERS:
        G = None if problem.G is None else sparse.csc_matrix(problem.G)
        problem = qpsolvers.Problem(
            sparse.csc_matrix(problem.P), problem.q, G, problem.h, lb=problem.lb, ub=problem.ub
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(problem, solver=solver, **options)
    except Exception as error:  # a backend failure must not stop the control loop
        return None, f"{solver} raised {type(error).__name__}: {error}"
    x = solution.x
    if not solution.found or x is None:
        status = ""
        info = (solution.extras or {}).get("info")
        if info is not None and hasattr(info, "status"):
            status = f" (status {info.status!r})"
        return None, f"{solver} found no solution{status}"
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        return None, f"{solver} returned a non-finite solution"
    violation = _violation(problem, x) if check_rows else 0.0
    if violation > FEASIBILITY_TOLERANCE:
        return None, f"{solver} solution violates the constraints by {violation:.3g}"
    return x, ""


def _relaxed_problem(assembly: _Assembly, slack_weight: float) -> qpsolvers.Problem:
    problem = assembly.problem
    nv = problem.P.shape[0]
    soft = ~assembly.hard_rows
    m = int(np.count_nonzero(soft))
    P = np.zeros((nv + m, nv + m))
    P[:nv, :nv] = problem.P
    P[nv:, nv:] = slack_weight * np.eye(m)
    c = np.concatenate([problem.q, np.zeros(m)])
    G = np.zeros((problem.G.shape[0], nv + m))
    G[:, :nv] = problem.G
    G[np.flatnonzero(soft), nv + np.arange(m)] = -1.0
    lb = np.concatenate([np.full(nv, -np.inf) if problem.lb is None else problem.lb, np.zeros(m)])
    ub = np.concatenate([np.full(nv, np.inf) if problem.ub is None else problem.ub,
                         np.full(m, np.inf)])
    return qpsolvers.Problem(P, c, G, problem.h, lb=lb, ub=ub)


def _active_constraints(
    configuration: Configuration, assembly: _Assembly, x: FloatArray
) -> tuple[str, ...]:
    problem = assembly.problem
    active: list[str] = []
    if problem.lb is not None or problem.ub is not None:
        names = configuration.velocity_names()
        for bound, side, gap in (
            (problem.lb, "lower", None if problem.lb is None else x - problem.lb),
            (problem.ub, "upper", None if problem.ub is None else problem.ub - x),
        ):
            if bound is None or gap is None:
                continue
            hits = np.flatnonzero(np.isfinite(bound) & (gap <= ACTIVE_TOLERANCE))
            active.extend(f"velocity bound: {names[i]} {side}" for i in hits)
    if problem.G is not None:
        gap = problem.h - problem.G @ x
        active.extend(assembly.row_names[i] for i in np.flatnonzero(gap <= ACTIVE_TOLERANCE))
    return tuple(active)


def solve_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    limits: Sequence[Limit],
    dt: float,
    solver: str = "osqp",
    damping: float = 1e-12,
    safety: bool = True,
    slack_weight: float = 1e4,
    max_halvings: int = 8,
    **solver_options: Any,
) -> IKResult:
    r"""Solve the QP of one tick with the infeasibility policy and the safety step.

    Args:
        configuration: the current configuration (updated).
        tasks: the cost terms.
        limits: bounds and inequality rows.
        dt: control step [s].
        solver: any backend in ``qpsolvers.available_solvers``.
        damping: ``\mu``, Tikhonov regularization of ``\dot q``.
        safety: run :func:`~dualnav.kinematics.safe_step` on the command (the result then
            carries ``q_next`` and the scaled velocity).
        slack_weight: ``\sigma``, the penalty on the relaxed rows' slack [1/(m/s)^2 or
            1/(rad/s)^2: rows are normalized, so a slack is a velocity].
        max_halvings: the safety step's number of halvings.
        **solver_options: passed to the backend, over :data:`SOLVER_OPTIONS`.

    Returns:
        The command; ``status`` says whether the QP was solved as posed (``"optimal"``),
        relaxed (``"relaxed"``) or abandoned (``"zero"``).

    Raises:
        InvalidParameter: unknown solver (lists the installed ones), bad ``dt`` or damping.
            Errors raised while evaluating a task or limit (e.g. an undefined heading, a
            missing frame) are modelling errors, not infeasible ticks, and are not caught.
    """
    _check_solver(solver)
    assembly = _assemble(configuration, tasks, limits, dt, damping)
    options = {**SOLVER_OPTIONS.get(solver, {}), **solver_options}
    start = time.perf_counter()
    x, reason = _run_solver(assembly.problem, solver, options)
    status, max_slack = OPTIMAL, 0.0
    if x is None and assembly.problem.G is not None and np.any(~assembly.hard_rows):
        relaxed = _relaxed_problem(assembly, slack_weight)
        relaxed_options = {**RELAXED_SOLVER_OPTIONS.get(solver, {}), **solver_options}
        x_relaxed, reason_relaxed = _run_solver(relaxed, solver, relaxed_options, False)
        if x_relaxed is not None:
            nv = configuration.nv
            x, status = x_relaxed[:nv], RELAXED
            max_slack = float(np.max(x_relaxed[nv:], initial=0.0))
        else:
            reason += f"; relaxed problem: {reason_relaxed}"
    if x is None:
        x, status = np.zeros(configuration.nv), ZERO
    solve_time = time.perf_counter() - start
    problem = assembly.problem
    if status != ZERO and problem.lb is not None:
        x = np.clip(x, problem.lb, problem.ub)  # remove solver round-off on hard bounds
    active = _active_constraints(configuration, assembly, x) if status != ZERO else ()
    q_next, scale = None, 1.0
    if safety:
        q_next, scale = safe_step(configuration, x, dt, limits, max_halvings)
        x = scale * x
    info = IKInfo(solver, reason, status == RELAXED, max_slack, active, scale, solve_time)
    return IKResult(x, status, info, q_next)
