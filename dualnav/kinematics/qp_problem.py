r"""The QP of a fixed list of tasks and limits, assembled in place every tick (EQUATIONS.md §D.3).

.. math::
    P = A^T W A + \mu I,\qquad c = -A^T W b,\qquad
    A = \begin{bmatrix}J_1\\ \vdots\\ J_T\end{bmatrix},\quad
    b = \begin{bmatrix}v^*_1\\ \vdots\\ v^*_T\end{bmatrix},\quad
    W = \operatorname{diag}(w_1, \dots, w_T),

the cost :math:`\sum_t w_t\|J_t\dot q - v^*_t\|^2 + \mu\|\dot q\|^2` halved (qpsolvers'
``\tfrac12 x^T P x + c^T x``), under the limits' bounds ``lb <= qdot <= ub`` (the tightest of
all) and their stacked rows ``G qdot <= h``.

An :class:`IKProblem` is built once for a list of tasks and limits (the controller passes
the same objects every tick): consecutive tasks of one kind are grouped (a
:class:`~dualnav.kinematics.tasks.TaskGroup` evaluates them at once), and the row layout and
the names of bounds and rows are fixed then; :meth:`IKProblem.assemble` only computes
values: the cost accumulated group by group in one compiled loop
(:func:`add_weighted_gram`, over each row's nonzero columns), the rows concatenated. When a
task or limit returns a different number of rows, the layout is rebuilt and
:attr:`IKProblem.structure` changes, which tells persistent solvers to set up again.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.limit import Limit
from dualnav.kinematics.tasks.task import Task, TaskGroup
from dualnav.kinematics.term_kernel import assemble_terms
from dualnav.kinematics.term_kinds import add_weighted_gram, mirror_upper
from dualnav.kinematics.term_plan import TermPlan

FloatArray = NDArray[np.float64]
_STRUCTURES = itertools.count()
# for plans whose terms read no Jacobian: read-only and column-major (only: two columns) as
# joint_jacobians(), for one compiled signature
_NO_JACOBIANS = np.zeros((6, 2), order="F")
_NO_JACOBIANS.flags.writeable = False


def _consecutive(tasks: Sequence[Task]) -> list[tuple[tuple[Any, Task], list[Task]]]:
    """Runs of consecutive tasks sharing one ``make_group`` (keyed by it and the first task)."""
    runs: list[tuple[tuple[Any, Task], list[Task]]] = []
    for task in tasks:
        # the function behind the classmethod: shared by subclasses that do not override it
        key = getattr(type(task).make_group, "__func__", type(task).make_group)
        if runs and runs[-1][0][0] == key:
            runs[-1][1].append(task)
        else:
            runs.append(((key, task), [task]))
    return runs


def _step_error(dt: Any, damping: Any) -> InvalidParameter | None:
    """The error naming a ``dt`` or ``damping`` the QP cannot be assembled with, or None."""
    if type(dt) is float and type(damping) is float and 0.0 < dt < math.inf:
        if 0.0 <= damping < math.inf:  # every tick's case, in a tenth of the checks' time
            return None
    if not (_is_finite(dt) and dt > 0.0):
        return InvalidParameter(f"dt = {dt!r}: expected a finite step > 0 [s]")
    if not (_is_finite(damping) and damping >= 0.0):
        return InvalidParameter(f"damping = {damping!r}: expected a finite value >= 0")
    return None


def _is_finite(value: Any) -> bool:
    """``math.isfinite`` for Python numbers (a tenth of numpy's cost), numpy's for the rest.

    ``False`` for what is not one number (a string, an array of several).
    """
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    try:
        return bool(np.isfinite(value))
    except (TypeError, ValueError):
        return False


@njit(cache=True)
def slacks_and_clip(
    x: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    G: FloatArray,
    h: FloatArray,
    tolerance: float,
    out: FloatArray,
) -> tuple[float, int]:
    """``[x - lb, ub - x, h - G x]`` into ``out``, then ``x`` clipped to the bounds in place.

    Args:
        x: a solution, ``(n,)``; clipped to ``[lb, ub]`` in place (as
            ``np.minimum(np.maximum(x, lb), ub)``) when it is finite.
        lb: ``(n,)``.
        ub: ``(n,)``.
        G: ``(m, n)``.
        h: ``(m,)``.
        tolerance: a slack ``<= tolerance`` counts as active.
        out: output, ``(2 n + m,)``.

    Returns:
        ``(violation, active)``: the largest violation ``max(0, -min(out))`` (NaN slacks
        are skipped) and the number of active slacks; ``(inf, 0)`` (the slacks written,
        ``x`` not clipped) if ``x`` is not finite.
    """
    n, m = x.shape[0], h.shape[0]
    for j in range(n):
        out[j], out[n + j] = x[j] - lb[j], ub[j] - x[j]
    for i in range(m):
        row = 0.0
        for j in range(n):
            row += G[i, j] * x[j]
        out[2 * n + i] = h[i] - row
    for j in range(n):
        if not math.isfinite(x[j]):
            return math.inf, 0
    worst = 0.0
    active = 0
    for k in range(2 * n + m):
        if -out[k] > worst:
            worst = -out[k]
        if out[k] <= tolerance:
            active += 1
    for j in range(n):  # np.minimum(np.maximum(x, lb), ub): ties and NaN bounds as numpy
        value = x[j] if x[j] > lb[j] else lb[j]  # a tie gives the bound, a NaN bound NaN
        if value == value:
            value = value if value < ub[j] else ub[j]
        x[j] = value
    return worst, active


class IKProblem:
    """The QP of one list of tasks and limits, its arrays reused tick after tick.

    Args:
        tasks: the cost terms.
        limits: bounds and inequality rows.

    Attributes:
        P: ``(nv, nv)``; c: ``(nv,)``; G: ``(m, nv)``; h: ``(m,)``; lb, ub: ``(nv,)``
            (``-inf`` / ``inf`` where no limit bounds a joint). Overwritten by every
            :meth:`assemble`: copy them to keep values.
        names: a name per bound (``nv`` lower, ``nv`` upper), then per row.
        hard_rows: ``(m,)``, rows kept exactly in the slack-relaxed problem.
        structure: a number that changes whenever the dimensions do.
    """

    def __init__(self, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        self.tasks = tuple(tasks)
        self.limits = tuple(limits)
        self.structure = -1
        self._model: Any = None  # the model the plan and the groups were made for
        self._task_sizes: tuple[int, ...] | None = None
        self._row_sizes: tuple[int, ...] = ()
        self._compiled_only = False  # set by _prepare
        self._compiled_arrays: tuple | None = None  # compiled_inputs' arrays, per layout

    def _prepare(self, configuration: Configuration) -> None:
        """Split the tasks and limits into compiled terms and Python ones, for this model."""
        owners, terms = [], []
        python_tasks = []
        for task in self.tasks:
            term = task.compiled_term(configuration)
            if term is None:
                python_tasks.append(task)
            else:
                owners.append(task)
                terms.append(term)
        self.groups: tuple[TaskGroup, ...] = tuple(
            type(first).make_group(list(group)) for (_, first), group in _consecutive(python_tasks)
        )
        self._python_limits: list[tuple[int, Limit]] = []
        limit_terms: list[tuple[int, Limit, Any]] = []
        for index, limit in enumerate(self.limits):
            term = limit.compiled_term(configuration)
            if term is None:
                self._python_limits.append((index, limit))
            else:
                limit_terms.append((index, limit, term))
        self._compiled_rows = {index: term.rows for index, _, term in limit_terms}
        # no Python term: the row counts, hence the layout, are fixed for this model
        self._compiled_only = not self.groups and not self._python_limits
        self._limit_terms = limit_terms
        self._task_owners, self._task_terms = owners, terms
        self._model = configuration.model
        self._task_sizes = None  # a new layout at the next assembly
        self._uses_jacobians = any(
            term.masks is not None for term in [*terms, *(term for *_, term in limit_terms)]
        )

    def _layout(self, configuration: Configuration, task_sizes: tuple, row_sizes: tuple) -> None:
        """Allocate the arrays for these row counts, name the bounds and rows, lay out the plan."""
        nv = configuration.nv
        self._task_sizes, self._row_sizes = task_sizes, row_sizes
        starts = np.concatenate([[0], np.cumsum(row_sizes, dtype=np.int64)])
        self._row_starts = starts
        self.G = np.zeros((int(starts[-1]), nv))
        self.h = np.zeros(self.G.shape[0])
        self.P = np.zeros((nv, nv))
        self.c = np.zeros(nv)
        self.lb = np.zeros(nv)
        self.ub = np.zeros(nv)
        self._columns = np.zeros(nv, dtype=np.int64)  # add_weighted_gram's scratch
        self.plan = TermPlan(
            [*self._task_owners, *(limit for _, limit, _ in self._limit_terms)],
            [*self._task_terms, *(term for *_, term in self._limit_terms)],
            nv,
            [0] * len(self._task_terms) + [int(starts[i]) for i, *_ in self._limit_terms],
        )
        velocity_names = configuration.velocity_names()
        names = [f"velocity bound: {name} lower" for name in velocity_names]
        names += [f"velocity bound: {name} upper" for name in velocity_names]
        hard: list[bool] = []
        for limit, size in zip(self.limits, row_sizes, strict=True):
            if size:
                row_names = tuple(limit.row_names())
                if not row_names:  # Limit's default: the rows are numbered
                    row_names = tuple(f"{limit.name}: row {k}" for k in range(size))
                elif len(row_names) != size:  # names are read by index: they must match
                    raise InvalidParameter(
                        f"limit {limit.name!r}: row_names() gives {len(row_names)} names for "
                        f"its {size} rows: expected one name per row"
                    )
                names.extend(row_names)
                hard.extend([limit.hard] * size)
        self.names = tuple(names)
        self.hard_rows = np.array(hard, dtype=bool)
        self.structure = next(_STRUCTURES)

    def assemble(self, configuration: Configuration, dt: float, damping: float) -> None:
        r"""Evaluate every task and limit at ``configuration`` into the arrays.

        The tasks and limits with a compiled term (every built-in one) are evaluated in one
        call of :func:`~dualnav.kinematics.term_kernel.assemble_terms`; the others through
        their Python methods, into the same arrays.

        Args:
            configuration: the current configuration (updated).
            dt: control step [s] (enters the position bounds and the barrier rows).
            damping: ``\mu``, Tikhonov regularization of ``\dot q``.

        Raises:
            InvalidParameter: bad ``dt`` or ``damping``.
        """
        error = _step_error(dt, damping)
        if error is not None:
            raise error
        if configuration.model is not self._model:
            self._prepare(configuration)
        task_rows: list[Any]
        limit_rows: list[Any]
        if self._compiled_only and self._task_sizes is not None:  # its layout is final
            task_rows, limit_rows = [], []
        else:
            task_rows, limit_rows = self._evaluate_layout(configuration, dt)
        plan = self.plan
        live = plan.live()
        if live is None:  # a task's parameters changed size: bound to another model since
            self._prepare(configuration)  # (a posture task shared by two models' problems)
            task_rows, limit_rows = self._evaluate_layout(configuration, dt)
            plan = self.plan
            live = plan.live()
            if live is None:
                raise plan.size_error()
        arrays = self._kernel_arrays()  # its live is the array live() just filled
        status, term = assemble_terms(  # type: ignore[call-arg]
            *arrays[:5], *self._state(configuration), float(dt), float(damping), *arrays[5:]
        )
        if status:
            self._raise_failure(plan.owners[term], configuration, dt, status)
        if task_rows:  # onto the compiled call's P, whose lower triangle it then mirrored
            for jacobian, target, weights in task_rows:
                add_weighted_gram(jacobian, weights, target, self.P, self.c, self._columns)
            mirror_upper(self.P)
        for index, rows in limit_rows:
            if rows is not None and rows[1].size:
                start = self._row_starts[index]
                self.G[start : start + rows[1].size] = rows[0]
                self.h[start : start + rows[1].size] = rows[1]
        if self._python_limits:
            self._bounds(configuration, dt)
        plan.store(configuration)

    def compiled_inputs(
        self,
        configuration: Configuration,
        dt: float,
        damping: float,
        copy_parameters: bool = True,
    ) -> tuple[tuple, tuple] | None:
        """:func:`~dualnav.kinematics.term_kernel.assemble_terms`' arrays, for a compiled caller.

        For a problem whose every task and limit has a compiled term, assembled once at
        this configuration's model, and a valid ``dt`` and ``damping``. The owners'
        parameters are copied into the plan's array (``live``,
        :meth:`~dualnav.kinematics.term_plan.TermPlan.live`), unless ``copy_parameters``
        is false: the caller then copies them itself, after writing the ones it writes
        (:func:`~dualnav.kinematics.term_kernel.gather_parameters` on
        ``TermPlan.parameters()``), before it calls ``assemble_terms``.

        Returns:
            ``(state, arrays)``: the configuration's ``(joint Jacobians, placements, q)``
            and the problem's ``(layout, ints, consts, live, masks, P, c, G, h, lb, ub,
            values, columns)`` (one tuple, the same object as long as the layout holds):
            ``assemble_terms(*arrays[:5], *state, dt, damping, *arrays[5:])``; ``None``
            otherwise (the caller then uses :meth:`assemble`, which names a bad value).
            After the call, :meth:`compiled_assembled`.
        """
        if not self._compiled_only or self._task_sizes is None:
            return None
        if configuration.model is not self._model or _step_error(dt, damping) is not None:
            return None
        if copy_parameters and self.plan.live() is None:
            return None
        return self._state(configuration), self._kernel_arrays()

    def _kernel_arrays(self) -> tuple:
        """``assemble_terms``' arrays of this layout (:meth:`compiled_inputs`), made once."""
        plan, arrays = self.plan, self._compiled_arrays
        if arrays is None or arrays[0] is not plan.layout:
            arrays = self._compiled_arrays = (
                plan.layout,
                plan.ints,
                plan.consts,
                plan.own_live,
                plan.masks,
                self.P,
                self.c,
                self.G,
                self.h,
                self.lb,
                self.ub,
                plan.values,
                self._columns,
            )
        return arrays

    def _state(self, configuration: Configuration) -> tuple:
        """The configuration's joint Jacobians, frame placements and ``q``, as compiled."""
        joint = configuration.joint_jacobians() if self._uses_jacobians else _NO_JACOBIANS
        return joint, configuration.placements(), configuration.q

    def compiled_assembled(
        self, configuration: Configuration, dt: float, status: int, term: int
    ) -> None:
        """After ``assemble_terms`` on :meth:`compiled_inputs`: what :meth:`assemble` does next.

        Raises the failing term's own error (``status``, ``term``: what ``assemble_terms``
        returned, not OK), else hands the limits their constraint values.
        """
        if status:
            self._raise_failure(self.plan.owners[term], configuration, dt, status)
        self.plan.store(configuration)

    def _evaluate_layout(self, configuration: Configuration, dt: float) -> tuple[list, list]:
        """The Python terms' rows (:meth:`_evaluate`), the arrays laid out for their sizes."""
        task_rows, limit_rows = self._evaluate(configuration, dt)
        task_sizes = tuple(jacobian.shape[0] for jacobian, _, _ in task_rows)
        if limit_rows:
            sizes = dict(self._compiled_rows)
            sizes.update((index, 0 if r is None else r[1].size) for index, r in limit_rows)
            row_sizes = tuple(sizes[index] for index in range(len(self.limits)))
        else:
            row_sizes = tuple(self._compiled_rows.get(i, 0) for i in range(len(self.limits)))
        if task_sizes != self._task_sizes or row_sizes != self._row_sizes:
            self._layout(configuration, task_sizes, row_sizes)
        return task_rows, limit_rows

    @staticmethod
    def _raise_failure(owner: Task | Limit, configuration: Configuration, dt: float, status: int):
        """Re-evaluate a term the compiled call could not through its Python methods."""
        if isinstance(owner, Task):
            owner.compute_rows(configuration)  # raises the task's own error
        else:
            owner.compute_qp_inequalities(configuration, dt)
        raise InvalidParameter(  # pragma: no cover - the Python methods raise first
            f"{type(owner).__name__}: its compiled evaluation failed (status {status})"
        )

    def _evaluate(self, configuration: Configuration, dt: float) -> tuple[list, list]:
        """The Python groups' ``(J, v*, w)`` and the Python limits' rows, shapes checked.

        Rows of the wrong shape are refused naming the task or limit: the cost's compiled
        loop indexes without bounds checks.
        """
        nv = configuration.nv
        task_rows = []
        for group in self.groups:
            jacobian, target = group.compute_rows(configuration)
            jacobian, target = np.asarray(jacobian, dtype=float), np.asarray(target, dtype=float)
            weights = np.asarray(group.weights(), dtype=float)  # read once per tick
            rows = jacobian.shape[0] if jacobian.ndim == 2 else -1
            if (
                jacobian.ndim != 2
                or jacobian.shape[1] != nv
                or target.shape != (rows,)
                or weights.shape != (rows,)
            ):
                kinds = ", ".join(type(task).__name__ for task in group.tasks)
                raise InvalidParameter(
                    f"task {kinds}: Jacobian of shape {jacobian.shape}, target {target.shape} "
                    f"and weights {weights.shape}: expected (k, {nv}), (k,) and (k,)"
                )
            task_rows.append((jacobian, target, weights))
        limit_rows = []
        for index, limit in self._python_limits:
            rows = limit.compute_qp_inequalities(configuration, dt)
            if rows is not None:  # contiguous: solvers (DAQP) may read a strided array's buffer
                rows = (
                    np.ascontiguousarray(rows[0], dtype=float),
                    np.ascontiguousarray(rows[1], dtype=float),
                )
            if rows is not None and (
                rows[0].ndim != 2 or rows[0].shape[1] != nv or rows[1].shape != rows[0].shape[:1]
            ):
                raise InvalidParameter(
                    f"limit {limit.name!r}: rows of shape {rows[0].shape} and bounds of shape "
                    f"{rows[1].shape}: expected (m, {nv}) and (m,)"
                )
            limit_rows.append((index, rows))
        return task_rows, limit_rows

    def _bounds(self, configuration: Configuration, dt: float) -> None:
        """Tighten ``lb``, ``ub`` by the Python limits' velocity bounds (shapes checked)."""
        nv = configuration.nv
        for _, limit in self._python_limits:
            bounds = limit.compute_qp_bounds(configuration, dt)
            if bounds is not None:
                lower, upper = (
                    np.asarray(bounds[0], dtype=float),
                    np.asarray(bounds[1], dtype=float),
                )
                try:  # a scalar or (1,) bound applies to every joint, as numpy broadcasts it
                    if lower.shape != (nv,):
                        lower = np.array(np.broadcast_to(lower, (nv,)))
                    if upper.shape != (nv,):
                        upper = np.array(np.broadcast_to(upper, (nv,)))
                except ValueError:
                    raise InvalidParameter(
                        f"limit {limit.name!r}: velocity bounds of shapes {lower.shape} and "
                        f"{upper.shape}: expected ({nv},) each (or a scalar)"
                    ) from None
                if np.isnan(lower).any() or np.isnan(upper).any():
                    raise InvalidParameter(
                        f"limit {limit.name!r}: velocity bounds contain NaN at joints "
                        f"{np.flatnonzero(np.isnan(lower) | np.isnan(upper)).tolist()}: expected "
                        "numbers (or -inf / inf for no bound)"
                    )
                np.maximum(self.lb, lower, out=self.lb)
                np.minimum(self.ub, upper, out=self.ub)

    def slacks(self, x: FloatArray) -> FloatArray:
        """``[x - lb, ub - x, h - G x]``: every bound's and row's slack, in :attr:`names` order.

        ``x``: shape ``(nv,)`` (not modified: :meth:`check_and_clip` works on a copy).
        """
        return self.check_and_clip(np.array(x, dtype=float), -math.inf)[0]

    def check_and_clip(
        self, x: FloatArray, tolerance: float
    ) -> tuple[FloatArray, float, tuple[str, ...]]:
        """:meth:`slacks` of a solution, its largest violation, its active bounds and rows.

        ``x`` (a float array of shape ``(nv,)`` the caller owns) is clipped to ``[lb, ub]``
        after its slacks are taken. Returns ``(slacks, violation, active)``: ``active``
        names the slacks ``<= tolerance`` (in :attr:`names` order); ``violation = inf``
        (nothing active, ``x`` not clipped) if ``x`` is not finite.
        """
        nv = self.c.size
        if not (
            type(x) is np.ndarray
            and x.dtype == np.float64
            and x.shape == (nv,)
            and x.flags.writeable
        ):  # the compiled loop sizes itself on x and writes to it
            raise InvalidParameter(
                f"check_and_clip: x = {type(x).__name__} of shape {np.shape(x)}: expected a "
                f"writeable float64 array of shape ({nv},)"
            )
        out = np.empty(2 * nv + self.h.size)
        violation, count = slacks_and_clip(x, self.lb, self.ub, self.G, self.h, tolerance, out)
        return out, violation, self.active_names(out, count, tolerance)

    def active_names(self, slacks: FloatArray, count: int, tolerance: float) -> tuple[str, ...]:
        """The names of the ``count`` slacks ``<= tolerance`` (:func:`slacks_and_clip`'s)."""
        if not count:
            return ()
        names = self.names
        return tuple(names[i] for i in np.flatnonzero(slacks <= tolerance))

    def relaxed(self, slack_weight: float) -> tuple[FloatArray, ...]:
        r"""``(P, c, G, h, lb, ub)`` of the slack-relaxed problem (:mod:`~dualnav.kinematics.qp`).

        The variable is ``[\dot q; s]`` with one slack ``s >= 0`` per soft row.
        """
        nv = self.c.size
        soft = np.flatnonzero(~self.hard_rows)
        m = soft.size
        P = np.zeros((nv + m, nv + m))
        P[:nv, :nv] = self.P
        P[nv:, nv:] = slack_weight * np.eye(m)
        G = np.zeros((self.h.size, nv + m))
        G[:, :nv] = self.G
        G[soft, nv + np.arange(m)] = -1.0
        lb = np.concatenate([self.lb, np.zeros(m)])
        ub = np.concatenate([self.ub, np.full(m, np.inf)])
        return P, np.concatenate([self.c, np.zeros(m)]), G, self.h.copy(), lb, ub
