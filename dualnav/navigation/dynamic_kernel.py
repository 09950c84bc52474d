r"""Law (6)'s navigation functions and the RVF, compiled: the one implementation of the §C hot path.

:class:`~dualnav.navigation.dynamic.DynamicNavigation` and
:class:`~dualnav.navigation.rvf.RelationVerification` keep the checks, the names and the
messages; the arithmetic is here, compiled with numba (``nopython``, no ``fastmath``: the
operations are evaluated in the order written, the order of the former Python code, so the
results are the same bit for bit): the pair factors :math:`\beta_{ij}`, the relation
factors :math:`g_R` of the RVF and their gradients (§C.2), :math:`\phi_i` by the §0
log-domain formula with the cooperation term :math:`f_i(G_i)` (eq. 1, §C.2) and law (6)
(§C.3).

A violated factor or a non-finite state is not raised here (the compiled code has no
message to build): the functions return a status (``POSITION``, ``STATE``, ``WORKSPACE``,
``COLLISION``), the agent or the pair's index and the offending value, and the Python side
raises. :math:`\ln G_i` and :math:`\ln B` are summed by
:func:`~dualnav.navigation.kernel_math.exact_sum` (``math.fsum``'s algorithm), and a square
that Python wrote ``d ** 2`` is libm's ``pow(d, 2.0)`` (what CPython's ``**`` calls; it
differs from ``d * d`` by an ulp in about 1.5 % of cases), its exponent read from the data
at run time so that LLVM cannot fold it into ``d * d``.

The law's data is one flat float array (:func:`law_data`): a header (``N``, ``k``, ``X``,
``Y``, :math:`\ln X`, :math:`\varepsilon_{nh}`, :math:`R_w^2`, ``M``, ``g``, :math:`K_v`,
:math:`K_\theta`, R0 as 0/1, the RVF as 0/1, the exponent 2), one block of ``4 + N`` numbers
per agent (its goal :math:`x_d, y_d, \theta_d, \cos\theta_d, \sin\theta_d`, then
:math:`(r_i+r_j)^2` for the others in index order), then the relation structure
(:func:`relation_data`), the same for every agent. The relation structure alone is
:class:`~dualnav.navigation.rvf.RelationVerification`'s data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from dualnav.navigation.kernel_math import exact_sum, wrap_angle

__all__ = [
    "COLLISION",
    "FACTOR_ROW",
    "OK",
    "PAIR_ROW",
    "POSITION",
    "STATE",
    "WORKSPACE",
    "control",
    "evaluate",
    "factors",
    "law_data",
    "obstacle_value",
    "relation_data",
    "relation_factors",
    "rvf_value",
    "theta_nh",
    "work_space",
]

#: Statuses: evaluated; a position is not finite; ``theta``, ``v`` or the rate is not
#: finite; :math:`\beta_{0i}\le 0`; a pair factor :math:`\beta_{ij}\le 0` (or NaN).
OK, POSITION, STATE, WORKSPACE, COLLISION = 0, 1, 2, 3, 4

# header of the law's data
_N, _K, _X, _Y, _LOG_X, _EPS, _RW2, _M, _G, _KV, _KTHETA, _R0, _RVF, _TWO = range(14)
_HEADER = 14
# offsets in an agent's block: the goal and its direction (5), then the others' (r_i + r_j)^2
_GOAL, _PAIRS = 0, 5
# the relation structure: lambda, 1/h, |J|, the number of relations, then per relation its
# members as a bit mask over J, the first relation of its level and the level's size
_LAM, _INV_H, _N_OTHERS, _N_RELATIONS, _RELATIONS = range(5)
# rows of the work space (work_space): the pair factors and their gradients; b_R, its
# gradient, ln b_R and grad ln b_R; from column 2 on, the factors of B (beta_0i and H_nh,i
# in columns 0 and 1, then g_R or beta_ij), their logs and gradients; fsum's partials
_BETA, _BETA_X, _BETA_Y = 0, 1, 2
_B, _BX, _BY, _LOG_B, _LX, _LY = 3, 4, 5, 6, 7, 8
_FAC, _LOG_FAC, _FAC_X, _FAC_Y, _PARTIALS = 9, 10, 11, 12, 13
_ROWS = 14
#: Rows of the work space (:func:`work_space`): the first of the pair factors and their
#: gradients (the input of :func:`relation_factors`), the first of the factors of :math:`G_i`,
#: their logs and gradients (its output, from column 2).
PAIR_ROW, FACTOR_ROW = _BETA, _FAC


def relation_data(
    lam: float, inv_h: float, n_others: int, members: Sequence[Sequence[int]]
) -> np.ndarray:
    r"""The relation structure of the RVF in the layout the kernels read (module docstring).

    Args:
        lam: RVF :math:`\lambda`.
        inv_h: :math:`1/h`.
        n_others: :math:`|J|`, the number of other agents.
        members: per relation, the positions of its members in ``J`` (increasing), the
            relations grouped by level in increasing level; the same-level relations other
            than ``R`` are its complements :math:`R^C` (§C.2).
    """
    n_rel = len(members)
    data = np.zeros(_RELATIONS + 3 * n_rel)
    data[_LAM], data[_INV_H], data[_N_OTHERS], data[_N_RELATIONS] = lam, inv_h, n_others, n_rel
    levels = [len(rel) for rel in members]
    for r, rel in enumerate(members):
        base = _RELATIONS + 3 * r
        data[base] = sum(1 << m for m in rel)
        data[base + 1] = levels.index(levels[r])
        data[base + 2] = levels.count(levels[r])
    return data


def law_data(
    scalars: tuple[float, ...],
    goals: list[tuple[float, float, float, float, float]],
    contact: list[list[float]],
    relations: np.ndarray,
) -> np.ndarray:
    r"""The law's data in the layout the kernels read (module docstring).

    Writeable, though the kernels only read it: numba's dispatcher types a read-only array
    on its slow path.

    Args:
        scalars: ``(k, X, Y, ln X, eps_nh, R_w^2, M, g, Kv, Ktheta, R0, rvf)``, the last two
            as 0/1.
        goals: per agent :math:`(x_d, y_d, \theta_d, \cos\theta_d, \sin\theta_d)`.
        contact: per agent :math:`(r_i+r_j)^2` for the other agents, in index order.
        relations: the relation structure (:func:`relation_data`).
    """
    n = len(goals)
    width = _PAIRS + n - 1
    data = np.zeros(_HEADER + n * width + relations.shape[0])
    data[_N] = n
    data[_K:_TWO] = scalars
    data[_TWO] = 2.0
    for i in range(n):
        base = _HEADER + i * width
        data[base + _GOAL : base + _PAIRS] = goals[i]
        data[base + _PAIRS : base + width] = contact[i]
    data[_HEADER + n * width :] = relations
    return data


def work_space(n_others: int, n_relations: int) -> np.ndarray:
    """Scratch space of the kernels for ``|J|`` other agents and that many relations."""
    return np.empty((_ROWS, max(n_others, n_relations) + 2))


@njit(cache=True)
def _block(law: np.ndarray, i: int) -> int:
    """Index of agent ``i``'s block in the law's data."""
    n = int(law[_N])
    return _HEADER + i * (_PAIRS + n - 1)


@njit(cache=True)
def _bad_position(pos: np.ndarray) -> int:
    """The first agent whose position is not finite, or -1."""
    for a in range(pos.shape[0]):
        if not (math.isfinite(pos[a, 0]) and math.isfinite(pos[a, 1])):
            return a
    return -1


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
        rel: holds the relation structure (:func:`relation_data`) at ``start``.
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
def _obstacle_terms(i: int, pos: np.ndarray, law: np.ndarray, work: np.ndarray) -> tuple:
    r"""The factors of :math:`G_i` (:math:`g_R` or :math:`\beta_{ij}`), logs and gradients.

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).
        work: the work space: the factors from column 2 of rows 9-12 (:func:`_relations`).

    Returns:
        ``(status, m, value, count)``: as :func:`_pairs`, and the number of factors.
    """
    n = int(law[_N])
    status, m, value = _pairs(i, pos, law, _block(law, i) + _PAIRS, work)
    if status != OK:
        return status, m, value, 0
    if law[_RVF] != 0.0:
        return OK, -1, 0.0, _relations(law, _block(law, n), work)
    for m in range(n - 1):
        b = work[_BETA, m]
        work[_FAC, m + 2] = b
        work[_LOG_FAC, m + 2] = math.log(b)
        work[_FAC_X, m + 2] = work[_BETA_X, m]
        work[_FAC_Y, m + 2] = work[_BETA_Y, m]
    return OK, -1, 0.0, n - 1


@njit(cache=True)
def _log_gradient(work: np.ndarray, row: int, count: int) -> float:
    r""":math:`\sum_R \partial g_R / g_R` of the ``count`` factors of :math:`G_i`, in order."""
    total = 0.0
    for r in range(2, count + 2):
        total += work[row, r] / work[_FAC, r]
    return total


@njit(cache=True)
def _phi(i: int, pos: np.ndarray, law: np.ndarray, work: np.ndarray) -> tuple:
    r""":math:`\phi_i` and :math:`\nabla_{q_i}\phi_i` by the §0 log-domain formula (eq. 1, §C.2).

    .. math::

        N = \gamma_{di} + f_i(G_i),\quad B = \beta_{0i}H_{nh,i}\prod_R g_R,\quad
        L = \operatorname{logaddexp}(k\ln N, \ln B),\quad c = e^{-L/k},

        \nabla\phi_i = c\Big[e^{\ln B - L}\nabla N - \frac{N}{k}
            \sum_m e^{\ln B - \ln b_m - L}\nabla b_m\Big],\quad
        \nabla N = 2(q_i - q_{di}) + f'(G_i)G_i\nabla\ln G_i;

    :math:`\phi_i = e^{(k\ln N - L)/k}` where :math:`N^k \ge B`, else :math:`Nc`; at
    :math:`N = 0`, :math:`\phi_i = 0` and :math:`\nabla\phi_i = B^{-1/k}\nabla N`.

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).
        work: the work space (:func:`work_space`).

    Returns:
        ``(status, m, value, phi, phi_x, phi_y, ln B)``: ``status`` ``OK``, ``WORKSPACE``
        (:math:`\beta_{0i}` = ``value``) or ``COLLISION`` (as :func:`_pairs`).
    """
    k, big_x, big_y = law[_K], law[_X], law[_Y]
    goal = _block(law, i) + _GOAL
    xi, yi = pos[i, 0], pos[i, 1]
    xd, yd, cd, sd = law[goal], law[goal + 1], law[goal + 3], law[goal + 4]
    beta0 = law[_RW2] - xi * xi - yi * yi
    if not beta0 > 0.0:
        return WORKSPACE, -1, beta0, 0.0, 0.0, 0.0, 0.0
    status, m, value, count = _obstacle_terms(i, pos, law, work)
    if status != OK:
        return status, m, value, 0.0, 0.0, 0.0, 0.0
    ex, ey = xi - xd, yi - yd
    eta = ex * cd + ey * sd
    big_h = law[_EPS] + eta * eta
    nx, ny = 2.0 * ex, 2.0 * ey
    log_gi = exact_sum(work[_LOG_FAC, 2:], count, work[_PARTIALS])
    if log_gi <= law[_LOG_X]:  # f active: N gains f(G), grad N gains f'(G) G grad ln G
        t = math.exp(log_gi) / big_x
        f = big_y * (1.0 + t * t * (2.0 * t - 3.0))
        fg = 6.0 * big_y * t * t * (t - 1.0)  # f'(G) * G
        nx += fg * _log_gradient(work, _FAC_X, count)
        ny += fg * _log_gradient(work, _FAC_Y, count)
    else:
        f = 0.0
    big_n = ex * ex + ey * ey + f
    total = count + 2
    work[_LOG_FAC, 0], work[_LOG_FAC, 1] = math.log(beta0), math.log(big_h)
    work[_FAC_X, 0], work[_FAC_X, 1] = -2.0 * xi, 2.0 * eta * cd
    work[_FAC_Y, 0], work[_FAC_Y, 1] = -2.0 * yi, 2.0 * eta * sd
    log_b = exact_sum(work[_LOG_FAC], total, work[_PARTIALS])
    if big_n <= 0.0:
        scale = math.exp(-log_b / k)
        return OK, -1, 0.0, 0.0, scale * nx, scale * ny, log_b
    a = k * math.log(big_n)
    larger = log_b if log_b > a else a  # Python's max(a, log_b)
    big_l = larger + math.log1p(math.exp(-abs(a - log_b)))
    c = math.exp(-big_l / k)
    one_minus_w = math.exp(log_b - big_l)
    sx = sy = 0.0
    base = log_b - big_l
    for idx in range(total):
        w = math.exp(base - work[_LOG_FAC, idx])
        sx += w * work[_FAC_X, idx]
        sy += w * work[_FAC_Y, idx]
    r = big_n / k
    # N c rounds above 1 where N^k >> B; exp((a - L)/k) is accurate there and <= 1 (§0).
    phi = math.exp((a - big_l) / k) if a >= log_b else big_n * c
    return OK, -1, 0.0, phi, c * (one_minus_w * nx - r * sx), c * (one_minus_w * ny - r * sy), log_b


@njit(cache=True)
def _theta_nh(law: np.ndarray, goal: int, x: float, y: float, phi_x: float, phi_y: float) -> float:
    r"""Absolute :math:`\theta_{nh}=\operatorname{atan2}(s\phi_y, s\phi_x)`, θ_d where ∇φ = 0."""
    if phi_x == 0.0 and phi_y == 0.0:
        return law[goal + 2]
    eta = (x - law[goal]) * law[goal + 3] + (y - law[goal + 1]) * law[goal + 4]
    s = 1.0 if eta >= 0.0 else -1.0
    return math.atan2(s * phi_y, s * phi_x)


@njit(cache=True)
def control(i: int, states: np.ndarray, rate: float, law: np.ndarray, grad: np.ndarray) -> tuple:
    r"""Law (6) for agent ``i`` (EQUATIONS.md §C.3).

    .. math::

        S_i=\nabla\phi_i\cdot[\cos\theta_i,\sin\theta_i],\quad
        K_{zi}=\|\nabla\phi_i\|^2+\|q_i-q_{di}\|^2,\quad a_i=|S_i|+M_i+g_i,

        u_i=-a_iv_i-K_vK_{zi}\operatorname{sgn}(S_i)\ (\text{R1; R0: }\operatorname{sgn}(v_i)),
        \quad \omega_i=-K_\theta\langle\theta_i-\theta_{nh,i}\rangle+\dot\theta_{nh,i},

    with :math:`\operatorname{sgn}(0)=+1`.

    Args:
        i: the agent.
        states: every agent's state :math:`[x, y, \theta, v]`, shape ``(N, >= 4)``.
        rate: :math:`\dot\theta_{nh,i}` [rad/s].
        law: the law's data (:func:`law_data`).
        grad: output, :math:`\nabla_{q_i}\phi_i`, shape ``(2,)``.

    Returns:
        ``(status, m, value, u, omega, phi, S, theta_nh, damping, drive, Kz)``: ``status``
        ``OK``, ``POSITION`` (agent ``m``'s position is not finite), ``STATE`` (agent
        ``i``'s θ, v or the rate is not finite), ``WORKSPACE`` or ``COLLISION`` (as
        :func:`_phi`). The law's outputs are meaningful only for ``OK``.
    """
    bad = _bad_position(states)
    if bad >= 0:
        return POSITION, bad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    x, y, theta, v = states[i, 0], states[i, 1], states[i, 2], states[i, 3]
    if not (math.isfinite(theta) and math.isfinite(v) and math.isfinite(rate)):
        return STATE, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    n = int(law[_N])
    work = np.empty((_ROWS, max(n - 1, int(law[_block(law, n) + _N_RELATIONS])) + 2))
    status, m, value, phi, gx, gy, _ = _phi(i, states, law, work)
    if status != OK:
        return status, m, value, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    s_val = gx * math.cos(theta) + gy * math.sin(theta)
    goal = _block(law, i) + _GOAL
    two = law[_TWO]
    kz = gx * gx + gy * gy + math.pow(x - law[goal], two) + math.pow(y - law[goal + 1], two)
    damping = abs(s_val) + law[_M] + law[_G]
    sign_of = v if law[_R0] != 0.0 else s_val
    drive = -law[_KV] * kz * (1.0 if sign_of >= 0.0 else -1.0) + 0.0  # no -0.0
    theta_nh = _theta_nh(law, goal, x, y, gx, gy)
    omega = -law[_KTHETA] * wrap_angle(theta - theta_nh) + rate
    grad[0], grad[1] = gx, gy
    u = -damping * v + drive + 0.0
    return OK, -1, 0.0, u, omega, phi, s_val, theta_nh, damping, drive, kz


@njit(cache=True)
def evaluate(i: int, pos: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`\phi_i` and :math:`\nabla_{q_i}\phi_i` (eq. 1, §C.2).

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).
        grad: output, :math:`\nabla_{q_i}\phi_i`, shape ``(2,)``.

    Returns:
        ``(status, m, value, phi, ln B)``: ``status`` ``OK``, ``POSITION`` (agent ``m``),
        ``WORKSPACE`` or ``COLLISION`` (as :func:`_phi`).
    """
    bad = _bad_position(pos)
    if bad >= 0:
        return POSITION, bad, 0.0, 0.0, 0.0
    n = int(law[_N])
    work = np.empty((_ROWS, max(n - 1, int(law[_block(law, n) + _N_RELATIONS])) + 2))
    status, m, value, phi, gx, gy, log_b = _phi(i, pos, law, work)
    grad[0], grad[1] = gx, gy
    return status, m, value, phi, log_b


@njit(cache=True)
def theta_nh(i: int, pos: np.ndarray, law: np.ndarray) -> tuple:
    r"""Absolute :math:`\theta_{nh,i}` [rad] (§C.3); θ_d where :math:`\nabla\phi_i=0`.

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).

    Returns:
        ``(status, m, value, theta_nh)``, the status as :func:`evaluate`'s.
    """
    bad = _bad_position(pos)
    if bad >= 0:
        return POSITION, bad, 0.0, 0.0
    n = int(law[_N])
    work = np.empty((_ROWS, max(n - 1, int(law[_block(law, n) + _N_RELATIONS])) + 2))
    status, m, value, _, gx, gy, _ = _phi(i, pos, law, work)
    if status != OK:
        return status, m, value, 0.0
    return OK, -1, 0.0, _theta_nh(law, _block(law, i) + _GOAL, pos[i, 0], pos[i, 1], gx, gy)


@njit(cache=True)
def _value_of(work: np.ndarray, count: int, grad: np.ndarray) -> float:
    r""":math:`G=e^{\sum\ln g_R}` and :math:`\nabla G = G\sum_R\nabla g_R/g_R` to ``grad``."""
    big_g = math.exp(exact_sum(work[_LOG_FAC, 2:], count, work[_PARTIALS]))
    gx = _log_gradient(work, _FAC_X, count)
    gy = _log_gradient(work, _FAC_Y, count)
    grad[0], grad[1] = big_g * gx, big_g * gy
    return big_g


@njit(cache=True)
def obstacle_value(i: int, pos: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`G_i` and :math:`\nabla_{q_i}G_i` (RVF or product, §C.2).

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).
        grad: output, :math:`\nabla_{q_i}G_i`, shape ``(2,)``.

    Returns:
        ``(status, m, value, G)``: ``status`` ``OK``, ``POSITION`` (agent ``m``) or
        ``COLLISION`` (as :func:`_pairs`).
    """
    bad = _bad_position(pos)
    if bad >= 0:
        return POSITION, bad, 0.0, 0.0
    n = int(law[_N])
    work = np.empty((_ROWS, max(n - 1, int(law[_block(law, n) + _N_RELATIONS])) + 2))
    status, m, value, count = _obstacle_terms(i, pos, law, work)
    if status != OK:
        return status, m, value, 0.0
    return OK, -1, 0.0, _value_of(work, count, grad)


@njit(cache=True)
def factors(i: int, pos: np.ndarray, law: np.ndarray, out: np.ndarray) -> tuple:
    r"""The factors of :math:`B=\beta_{0i}H_{nh,i}G_i` (§C.2) to ``out``.

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`law_data`).
        out: output: :math:`\beta_{0i}`, :math:`H_{nh,i}`, then :math:`g_R` (RVF) or
            :math:`\beta_{ij}` (product).

    Returns:
        ``(status, m, value)``: ``OK``, ``POSITION`` (agent ``m``), ``WORKSPACE``
        (:math:`\beta_{0i}` = ``value``, checked first) or ``COLLISION`` (as :func:`_pairs`).
    """
    bad = _bad_position(pos)
    if bad >= 0:
        return POSITION, bad, 0.0
    n = int(law[_N])
    goal = _block(law, i) + _GOAL
    xi, yi = pos[i, 0], pos[i, 1]
    beta0 = law[_RW2] - xi * xi - yi * yi
    if not beta0 > 0.0:
        return WORKSPACE, -1, beta0
    eta = (xi - law[goal]) * law[goal + 3] + (yi - law[goal + 1]) * law[goal + 4]
    work = np.empty((_ROWS, max(n - 1, int(law[_block(law, n) + _N_RELATIONS])) + 2))
    status, m, value, count = _obstacle_terms(i, pos, law, work)
    if status != OK:
        return status, m, value
    out[0], out[1] = beta0, law[_EPS] + eta * eta
    for r in range(2, count + 2):
        out[r] = work[_FAC, r]
    return OK, -1, 0.0


@njit(cache=True)
def relation_factors(rel: np.ndarray, work: np.ndarray) -> int:
    r"""The RVF's :math:`g_R`, logs and gradients from the pair factors in ``work`` (§C.2).

    Args:
        rel: the relation structure (:func:`relation_data`).
        work: the work space (:func:`work_space`): :math:`\beta_{ij}`, :math:`\partial_x`,
            :math:`\partial_y` in rows 0-2; the results from column 2 of rows 9-12.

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
        rel: the relation structure (:func:`relation_data`).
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
