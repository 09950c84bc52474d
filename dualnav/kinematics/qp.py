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

**Built once, updated in place.** The first call with a list of tasks and limits at a
configuration builds an :class:`~dualnav.kinematics.IKProblem` (row layout, names, task
groups) and a persistent solver (:mod:`~dualnav.kinematics.qp_backends`); later calls with
the same objects only evaluate them and update the solver's data. ``daqp`` is the default:
on dualnav's problems it is the fastest backend that meets the accuracy bar (joint limits
exact after integration, finger constraints >= 0 along the random closed loops of the
tests; see ``benchmarks/tick.py`` for the figures).
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import qpsolvers
from numpy.typing import NDArray

from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.ik_result import OPTIMAL, RELAXED, ZERO, IKResult
from dualnav.kinematics.limits.limit import Limit
from dualnav.kinematics.qp_backends import SPARSE_SOLVERS, Backend, make_backend
from dualnav.kinematics.qp_problem import IKProblem
from dualnav.kinematics.safety import SafetyCheck, checked_limits
from dualnav.kinematics.tasks.task import Task

FloatArray = NDArray[np.float64]

__all__ = [
    "SPARSE_SOLVERS",
    "CheckedSolution",
    "PreparedIK",
    "build_ik",
    "prepare_ik",
    "prepared_ik",
    "solve_ik",
]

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
#: Problems kept per configuration (one per list of tasks and limits it is solved with).
MAX_CACHED_PROBLEMS = 8


class PreparedIK:
    """A problem and the solvers set up for it: what :func:`solve_ik` keeps between calls.

    Made by :func:`prepared_ik`, once per configuration and list of tasks and limits.

    Attributes:
        problem: the :class:`~dualnav.kinematics.IKProblem`.
        checked_limits: the limits the safety step checks.
        safety: their safety step (:class:`~dualnav.kinematics.safety.SafetyCheck`).
    """

    def __init__(self, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        self.problem = IKProblem(tasks, limits)
        self.backends: dict[Any, Backend] = {}
        # the command is clipped to the bounds: limits exact inside them need no check
        self.checked_limits = checked_limits(limits)
        self.safety = SafetyCheck(self.checked_limits)

    def backend(self, solver: str, options: dict[str, Any], relaxed: bool = False) -> Backend:
        """The solver set up for this problem (made on first use; ``relaxed``: its slack form's).

        Raises:
            InvalidParameter: the solver is not installed (the message lists those that are).
        """
        try:
            key: Any = (solver, relaxed, *sorted(options.items())) if options else (solver, relaxed)
            hash(key)
        except TypeError:  # an unhashable option value
            key = (solver, relaxed, repr(sorted(options.items())))
        backend = self.backends.get(key)
        if backend is None:
            defaults = (RELAXED_SOLVER_OPTIONS if relaxed else SOLVER_OPTIONS).get(solver, {})
            backend = self.backends[key] = make_backend(solver, {**defaults, **options})
        return backend

    def solve(
        self,
        configuration: Configuration,
        dt: float,
        solver: str = "daqp",
        damping: float = 1e-12,
        safety: bool = True,
        slack_weight: float = 1e4,
        max_halvings: int = 8,
        assembled: bool = False,
        solution: FloatArray | CheckedSolution | None = None,
        **solver_options: Any,
    ) -> IKResult:
        """:func:`solve_ik` on this problem at ``configuration`` (the one it was prepared at).

        The arguments are :func:`solve_ik`'s after ``limits``.
        """
        backend = self.backend(solver, solver_options)
        problem = self.problem
        if not assembled:
            problem.assemble(configuration, dt, damping)
        start = time.perf_counter()
        found: FloatArray | CheckedSolution | None
        if assembled and solution is not None:
            found, reason = solution, ""
        else:
            found, reason = backend.solve(
                problem.P,
                problem.c,
                problem.G,
                problem.h,
                problem.lb,
                problem.ub,
                problem.structure,
            )
        x, reason, active = _checked(problem, solver, found, reason)
        status, max_slack = OPTIMAL, 0.0
        if x is None and not problem.hard_rows.all():
            P, c, G, h, lb, ub = problem.relaxed(slack_weight)
            x_relaxed, reason_relaxed = self.backend(solver, solver_options, relaxed=True).solve(
                P, c, G, h, lb, ub, problem.structure
            )
            nv = configuration.nv
            if x_relaxed is not None and np.shape(x_relaxed) != c.shape:
                reason += f"; relaxed problem: {solver} returned a solution of shape "
                reason += f"{np.shape(x_relaxed)}"
            elif x_relaxed is not None and np.isfinite(x_relaxed).all():
                x, status = np.array(x_relaxed[:nv], dtype=float), RELAXED
                max_slack = float(np.max(x_relaxed[nv:], initial=0.0))
                slacks, _, active = problem.check_and_clip(x, ACTIVE_TOLERANCE)
                reason += _relaxed_rows(problem, slacks[: 2 * nv], x_relaxed[nv:])
            else:
                reason += f"; relaxed problem: {reason_relaxed or 'non-finite solution'}"
        if x is None:
            x, status = np.zeros(configuration.nv), ZERO
        solve_time = time.perf_counter() - start
        q_next, scale = None, 1.0
        if safety:
            # x lies within every limit's bounds here (clipped, or zero)
            q_next, scale = self.safety.step(configuration, x, dt, max_halvings)
            if scale != 1.0:  # x is this call's own array
                x = scale * x
        return IKResult.from_solver(  # x: a finite float (nv,) array, checked above
            x,
            status,
            q_next,
            solver=solver,
            reason=reason,
            used_slack=status == RELAXED,
            max_slack=max_slack,
            active=active,
            scale=scale,
            solve_time=solve_time,
        )


_CACHE: weakref.WeakKeyDictionary[Configuration, dict[tuple, PreparedIK]] = (
    weakref.WeakKeyDictionary()
)


def prepared_ik(
    configuration: Configuration, tasks: Sequence[Task], limits: Sequence[Limit]
) -> PreparedIK:
    """The problem of these tasks and limits at this configuration, built on first use.

    What :func:`solve_ik` looks up every call (a caller that also assembles or inspects
    the problem looks it up once, and calls :meth:`PreparedIK.solve`). The entry holds the
    tasks and limits themselves, so their ids in the key stay theirs.
    """
    problems = _CACHE.get(configuration)
    if problems is None:
        problems = _CACHE[configuration] = {}
    key = (*map(id, tasks), None, *map(id, limits))
    entry = problems.get(key)
    if entry is None:
        if len(problems) >= MAX_CACHED_PROBLEMS:
            problems.pop(next(iter(problems)))
        entry = problems[key] = PreparedIK(tasks, limits)
    return entry


def prepare_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    limits: Sequence[Limit],
    solver: str = "daqp",
    **solver_options: Any,
) -> tuple[IKProblem, Backend]:
    """The problem and the solver that :func:`solve_ik` uses for these objects.

    Built on first use and kept (per configuration) for the next calls with the same task
    and limit objects; for inspection and for timing the stages of a tick separately.

    Raises:
        InvalidParameter: the solver is not installed (the message lists those that are).
    """
    entry = prepared_ik(configuration, tasks, limits)
    return entry.problem, entry.backend(solver, solver_options)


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

    Returns:
        A problem owning copies of the arrays (``G``, ``h`` are ``None`` without rows).
    """
    problem = prepared_ik(configuration, tasks, limits).problem
    problem.assemble(configuration, dt, damping)
    G, h = (problem.G.copy(), problem.h.copy()) if problem.h.size else (None, None)
    return qpsolvers.Problem(
        problem.P.copy(), problem.c.copy(), G=G, h=h, lb=problem.lb.copy(), ub=problem.ub.copy()
    )


class CheckedSolution(NamedTuple):
    """An assembled problem's solution with its check made by compiled code.

    What :meth:`~dualnav.kinematics.IKProblem.check_and_clip` computes, computed where the
    solution was found (``qp_problem.slacks_and_clip`` on ``x`` with
    :data:`ACTIVE_TOLERANCE`, as :func:`_checked` calls it): :meth:`PreparedIK.solve`
    then judges it as any solver's (``solution=``), without a second pass. Its values are
    trusted as that check's (a ``violation`` understated is not found out); arrays not of
    the problem's sizes and types get the solver's check instead.
    """

    #: the solution, clipped to the bounds: the caller's own array, kept by the result
    x: FloatArray
    #: its slacks ``[x - lb, ub - x, h - G x]`` before the clip, ``(2 nv + m,)``
    slacks: FloatArray
    #: the largest violation (``inf``: ``x`` not finite)
    violation: float
    #: the number of slacks ``<= ACTIVE_TOLERANCE``
    active: int


def _well_formed(problem: IKProblem, solution: CheckedSolution) -> bool:
    """Whether ``solution``'s arrays are of this problem's sizes, as the compiled check's."""
    x, slacks = solution.x, solution.slacks
    return (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.shape == problem.c.shape
        and x.flags.writeable
        and type(slacks) is np.ndarray
        and slacks.shape == (2 * x.size + problem.h.size,)
        and solution.violation >= 0.0  # not NaN
    )


def _checked(
    problem: IKProblem, solver: str, x: FloatArray | CheckedSolution | None, reason: str
) -> tuple[FloatArray | None, str, tuple[str, ...]]:
    """``(x, reason, active)``, ``x = None`` if missing, non-finite or violating the limits.

    A returned ``x`` is a new array, clipped to the bounds (solver round-off on hard
    bounds); ``active`` names the bounds and rows active at the solver's ``x``.
    """
    if x is None:
        return None, reason, ()
    if isinstance(x, CheckedSolution) and _well_formed(problem, x):
        x, slacks, violation, count = x  # its slacks computed where it was found
        active = problem.active_names(slacks, count, ACTIVE_TOLERANCE)
    else:
        if isinstance(x, CheckedSolution):  # not as slacks_and_clip leaves it: checked here
            x = x.x
        x = np.array(x, dtype=float)  # ours to clip (a solver may hand out its own buffer)
        if x.shape != problem.c.shape:
            return None, f"{solver} returned a solution of shape {x.shape}", ()
        _, violation, active = problem.check_and_clip(x, ACTIVE_TOLERANCE)
    if violation == math.inf:
        return None, f"{solver} returned a non-finite solution", ()
    if violation > FEASIBILITY_TOLERANCE:
        return None, f"{solver} solution violates the constraints by {violation:.3g}", ()
    return x, "", active


def _relaxed_rows(
    problem: IKProblem, bound_slacks: FloatArray, row_slacks: FloatArray, shown: int = 3
) -> str:
    """``"; relaxed: <row> (slack s), ...; held by the bounds of: <joint> lower, ..."``.

    The soft rows that needed the most slack, and the velocity bounds active in the relaxed
    solution (``bound_slacks``: its ``[x - lb, ub - x]``) on the joints that move the first
    of them, those it depends on most first: the joint limits that kept it from being met.
    Without such a bound, the row conflicts with another row.
    """
    soft = np.flatnonzero(~problem.hard_rows)
    order = np.argsort(-row_slacks)[:shown]
    first_row = len(problem.names) - problem.hard_rows.size  # names: bounds, then rows
    parts = [
        f"{problem.names[first_row + soft[j]]} (slack {row_slacks[j]:.3g})"
        for j in order
        if row_slacks[j] > FEASIBILITY_TOLERANCE
    ]
    if not parts:
        return ""
    # active bounds of the joints that move the most relaxed row, the strongest first
    pull = np.abs(problem.G[soft[order[0]]])
    pull = np.concatenate([pull, pull])  # lower bounds, then upper ones, as in names
    active = np.flatnonzero((bound_slacks <= ACTIVE_TOLERANCE) & (pull > 1e-9 * pull.max()))
    active = active[np.argsort(-pull[active], kind="stable")]
    held = [problem.names[i].removeprefix("velocity bound: ") for i in active[:shown]]
    if active.size > shown:
        held.append(f"{active.size - shown} more")
    return f"; relaxed: {', '.join(parts)}" + (
        f"; held by the bounds of: {', '.join(held)}"
        if held
        else "; no bound of its joints is active (it conflicts with another row)"
    )


def solve_ik(
    configuration: Configuration,
    tasks: Sequence[Task],
    limits: Sequence[Limit],
    dt: float,
    solver: str = "daqp",
    damping: float = 1e-12,
    safety: bool = True,
    slack_weight: float = 1e4,
    max_halvings: int = 8,
    assembled: bool = False,
    solution: FloatArray | CheckedSolution | None = None,
    **solver_options: Any,
) -> IKResult:
    r"""Solve the QP of one tick with the infeasibility policy and the safety step.

    The problem's structure and the solver are set up on the first call with a given list
    of tasks and limits at a configuration, and reused (values updated in place) on the
    next calls with the same objects: pass the same tasks and limits every tick.

    Args:
        configuration: the current configuration (updated).
        tasks: the cost terms.
        limits: bounds and inequality rows.
        dt: control step [s].
        solver: any backend in ``qpsolvers.available_solvers`` (``daqp``, the default, is
            the fastest exact one on dualnav's problems: see ``benchmarks/tick.py``).
        damping: ``\mu``, Tikhonov regularization of ``\dot q``.
        safety: run :func:`~dualnav.kinematics.safe_step` on the command (the result then
            carries ``q_next`` and the scaled velocity), on the limits not marked
            ``exact_bounds`` (the command is clipped to the bounds first).
        slack_weight: ``\sigma``, the penalty on the relaxed rows' slack [1/(m/s)^2 or
            1/(rad/s)^2: rows are normalized, so a slack is a velocity].
        max_halvings: the safety step's number of halvings.
        assembled: the problem of these tasks and limits (:func:`prepare_ik`) is already
            assembled at this configuration, ``dt`` and ``damping`` (by compiled code on
            :meth:`~dualnav.kinematics.IKProblem.compiled_inputs`): solve it as it is.
        solution: with ``assembled``, the assembled problem's solution as the caller found
            it (the compiled minimizer of :mod:`~dualnav.kinematics.qp_unconstrained`):
            checked as a solver's would be (shape, finite, every bound and row), and the
            solver not called; or a :class:`CheckedSolution`, whose check the caller's
            compiled code made (judged the same way); ``None``: the solver solves it.
        **solver_options: passed to the backend, over :data:`SOLVER_OPTIONS`.

    Returns:
        The command; ``status`` says whether the QP was solved as posed (``"optimal"``),
        relaxed (``"relaxed"``) or abandoned (``"zero"``).

    Raises:
        InvalidParameter: unknown solver (lists the installed ones), bad ``dt`` or damping.
            Errors raised while evaluating a task or limit (e.g. an undefined heading, a
            missing frame) are modelling errors, not infeasible ticks, and are not caught.
    """
    return prepared_ik(configuration, tasks, limits).solve(
        configuration,
        dt,
        solver,
        damping,
        safety,
        slack_weight,
        max_halvings,
        assembled,
        solution,
        **solver_options,
    )
