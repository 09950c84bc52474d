r"""Law (6)'s navigation functions, compiled: :math:`\phi_i` and the law of the §C hot path.

:class:`~dualnav.navigation.dynamic.DynamicNavigation` keeps the checks, the names and the
messages; the arithmetic is here, compiled with numba (``nopython``, no ``fastmath``: the
operations are evaluated in the order written, the order of the former Python code, so the
results are the same bit for bit): :math:`\phi_i` by the §0 log-domain formula with the
cooperation term :math:`f_i(G_i)` (eq. 1, §C.2) and law (6) (§C.3). The factors of
:math:`G_i`, the pair factors :math:`\beta_{ij}` and the relation factors :math:`g_R` of the
RVF, are computed by :mod:`~dualnav.navigation.rvf_kernel`; the law's data is laid out by
:mod:`~dualnav.navigation.dynamic_layout`.

A violated factor or a non-finite state is not raised here (the compiled code has no
message to build): the functions return a status (``POSITION``, ``STATE``, ``WORKSPACE``,
``COLLISION``, defined with the layout), the agent or the pair's index and the offending
value, and the Python side raises. :math:`\ln G_i` and :math:`\ln B` are summed by
:func:`~dualnav.navigation.kernel_math.exact_sum` (``math.fsum``'s algorithm), and a square
that Python wrote ``d ** 2`` is libm's ``pow(d, 2.0)`` (what CPython's ``**`` calls; it
differs from ``d * d`` by an ulp in about 1.5 % of cases), its exponent read from the data
at run time so that LLVM cannot fold it into ``d * d``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.navigation.dynamic_layout import (
    _BETA,
    _BETA_X,
    _BETA_Y,
    _EPS,
    _FAC,
    _FAC_X,
    _FAC_Y,
    _G,
    _GOAL,
    _K,
    _KTHETA,
    _KV,
    _LOG_FAC,
    _LOG_X,
    _M,
    _N,
    _N_RELATIONS,
    _PAIRS,
    _PARTIALS,
    _R0,
    _ROWS,
    _RVF,
    _RW2,
    _TWO,
    _X,
    _Y,
    OK,
    POSITION,
    STATE,
    WORKSPACE,
    _block,
)
from dualnav.navigation.kernel_math import exact_sum, wrap_angle
from dualnav.navigation.rvf_kernel import _log_gradient, _pairs, _relations, _value_of

__all__ = [
    "control",
    "evaluate",
    "factors",
    "obstacle_value",
    "theta_nh",
]


@njit(cache=True)
def _bad_position(pos: np.ndarray) -> int:
    """The first agent whose position is not finite, or -1."""
    for a in range(pos.shape[0]):
        if not (math.isfinite(pos[a, 0]) and math.isfinite(pos[a, 1])):
            return a
    return -1


@njit(cache=True)
def _obstacle_terms(i: int, pos: np.ndarray, law: np.ndarray, work: np.ndarray) -> tuple:
    r"""The factors of :math:`G_i` (:math:`g_R` or :math:`\beta_{ij}`), logs and gradients.

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
        work: the work space: the factors from column 2 of rows 9-12
            (:func:`~dualnav.navigation.rvf_kernel._relations`).

    Returns:
        ``(status, m, value, count)``: as :func:`~dualnav.navigation.rvf_kernel._pairs`,
        and the number of factors.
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
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
        work: the work space (:func:`~dualnav.navigation.dynamic_layout.work_space`).

    Returns:
        ``(status, m, value, phi, phi_x, phi_y, ln B)``: ``status`` ``OK``, ``WORKSPACE``
        (:math:`\beta_{0i}` = ``value``) or ``COLLISION`` (as
        :func:`~dualnav.navigation.rvf_kernel._pairs`).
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
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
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
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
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
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).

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
def obstacle_value(i: int, pos: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`G_i` and :math:`\nabla_{q_i}G_i` (RVF or product, §C.2).

    Args:
        i: the agent.
        pos: every agent's position in columns 0 and 1, shape ``(N, >= 2)``.
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
        grad: output, :math:`\nabla_{q_i}G_i`, shape ``(2,)``.

    Returns:
        ``(status, m, value, G)``: ``status`` ``OK``, ``POSITION`` (agent ``m``) or
        ``COLLISION`` (as :func:`~dualnav.navigation.rvf_kernel._pairs`).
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
        law: the law's data (:func:`~dualnav.navigation.dynamic_layout.law_data`).
        out: output: :math:`\beta_{0i}`, :math:`H_{nh,i}`, then :math:`g_R` (RVF) or
            :math:`\beta_{ij}` (product).

    Returns:
        ``(status, m, value)``: ``OK``, ``POSITION`` (agent ``m``), ``WORKSPACE``
        (:math:`\beta_{0i}` = ``value``, checked first) or ``COLLISION`` (as
        :func:`~dualnav.navigation.rvf_kernel._pairs`).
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
