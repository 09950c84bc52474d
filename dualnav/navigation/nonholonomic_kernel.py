r"""Law (7)'s navigation functions, compiled: the goal, the factors and phi of the §A hot path.

:class:`~dualnav.navigation.nonholonomic.NonholonomicNavigation` keeps the checks, the
names and the messages; the arithmetic is here, compiled with numba (``nopython``, no
``fastmath``: the operations are evaluated in the order written, the order of the former
Python code, so the results are the same bit for bit): the goal
:math:`p_{di}` and :math:`p_{df}(p_l) = M p_l + b` (§A.3), :math:`\gamma_i` and its gradient
(§A.2, §A.3), the factors of :math:`H_{nh,i}G_i` (§A.4, §A.5) and :math:`\phi_i` by the §0
log-domain formula (§A.6). Law (7) with its singular-point rules (§A.7, §A.8) is
:mod:`~dualnav.navigation.nonholonomic_law_kernel`, built on :func:`_phi`; the law's data
both read is laid out by :mod:`~dualnav.navigation.nonholonomic_layout`.

A violated factor, a non-finite pose or an overflowed :math:`\gamma_i` is not raised here
(the compiled code has no message to build): the functions return a status (``POSE``,
``GOAL``, ``FACTOR``, defined with the layout), the agent, the factor's index and the
offending value, and the law's Python side raises. :math:`\ln B` is summed by
:func:`~dualnav.navigation.kernel_math.exact_sum` (``math.fsum``'s algorithm, which numba
lacks), so it is correctly rounded as before.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.navigation.kernel_math import exact_sum, wrap_angle
from dualnav.navigation.nonholonomic_layout import (
    _AFFINE,
    _DIFF,
    _EPS,
    _GOAL,
    _H,
    _K,
    _KC,
    _LAM,
    _LEADER,
    _N,
    _N_OBS,
    _PAIRS,
    FACTOR,
    GOAL,
    OK,
    POSE,
    _block,
)

__all__ = [
    "evaluate",
    "factors",
    "formation_goal",
    "goal",
    "goal_term",
]


@njit(cache=True)
def _bad_pose(poses: np.ndarray) -> int:
    """The first agent whose pose is not finite, or -1."""
    for a in range(poses.shape[0]):
        if not (
            math.isfinite(poses[a, 0]) and math.isfinite(poses[a, 1]) and math.isfinite(poses[a, 2])
        ):
            return a
    return -1


@njit(cache=True)
def formation_goal(
    coefficients: np.ndarray, start: int, x: float, y: float, theta: float
) -> tuple[float, float, float]:
    r""":math:`p_{df} = M p_l + b`, angle wrapped to :math:`(-\pi, \pi]` (EQUATIONS.md §A.3).

    Args:
        coefficients: holds :math:`M` row by row then :math:`b` at ``start`` (12 numbers).
        start: index of :math:`M_{00}`.
        x: the leader's :math:`x_l` [m].
        y: the leader's :math:`y_l` [m].
        theta: the leader's :math:`\theta_l` [rad].

    Returns:
        ``(x_d, y_d, theta_d)``.
    """
    c = coefficients
    s = start
    angle = wrap_angle(c[s + 6] * x + c[s + 7] * y + c[s + 8] * theta + c[s + 11])
    return (
        c[s] * x + c[s + 1] * y + c[s + 2] * theta + c[s + 9],
        c[s + 3] * x + c[s + 4] * y + c[s + 5] * theta + c[s + 10],
        angle,
    )


@njit(cache=True)
def _goal_of(i: int, poses: np.ndarray, law: np.ndarray) -> tuple[float, float, float]:
    """Agent ``i``'s goal: static, or its formation's map of its leader's pose (§A.3)."""
    base = _block(law, i)
    leader = int(law[base + _LEADER])
    if leader < 0:
        return law[base + _GOAL], law[base + _GOAL + 1], law[base + _GOAL + 2]
    return formation_goal(law, base + _AFFINE, poses[leader, 0], poses[leader, 1], poses[leader, 2])


@njit(cache=True)
def _goal_parts(
    i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray
) -> tuple[float, float, float, float]:
    r""":math:`\gamma_i` (§A.2, §A.3) and the goal; its gradient written to ``grad[:3]``.

    With ``diff_c_through_q`` the leader's :math:`K_c` terms are differentiated through
    :math:`p_{df}(p_l)`, :math:`2K_cM_f^T\Lambda\langle p_{df}-p_f\rangle`; otherwise
    :math:`c_{lf}` is frozen, :math:`2K_c\Lambda\langle p_{df}-p_f\rangle` (§A.3).

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        grad: output, :math:`\nabla\gamma_i`.

    Returns:
        ``(gamma, x_d, y_d, theta_d)``.
    """
    n = int(law[_N])
    lam, kc, diff = law[_LAM], law[_KC], law[_DIFF] != 0.0
    x, y, theta = poses[i, 0], poses[i, 1], poses[i, 2]
    goal_x, goal_y, goal_theta = _goal_of(i, poses, law)
    ex, ey, eth = x - goal_x, y - goal_y, wrap_angle(theta - goal_theta)
    gamma = ex * ex + ey * ey + lam * eth * eth
    dx, dy, dth = 2.0 * ex, 2.0 * ey, 2.0 * lam * eth
    for f in range(n):  # the followers of i, in index order
        m = _block(law, f)
        if int(law[m + _LEADER]) != i:
            continue
        m += _AFFINE
        xf, yf, thf = poses[f, 0], poses[f, 1], poses[f, 2]
        xd, yd, thd = formation_goal(law, m, x, y, theta)
        ax, ay, ath = xd - xf, yd - yf, wrap_angle(thd - thf)
        gamma += kc * (ax * ax + ay * ay + lam * ath * ath)
        lx, ly, lth = 2.0 * kc * ax, 2.0 * kc * ay, 2.0 * kc * lam * ath
        if diff:  # 2 Kc M^T Lambda <p_df(p_l) - p_f>
            dx += law[m] * lx + law[m + 3] * ly + law[m + 6] * lth
            dy += law[m + 1] * lx + law[m + 4] * ly + law[m + 7] * lth
            dth += law[m + 2] * lx + law[m + 5] * ly + law[m + 8] * lth
        else:  # c_lf = p_l - p_df frozen: d/dp_l ||p_l - p_f - c_lf||^2 = 2 Kc Lambda <...>
            dx, dy, dth = dx + lx, dy + ly, dth + lth
    grad[0], grad[1], grad[2] = dx, dy, dth
    return gamma, goal_x, goal_y, goal_theta


@njit(cache=True)
def _factor_parts(
    i: int,
    poses: np.ndarray,
    law: np.ndarray,
    goal_x: float,
    goal_y: float,
    goal_theta: float,
    work: np.ndarray,
) -> float:
    r"""The factors of :math:`B = H_{nh,i}G_i` and :math:`\nabla_{q_i}b_m` (§A.4, §A.5).

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        goal_x: :math:`x_{di}` [m].
        goal_y: :math:`y_{di}` [m].
        goal_theta: :math:`\theta_{di}` [rad].
        work: output: the factors in ``work[0]`` (the pseudo-obstacle, each other agent in
            index order, each obstacle), their gradients in ``work[1]`` (x), ``work[2]`` (y).

    Returns:
        :math:`\eta_i = (q_i - q_{di})\cdot n_{di}`.
    """
    n, n_obs = int(law[_N]), int(law[_N_OBS])
    h = law[_H]
    base = _block(law, i)
    centres = _block(law, n)  # the obstacles' centres follow the N blocks
    x, y = poses[i, 0], poses[i, 1]
    cd, sd = math.cos(goal_theta), math.sin(goal_theta)
    eta = (x - goal_x) * cd + (y - goal_y) * sd
    work[0, 0] = law[_EPS] + h * eta * eta
    work[1, 0], work[2, 0] = 2.0 * h * eta * cd, 2.0 * h * eta * sd
    slot = 1
    for j in range(n):
        if j != i:
            dx, dy = x - poses[j, 0], y - poses[j, 1]
            work[0, slot] = dx * dx + dy * dy - law[base + _PAIRS + j]
            work[1, slot], work[2, slot] = 2.0 * dx, 2.0 * dy
            slot += 1
    for o in range(n_obs):
        dx, dy = x - law[centres + 2 * o], y - law[centres + 2 * o + 1]
        work[0, slot] = dx * dx + dy * dy - law[base + _PAIRS + n + o]
        work[1, slot], work[2, slot] = 2.0 * dx, 2.0 * dy
        slot += 1
    return eta


@njit(cache=True)
def _phi(i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`\phi_i` and :math:`\nabla\phi_i` wrt :math:`(x_i, y_i, \theta_i)` (§A.6, §0).

    .. math::

        L = \operatorname{logaddexp}(k\ln\gamma_i, \ln B),\quad c = e^{-L/k},\quad
        \nabla\phi_i = c\Big[e^{\ln B - L}\nabla\gamma_i - \frac{\gamma_i}{k}
        \sum_m e^{\ln B - \ln b_m - L}\nabla b_m\Big],

    :math:`\phi_i = e^{(k\ln\gamma_i - L)/k}` where :math:`\gamma_i^k \ge B` (accurate and
    :math:`\le 1` there), else :math:`\gamma_i c`; at :math:`\gamma_i = 0`, :math:`\phi_i = 0`
    and :math:`\nabla\phi_i = B^{-1/k}\nabla\gamma_i`. The θ component comes from
    :math:`\gamma_i` only: :math:`B` does not depend on :math:`\theta_i`.

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        grad: output, :math:`\nabla\phi_i`, shape ``(3,)``.

    Returns:
        ``(status, factor, value, phi, ln B, x_i - x_d, y_i - y_d, eta)``: ``status`` is
        ``OK``, ``GOAL`` (``value`` is :math:`\gamma_i`) or ``FACTOR`` (the ``factor``-th
        factor, of value ``value``, is not ``> 0``).
    """
    k = law[_K]
    gamma, goal_x, goal_y, goal_theta = _goal_parts(i, poses, law, grad)
    if not math.isfinite(gamma):
        return GOAL, -1, gamma, 0.0, 0.0, 0.0, 0.0, 0.0
    m = int(law[_N]) + int(law[_N_OBS])  # 1 pseudo-obstacle, N - 1 agents, the obstacles
    work = np.empty((4, m))
    eta = _factor_parts(i, poses, law, goal_x, goal_y, goal_theta, work)
    for idx in range(m):
        b = work[0, idx]
        if not b > 0.0:
            return FACTOR, idx, b, 0.0, 0.0, 0.0, 0.0, 0.0
        work[0, idx] = math.log(b)
    ex, ey = poses[i, 0] - goal_x, poses[i, 1] - goal_y
    log_b = exact_sum(work[0], m, work[3])
    dgx, dgy, dgth = grad[0], grad[1], grad[2]
    if gamma <= 0.0:  # at the goal: phi = 0, grad = B^(-1/k) grad gamma (§0)
        scale = math.exp(-log_b / k)
        grad[0], grad[1], grad[2] = scale * dgx, scale * dgy, scale * dgth
        return OK, -1, 0.0, 0.0, log_b, ex, ey, eta
    a = k * math.log(gamma)
    larger = log_b if log_b > a else a  # Python's max(a, log_b)
    big_l = larger + math.log1p(math.exp(-abs(a - log_b)))
    c = math.exp(-big_l / k)
    one_minus_w = math.exp(log_b - big_l)
    sx = sy = 0.0
    for idx in range(m):
        weight = math.exp(log_b - work[0, idx] - big_l)
        sx += weight * work[1, idx]
        sy += weight * work[2, idx]
    t = gamma / k
    # phi = gamma c loses |ln gamma| ulps and can exceed 1 by 1e-14 where gamma^k >> B; there
    # phi = exp((a - L)/k) = (1 + B/gamma^k)^(-1/k) is accurate and <= 1 by construction.
    phi = math.exp((a - big_l) / k) if a >= log_b else gamma * c
    grad[0] = c * (one_minus_w * dgx - t * sx)
    grad[1] = c * (one_minus_w * dgy - t * sy)
    grad[2] = c * one_minus_w * dgth
    return OK, -1, 0.0, phi, log_b, ex, ey, eta


@njit(cache=True)
def evaluate(i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`\phi_i` and :math:`\nabla\phi_i` wrt :math:`(x_i, y_i, \theta_i)` (§A.6, §0).

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        grad: output, :math:`\nabla\phi_i`, shape ``(3,)``.

    Returns:
        ``(status, agent, factor, value, phi, ln B)``: ``status`` ``OK``, ``POSE``
        (``agent``'s pose is not finite), ``GOAL`` (:math:`\gamma_i` = ``value`` is not
        finite) or ``FACTOR`` (factor number ``factor`` of agent ``i`` is ``value <= 0``).
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return POSE, bad, -1, 0.0, 0.0, 0.0
    status, factor, value, phi, log_b, _, _, _ = _phi(i, poses, law, grad)
    return status, -1 if status == OK else i, factor, value, phi, log_b


@njit(cache=True)
def goal_term(i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r""":math:`\gamma_i` (§A.3), its gradient written to ``grad`` (shape ``(3,)``).

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        grad: output, :math:`\nabla\gamma_i`.

    Returns:
        ``(status, agent, gamma)``: ``status`` ``OK``, ``POSE`` or ``GOAL`` (as
        :func:`evaluate`).
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return POSE, bad, 0.0
    gamma = _goal_parts(i, poses, law, grad)[0]
    if not math.isfinite(gamma):
        return GOAL, i, gamma
    return OK, -1, gamma


@njit(cache=True)
def goal(i: int, poses: np.ndarray, law: np.ndarray, out: np.ndarray) -> int:
    r"""Agent ``i``'s goal :math:`p_{di}`, static or :math:`M p_l + b` (§A.3), to ``out``.

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        out: output, shape ``(3,)``.

    Returns:
        The first agent whose pose is not finite (nothing written), or -1.
    """
    bad = _bad_pose(poses)
    if bad < 0:
        out[0], out[1], out[2] = _goal_of(i, poses, law)
    return bad


@njit(cache=True)
def factors(i: int, poses: np.ndarray, law: np.ndarray, out: np.ndarray) -> int:
    r"""The factors of :math:`B = H_{nh,i}G_i` (§A.4, §A.5) to ``out``; none is checked.

    Args:
        i: the agent.
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        out: output: the pseudo-obstacle, each other agent (index order), each obstacle.

    Returns:
        The first agent whose pose is not finite (nothing written), or -1.
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return bad
    work = np.empty((3, out.shape[0]))
    goal_x, goal_y, goal_theta = _goal_of(i, poses, law)
    _factor_parts(i, poses, law, goal_x, goal_y, goal_theta, work)
    out[:] = work[0]
    return -1
