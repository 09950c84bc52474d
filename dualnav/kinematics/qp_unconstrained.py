r"""The QP's unconstrained minimizer, when it is feasible: the solution without a solver.

For the strictly convex QP of :mod:`~dualnav.kinematics.qp`,

.. math::  \min_x\ \tfrac12 x^T P x + c^T x \quad\text{s.t.}\quad lb \le x \le ub,\quad
    G x \le h \qquad (P \succ 0),

the unconstrained minimizer :math:`x^* = -P^{-1} c` is the solution whenever it satisfies
every bound and row: it then meets the KKT conditions with zero multipliers, and the
solution of a strictly convex QP is unique. A dual active-set solver such as DAQP finds it
in its first iteration, but only after its set-up has factored :math:`P` and transformed
every bound and row (:math:`G R^{-1}`), which is most of its time on dualnav's ticks,
where the joint limits and the fingertip rows are usually inactive (the arms and fingers
inside their sets; ``benchmarks/tick.py``). :func:`unconstrained_minimizer` computes
:math:`x^*` by a Cholesky factorization :math:`P = U^T U` and two triangular solves, then
checks it against every bound and row, in one compiled pass; the backend calls the solver
only when it returns ``False``.

:math:`P = \mu I + \sum_t J_t^T W_t J_t` is sparse: a hand's rows move its arm's joints, a
fingertip's rows its finger's joints, the posture row one joint. The factorization works
on each row's envelope (from the diagonal to the row's last nonzero, which the
elimination only extends to the last nonzero of the rows it subtracts), so its cost is
that of the arm and finger blocks, not :math:`n^3/6`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["SINGULAR_PIVOT", "unconstrained_minimizer"]

#: A Cholesky pivot below this fraction of its diagonal entry of P counts as singular:
#: the minimizer is then left to the solver.
SINGULAR_PIVOT = 1e-10


@njit(
    "b1(f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], i8[::1], f8[::1])",
    cache=True,
)
def unconstrained_minimizer(
    P: FloatArray,
    c: FloatArray,
    G: FloatArray,
    h: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    U: FloatArray,
    last: NDArray[np.int64],
    x: FloatArray,
) -> bool:
    r"""``x = -P^{-1} c`` into ``x``; ``True`` iff it is finite and satisfies every constraint.

    Args:
        P: the cost matrix, symmetric (only its upper triangle is read: the QP's
            :class:`~dualnav.kinematics.IKProblem` builds it exactly symmetric), ``(n, n)``.
        c: the cost vector, ``(n,)``.
        G: the rows, ``(m, n)``.
        h: their bounds, ``(m,)``.
        lb: lower bounds, ``(n,)`` (``-inf`` for none).
        ub: upper bounds, ``(n,)`` (``inf`` for none).
        U: scratch, ``(n, n)``: the upper Cholesky factor ``P = U^T U`` on its envelope.
        last: scratch, ``(n,)``: each row of ``U``'s last column in its envelope.
        x: output, ``(n,)``.

    Compiled for C-contiguous float64 arrays (and int64 ``last``) only: other types raise
    ``TypeError`` instead of compiling another version.

    Returns:
        ``False`` (``x`` then meaningless) if ``P`` is not numerically positive definite
        (a pivot ``<= 0``, below :data:`SINGULAR_PIVOT` times its diagonal entry, or NaN),
        if ``x`` is not finite, or if it violates a bound or a row (``lb <= x <= ub`` and
        ``G x <= h`` are required exactly; a NaN anywhere fails them).
    """
    n = c.shape[0]
    for i in range(n):
        end = i
        for j in range(i, n):
            value = P[i, j]
            U[i, j] = value
            if value != 0.0:
                end = j
        last[i] = end
    for k in range(n):  # right-looking: row k scaled, then subtracted from the rows below
        pivot = U[k, k]
        # a pivot lost to cancellation (P numerically singular: no damping, no posture)
        # would add an arbitrary null-space motion that the bounds need not stop
        if not (pivot > 0.0 and pivot > SINGULAR_PIVOT * P[k, k]):
            return False
        d = math.sqrt(pivot)
        U[k, k] = d
        end = last[k]
        for j in range(k + 1, end + 1):
            U[k, j] /= d
        for i in range(k + 1, end + 1):
            f = U[k, i]
            if f != 0.0:
                for j in range(i, end + 1):
                    U[i, j] -= f * U[k, j]
                if end > last[i]:
                    last[i] = end
    for i in range(n):  # U^T y = -c
        x[i] = -c[i]
    for k in range(n):
        x[k] /= U[k, k]
        xk = x[k]
        for i in range(k + 1, last[k] + 1):
            x[i] -= U[k, i] * xk
    for i in range(n - 1, -1, -1):  # U x = y
        t = x[i]
        for j in range(i + 1, last[i] + 1):
            t -= U[i, j] * x[j]
        x[i] = t / U[i, i]
    for j in range(n):
        if not (math.isfinite(x[j]) and lb[j] <= x[j] <= ub[j]):
            return False
    for i in range(h.shape[0]):
        row = 0.0
        for j in range(n):
            row += G[i, j] * x[j]
        if not row <= h[i]:
            return False
    return True
