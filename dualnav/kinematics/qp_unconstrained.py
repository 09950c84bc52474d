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
checks it against every bound and row, in one compiled pass. :func:`bounded_minimizer`,
what the ``daqp`` backend and the tick's one call try before the solver, goes on from
:math:`x^*` by holding the bounds it violates (a primal active-set step on bounds only);
the solver is called only when it returns ``False``.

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

__all__ = ["MAX_FIXED_BOUNDS", "SINGULAR_PIVOT", "bounded_minimizer", "unconstrained_minimizer"]

#: A Cholesky pivot below this fraction of its diagonal entry of P counts as singular:
#: the minimizer is then left to the solver.
SINGULAR_PIVOT = 1e-10


@njit(cache=True)
def _factor(P: FloatArray, U: FloatArray, last: NDArray[np.int64]) -> bool:
    """``P = U^T U`` on each row's envelope, into ``U``, ``last``; ``False`` if not SPD."""
    n = P.shape[0]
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
    return True


@njit(cache=True)
def _solve(U: FloatArray, last: NDArray[np.int64], b: FloatArray, sign: float, x: FloatArray):
    """``x = P^{-1} (sign b)`` from the factor of :func:`_factor` (two triangular solves)."""
    n = b.shape[0]
    for i in range(n):  # U^T y = sign b
        x[i] = sign * b[i]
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


@njit(cache=True)
def _feasible(G: FloatArray, h: FloatArray, lb: FloatArray, ub: FloatArray, x: FloatArray):
    """``x`` finite and inside every bound and row, exactly (a NaN anywhere fails)."""
    n = x.shape[0]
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
    if not _factor(P, U, last):
        return False
    _solve(U, last, c, -1.0, x)
    return _feasible(G, h, lb, ub, x)


#: At most this many bounds are fixed by :func:`bounded_minimizer` before it gives up.
MAX_FIXED_BOUNDS = 8


@njit(
    "b1(f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[:, ::1], i8[::1], f8[::1])",
    cache=True,
)
def bounded_minimizer(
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
    r"""The QP's solution into ``x`` when it is the minimizer with some bounds held; ``True``.

    Starting from :math:`x_0 = -P^{-1} c`, each bound that ``x`` violates is held at its
    value (a primal active-set step on bounds only): with the held bounds :math:`s_a x_{j_a}
    \le s_a b_a` (``s = +1`` upper, ``-1`` lower) and :math:`z_a = P^{-1} e_{j_a}`, the
    multipliers solve :math:`M \nu = s \circ (x_{0,B} - b)`,
    :math:`M_{ab} = s_a s_b (z_b)_{j_a}` (a principal block of :math:`P^{-1}`, positive
    definite) and :math:`x = x_0 - \sum_b \nu_b s_b z_b`; bounds then violated are added
    and the step repeated. ``x`` is returned when every multiplier is :math:`\ge 0` and
    ``x`` satisfies every bound and row exactly: the KKT conditions of the strictly convex
    QP (the rows inactive, zero multipliers), so ``x`` is its unique solution. Otherwise
    (``False``): a multiplier < 0 (a held bound that should be released), a row violated,
    more than :data:`MAX_FIXED_BOUNDS` bounds, ``P`` not numerically positive definite, or
    anything not finite; the backend then calls the solver.

    On alex's closed loops the minimizer violates one joint's velocity bound on about 40 %
    of the ticks and no row: this step makes those ticks as cheap as the others.

    Args:
        P: the cost matrix, symmetric (upper triangle read), ``(n, n)``.
        c: the cost vector, ``(n,)``.
        G: the rows, ``(m, n)``.
        h: their bounds, ``(m,)``.
        lb: lower bounds, ``(n,)`` (``-inf`` for none).
        ub: upper bounds, ``(n,)`` (``inf`` for none).
        U: scratch, ``(n, n)`` (the factor of :func:`unconstrained_minimizer`).
        last: scratch, ``(n,)``.
        x: output, ``(n,)``.
    """
    if not _factor(P, U, last):
        return False
    n = c.shape[0]
    _solve(U, last, c, -1.0, x)
    for j in range(n):
        if not math.isfinite(x[j]):
            return False
    x0 = x.copy()
    held = np.empty(MAX_FIXED_BOUNDS, dtype=np.int64)
    side = np.empty(MAX_FIXED_BOUNDS)
    bound = np.empty(MAX_FIXED_BOUNDS)
    z = np.empty((MAX_FIXED_BOUNDS, n))
    unit = np.zeros(n)
    count = 0
    for _ in range(MAX_FIXED_BOUNDS + 1):
        added = 0
        for j in range(n):
            upper = x[j] > ub[j]
            if not (upper or x[j] < lb[j]):
                continue
            if count == MAX_FIXED_BOUNDS:
                return False
            held[count], side[count] = j, 1.0 if upper else -1.0
            bound[count] = ub[j] if upper else lb[j]
            unit[j] = 1.0
            _solve(U, last, unit, 1.0, z[count])
            unit[j] = 0.0
            count += 1
            added += 1
        if added == 0:
            break
        # M nu = s (x0_B - b) by Cholesky (M: a principal block of P^-1, scaled by signs)
        M = np.empty((count, count))
        nu = np.empty(count)
        for a in range(count):
            for b in range(count):
                M[a, b] = side[a] * side[b] * z[b, held[a]]
            nu[a] = side[a] * (x0[held[a]] - bound[a])
        for k in range(count):
            pivot = M[k, k]
            for m in range(k):
                pivot -= M[k, m] * M[k, m]
            if not pivot > 0.0:
                return False
            M[k, k] = math.sqrt(pivot)
            for i in range(k + 1, count):
                t = M[i, k]
                for m in range(k):
                    t -= M[i, m] * M[k, m]
                M[i, k] = t / M[k, k]
        for k in range(count):  # L y = rhs, then L^T nu = y
            t = nu[k]
            for m in range(k):
                t -= M[k, m] * nu[m]
            nu[k] = t / M[k, k]
        for k in range(count - 1, -1, -1):
            t = nu[k]
            for m in range(k + 1, count):
                t -= M[m, k] * nu[m]
            nu[k] = t / M[k, k]
        for a in range(count):
            if not nu[a] >= 0.0:  # this bound would pull, not push: the solver's case
                return False
        for j in range(n):
            x[j] = x0[j]
        for a in range(count):
            scale = nu[a] * side[a]
            for j in range(n):
                x[j] -= scale * z[a, j]
        for a in range(count):
            x[held[a]] = bound[a]  # on the bound exactly (the solve leaves round-off)
    else:
        return False
    return _feasible(G, h, lb, ub, x)
