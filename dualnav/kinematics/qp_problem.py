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

FloatArray = NDArray[np.float64]
_STRUCTURES = itertools.count()


def _consecutive(tasks: tuple[Task, ...]) -> list[tuple[tuple[Any, Task], list[Task]]]:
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


def _is_finite(value: Any) -> bool:
    """``math.isfinite`` for Python numbers (a tenth of numpy's cost), numpy's for the rest."""
    return math.isfinite(value) if isinstance(value, (int, float)) else bool(np.isfinite(value))


@njit(cache=True)
def add_weighted_gram(
    A: FloatArray,
    w: FloatArray,
    b: FloatArray,
    P: FloatArray,
    c: FloatArray,
    columns: NDArray[np.int64],
) -> None:
    r"""``P += A^T W A`` and ``c -= A^T W b`` in place, ``W = diag(w)``, row by row.

    Each row contributes only on its nonzero columns (a fingertip's Jacobian row is
    nonzero on its finger's joints, a posture row on one joint), so the cost is the sum of
    the squared row supports, not ``rows * nv^2``. The upper triangle is accumulated and
    mirrored: ``P`` is exactly symmetric.

    Args:
        A: the task Jacobian rows, ``(m, nv)``.
        w: the row weights, ``(m,)``.
        b: the target rates, ``(m,)``.
        P: ``(nv, nv)``, updated.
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
    for i in range(n):
        for j in range(i + 1, n):
            P[j, i] = P[i, j]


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
            (``-inf`` / ``inf`` where no limit bounds a joint). Overwritten or replaced by
            every :meth:`assemble`: copy them to keep values.
        names: a name per bound (``nv`` lower, ``nv`` upper), then per row.
        hard_rows: ``(m,)``, rows kept exactly in the slack-relaxed problem.
        structure: a number that changes whenever the dimensions do.
    """

    def __init__(self, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        self.tasks = tuple(tasks)
        self.limits = tuple(limits)
        self.groups: tuple[TaskGroup, ...] = tuple(
            type(first).make_group(list(group)) for (_, first), group in _consecutive(self.tasks)
        )
        self.structure = -1
        self._task_sizes: tuple[int, ...] = ()
        self._row_sizes: tuple[int, ...] = ()
        self._damping: tuple[float, FloatArray] = (np.nan, np.zeros(0))

    def _layout(self, configuration: Configuration, task_rows: list, limit_rows: list) -> None:
        """Allocate the arrays for these row counts and name the bounds and rows."""
        nv = configuration.nv
        self._task_sizes = tuple(rows[0].shape[0] for rows in task_rows)
        self._row_sizes = tuple(0 if rows is None else rows[1].size for rows in limit_rows)
        self.G = np.zeros((sum(self._row_sizes), nv))
        self.h = np.zeros(self.G.shape[0])
        self.P = np.zeros((nv, nv))
        self.c = np.zeros(nv)
        self._columns = np.zeros(nv, dtype=np.int64)  # add_weighted_gram's scratch
        velocity_names = configuration.velocity_names()
        names = [f"velocity bound: {name} lower" for name in velocity_names]
        names += [f"velocity bound: {name} upper" for name in velocity_names]
        hard: list[bool] = []
        for limit, size in zip(self.limits, self._row_sizes, strict=True):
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

        Args:
            configuration: the current configuration (updated).
            dt: control step [s] (enters the position bounds and the barrier rows).
            damping: ``\mu``, Tikhonov regularization of ``\dot q``.

        Raises:
            InvalidParameter: bad ``dt`` or ``damping``.
        """
        if not (_is_finite(dt) and dt > 0.0):
            raise InvalidParameter(f"dt = {dt!r}: expected a finite step > 0 [s]")
        if not (_is_finite(damping) and damping >= 0.0):
            raise InvalidParameter(f"damping = {damping!r}: expected a finite value >= 0")
        task_rows, limit_rows = self._evaluate(configuration, dt)
        if (
            tuple(jacobian.shape[0] for jacobian, _, _ in task_rows) != self._task_sizes
            or tuple(0 if r is None else r[1].size for r in limit_rows) != self._row_sizes
        ):
            self._layout(configuration, task_rows, limit_rows)
        # P = mu I + sum_t J_t^T W_t J_t, c = -sum_t J_t^T W_t v*_t, group by group in place
        np.copyto(self.P, self._damping_matrix(configuration.nv, damping))
        self.c.fill(0.0)
        for jacobian, target, weights in task_rows:
            add_weighted_gram(jacobian, weights, target, self.P, self.c, self._columns)
        blocks = [rows for rows in limit_rows if rows is not None and rows[1].size]
        if len(blocks) == 1:
            self.G, self.h = blocks[0]
        elif blocks:
            self.G = np.concatenate([rows[0] for rows in blocks])
            self.h = np.concatenate([rows[1] for rows in blocks])
        self.lb, self.ub = self._bounds(configuration, dt)

    def _evaluate(self, configuration: Configuration, dt: float) -> tuple[list, list]:
        """Every group's ``(J, v*, w)`` and every limit's rows, their shapes checked.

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
        for limit in self.limits:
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
            limit_rows.append(rows)
        return task_rows, limit_rows

    def _damping_matrix(self, nv: int, damping: float) -> FloatArray:
        if self._damping[0] != damping or self._damping[1].shape != (nv, nv):
            self._damping = (damping, damping * np.eye(nv))
        return self._damping[1]

    def _bounds(self, configuration: Configuration, dt: float) -> tuple[FloatArray, FloatArray]:
        """The tightest of every limit's velocity bounds (shapes checked: compiled readers)."""
        nv = configuration.nv
        lb = ub = None
        for limit in self.limits:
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
                lb = lower if lb is None else np.maximum(lb, lower)
                ub = upper if ub is None else np.minimum(ub, upper)
        if lb is None or ub is None:
            infinite = np.full(configuration.nv, np.inf)
            return -infinite, infinite
        return lb, ub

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
        if not count:
            return out, violation, ()
        names = self.names
        return out, violation, tuple(names[i] for i in np.flatnonzero(out <= tolerance))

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
