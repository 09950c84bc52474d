r"""The RVF and the factors of :math:`G_i`, compiled: the obstacle function of the §C hot path.

:class:`~dualnav.navigation.rvf.RelationVerification` keeps the structure and the names; the
arithmetic is here, compiled with numba as :mod:`~dualnav.navigation.dynamic_kernel` is (no
``fastmath``, the operations in the order written, the same bits): the pair factors
:math:`\beta_{ij}`, the relation factors :math:`g_R` of the RVF and their gradients (§C.2),
and :math:`G_i` with its gradient from its factors, :math:`\ln G_i` summed by
:func:`~dualnav.navigation.kernel_math.exact_sum` (``math.fsum``'s algorithm).
:mod:`~dualnav.navigation.dynamic_kernel` builds :math:`\phi_i` and law (6) on them; both read
the relation structure and the work space laid out by
:mod:`~dualnav.navigation.dynamic_layout` and report with its statuses (here ``OK`` and
``COLLISION``: a pair factor :math:`\beta_{ij}\le 0`, its index and value).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.navigation.dynamic_layout import (
    _B,
    _BETA,
    _BETA_X,
    _BETA_Y,
    _BX,
    _BY,
    _FAC,
    _FAC_X,
    _FAC_Y,
    _INV_H,
    _LAM,
    _LOG_B,
    _LOG_FAC,
    _LX,
    _LY,
    _N_OTHERS,
    _N_RELATIONS,
    _PARTIALS,
    _RELATIONS,
    _ROWS,
    COLLISION,
    OK,
)
from dualnav.navigation.kernel_math import exact_sum

__all__ = ["relation_factors", "rvf_value"]


@njit(cache=True)
def _relations(rel: np.ndarray, start: int, work: np.ndarray) -> int:
    r"""The relation factors :math:`g_R`, their logs and gradients from the pair factors (§C.2).

    .. math::

        g_R = b_R + \frac{\lambda b_R}{b_R + C},\quad C = B_{R^C}^{1/h}
            = e^{\frac1h\sum_{R'\in R^C}\ln b_{R'}},\quad
        \ln g_R = \ln b_R + \operatorname{log1p}\Big(\frac{\lambda}{b_R + C}\Big),

        \nabla g_R = \Big[1+\frac{\lambda C}{(b_R+C)^2}\Big]\nabla b_R
            - \frac{\lambda b_R C}{h(b_R+C)^2}\sum_{R'\in R^C}\nabla\ln b_{R'}.

    Args:
        rel: holds the relation structure
            (:func:`~dualnav.navigation.dynamic_layout.relation_data`) at ``start``.
        start: index of :math:`\lambda` in ``rel``.
        work: the work space: reads the pair factors and their gradients (rows 0-2), writes
            :math:`g_R`, :math:`\ln g_R`, :math:`\nabla g_R` from column 2 of rows 9-12.

    Returns:
        The number of relations.
    """
    lam, inv_h = rel[start + _LAM], rel[start + _INV_H]
    n_rel = int(rel[start + _N_RELATIONS])
    n_others = int(rel[start + _N_OTHERS])
    table = start + _RELATIONS
    for r in range(n_rel):
        mask = int(rel[table + 3 * r])
        s = sx = sy = 0.0
        for m in range(n_others):
            if mask >> m & 1:
                s += work[_BETA, m]
                sx += work[_BETA_X, m]
                sy += work[_BETA_Y, m]
        work[_B, r], work[_BX, r], work[_BY, r] = s, sx, sy
        work[_LOG_B, r] = math.log(s)
        work[_LX, r] = sx / s  # grad ln b_R: safe, b_R >= min beta > 0 in free space
        work[_LY, r] = sy / s
    for r in range(n_rel):
        first = int(rel[table + 3 * r + 1])
        last = first + int(rel[table + 3 * r + 2])
        log_c = cx = cy = 0.0
        for q in range(first, last):  # B_{R^C} and its log-gradient, as sums of logs
            if q != r:
                log_c += work[_LOG_B, q]
                cx += work[_LX, q]
                cy += work[_LY, q]
        c = math.exp(inv_h * log_c)
        br = work[_B, r]
        d = br + c
        ratio = lam / d
        work[_FAC, r + 2] = br + br * ratio
        work[_LOG_FAC, r + 2] = work[_LOG_B, r] + math.log1p(ratio)
        slope = 1.0 + ratio * c / d
        coupling = ratio * br * c * inv_h / d
        work[_FAC_X, r + 2] = slope * work[_BX, r] - coupling * cx
        work[_FAC_Y, r + 2] = slope * work[_BY, r] - coupling * cy
    return n_rel


@njit(cache=True)
def _pairs(i: int, pos: np.ndarray, contact: np.ndarray, start: int, work: np.ndarray) -> tuple:
    r"""The pair factors :math:`\beta_{ij}=\|q_i-q_j\|^2-(r_i+r_j)^2` and gradients (§C.2).

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        contact: holds :math:`(r_i+r_j)^2` for the others (index order) from ``start``.
        start: index of the first of them.
        work: the work space: the factors and their gradients :math:`2(q_i-q_j)` to rows 0-2.

    Returns:
        ``(status, m, value)``: ``OK``, or ``COLLISION`` for the ``m``-th other agent, whose
        factor ``value`` is not ``> 0``.
    """
    xi, yi = pos[i, 0], pos[i, 1]
    m = 0
    for j in range(pos.shape[0]):
        if j == i:
            continue
        dx, dy = xi - pos[j, 0], yi - pos[j, 1]
        value = dx * dx + dy * dy - contact[start + m]
        if not value > 0.0:
            return COLLISION, m, value
        work[_BETA, m] = value
        work[_BETA_X, m] = 2.0 * dx
        work[_BETA_Y, m] = 2.0 * dy
        m += 1
    return OK, -1, 0.0


@njit(cache=True)
def _log_gradient(work: np.ndarray, row: int, count: int) -> float:
    r""":math:`\sum_R \partial g_R / g_R` of the ``count`` factors of :math:`G_i`, in order."""
    total = 0.0
    for r in range(2, count + 2):
        total += work[row, r] / work[_FAC, r]
    return total


@njit(cache=True)
def _value_of(work: np.ndarray, count: int, grad: np.ndarray) -> float:
    r""":math:`G=e^{\sum\ln g_R}` and :math:`\nabla G = G\sum_R\nabla g_R/g_R` to ``grad``."""
    big_g = math.exp(exact_sum(work[_LOG_FAC, 2:], count, work[_PARTIALS]))
    gx = _log_gradient(work, _FAC_X, count)
    gy = _log_gradient(work, _FAC_Y, count)
    grad[0], grad[1] = big_g * gx, big_g * gy
    return big_g


@njit(cache=True)
def relation_factors(rel: np.ndarray, work: np.ndarray) -> int:
    r"""The RVF's :math:`g_R`, logs and gradients from the pair factors in ``work`` (§C.2).

    Args:
        rel: the relation structure (:func:`~dualnav.navigation.dynamic_layout.relation_data`).
        work: the work space (:func:`~dualnav.navigation.dynamic_layout.work_space`):
            :math:`\beta_{ij}`, :math:`\partial_x`, :math:`\partial_y` in rows 0-2; the
            results from column 2 of rows 9-12.

    Returns:
        The number of relations.
    """
    return _relations(rel, 0, work)


@njit(cache=True)
def rvf_value(
    agent: int, pos: np.ndarray, contact: np.ndarray, rel: np.ndarray, grad: np.ndarray
) -> tuple:
    r""":math:`G_i` and :math:`\nabla_{q_i}G_i` of the RVF (§C.2), from the positions.

    Args:
        agent: the agent ``i``.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        contact: :math:`(r_i+r_j)^2` for the other agents, in index order.
        rel: the relation structure (:func:`~dualnav.navigation.dynamic_layout.relation_data`).
        grad: output, :math:`\nabla_{q_i}G_i`, shape ``(2,)``.

    Returns:
        ``(status, m, value, G)``: ``OK`` or ``COLLISION`` (as :func:`_pairs`).
    """
    n_others = int(rel[_N_OTHERS])
    work = np.empty((_ROWS, max(n_others, int(rel[_N_RELATIONS])) + 2))
    status, m, value = _pairs(agent, pos, contact, 0, work)
    if status != OK:
        return status, m, value, 0.0
    return OK, -1, 0.0, _value_of(work, _relations(rel, 0, work), grad)
