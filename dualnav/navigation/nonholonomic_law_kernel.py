r"""Law (7), compiled: the unicycles' commands from :math:`\nabla\phi_i` (§A.7, §A.8).

The last step of the §A hot path: :func:`control`, :func:`controls` and :func:`commands`
(every agent in one call per tick) take :math:`\phi_i` and its gradient from
:mod:`~dualnav.navigation.nonholonomic_kernel` and turn them into :math:`(u_i, \omega_i)`
with the singular-point rules, compiled with numba as that module is (no ``fastmath``, the
operations in the order written, the same bits). They read the law's data
(:mod:`~dualnav.navigation.nonholonomic_layout`) and return its statuses; the law's Python
side, :class:`~dualnav.navigation.nonholonomic.NonholonomicNavigation`, raises.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.navigation.kernel_math import wrap_angle
from dualnav.navigation.nonholonomic_kernel import _bad_pose, _goal_of, _phi
from dualnav.navigation.nonholonomic_layout import _KOMEGA, _KU, _KZ, OK, POSE

__all__ = ["commands", "control", "controls"]


@njit(cache=True)
def _law(i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    """Law (7) for agent ``i`` (§A.7, §A.8); :func:`control` without the pose check."""
    k_omega = law[_KOMEGA]
    status, factor, value, phi, _, ex, ey, eta = _phi(i, poses, law, grad)
    if status != OK:
        return status, factor, value, 0.0, 0.0, phi, 0.0, 0.0, 0.0, False
    gx, gy, gth = grad[0], grad[1], grad[2]
    theta = poses[i, 2]
    s_val = gx * math.cos(theta) + gy * math.sin(theta)
    z_val = law[_KU] * (gx * gx + gy * gy) + law[_KZ] * (ex * ex + ey * ey)
    u = -z_val if s_val >= 0.0 else z_val
    if gx == 0.0 and gy == 0.0:
        theta_nh = theta  # §A.8: undefined, keep the heading
    else:
        sign = 1.0 if eta >= 0.0 else -1.0
        theta_nh = math.atan2(sign * gy, sign * gx)
    err = wrap_angle(theta_nh - theta)
    delta = k_omega * gth * err - abs(s_val) * z_val
    if delta < 0.0:
        return OK, -1, 0.0, u, k_omega * err, phi, s_val, delta, theta_nh, True
    return OK, -1, 0.0, u, -k_omega * gth, phi, s_val, delta, theta_nh, False


@njit(cache=True)
def control(i: int, poses: np.ndarray, law: np.ndarray, grad: np.ndarray) -> tuple:
    r"""Law (7) for agent ``i`` (EQUATIONS.md §A.7, singular points §A.8).

    .. math::

        S_i=\phi_x\cos\theta_i+\phi_y\sin\theta_i,\quad
        Z_i=K_u(\phi_x^2+\phi_y^2)+K_z\|q_i-q_{di}\|^2,\quad
        u_i=-\operatorname{sgn}(S_i)Z_i,

        \theta_{nh}=\operatorname{atan2}(s\phi_y, s\phi_x),\ s=\operatorname{sgn}(\eta_i),\quad
        \omega_i=\begin{cases}K_\omega\langle\theta_{nh}-\theta_i\rangle & \Delta_i<0\\
        -K_\omega\phi_\theta & \Delta_i\ge0\end{cases}

    with :math:`\Delta_i=K_\omega\phi_\theta\langle\theta_{nh}-\theta_i\rangle-|S_i|Z_i`,
    :math:`\operatorname{sgn}(0)=+1` and :math:`\theta_{nh}:=\theta_i` where
    :math:`\nabla_q\phi_i=0`.

    Args:
        i: the agent.
        poses: every agent's pose :math:`[x, y, \theta]`, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        grad: output, :math:`\nabla\phi_i`, shape ``(3,)``.

    Returns:
        ``(status, agent, factor, value, u, omega, phi, S, Delta, theta_nh, track)``:
        ``status`` ``OK``, ``POSE`` (``agent``'s pose is not finite), ``GOAL`` or
        ``FACTOR`` (as :func:`~dualnav.navigation.nonholonomic_kernel.evaluate`, for
        ``agent = i``); ``track`` is the branch :math:`\Delta_i < 0`. The law's outputs are
        meaningful only for ``OK``.
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return POSE, bad, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False
    status, factor, value, u, omega, phi, s_val, delta, theta_nh, track = _law(i, poses, law, grad)
    agent = -1 if status == OK else i
    return status, agent, factor, value, u, omega, phi, s_val, delta, theta_nh, track


@njit(cache=True)
def controls(poses: np.ndarray, law: np.ndarray, out: np.ndarray) -> tuple:
    """Law (7) for every agent in index order: rows ``[u_i, omega_i]`` written to ``out``.

    Args:
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        out: output, shape ``(N, 2)``.

    Returns:
        ``(status, agent, factor, value)`` of the first agent that failed (as
        :func:`control`), or ``(OK, -1, -1, 0.0)``.
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return POSE, bad, -1, 0.0
    grad = np.empty(3)
    for i in range(poses.shape[0]):
        status, factor, value, u, omega, _, _, _, _, _ = _law(i, poses, law, grad)
        if status != OK:
            return status, i, factor, value
        out[i, 0], out[i, 1] = u, omega
    return OK, -1, -1, 0.0


@njit(cache=True)
def commands(
    poses: np.ndarray,
    law: np.ndarray,
    out: np.ndarray,
    phi: np.ndarray,
    goals: np.ndarray,
    status: np.ndarray,
) -> int:
    r"""Law (7), :math:`\phi_i` and the goal of every agent, each agent on its own (§A.7).

    What a control tick needs of the law in one call: an agent that cannot be evaluated
    (a factor ``<= 0``, an overflowed :math:`\gamma_i`, outputs beyond float range) gets
    its status and leaves its rows untouched; the others are evaluated as by
    :func:`control`.

    Args:
        poses: every agent's pose, shape ``(N, 3)``.
        law: the law's data (:func:`~dualnav.navigation.nonholonomic_layout.law_data`).
        out: output, rows ``[u_i, omega_i]``, shape ``(N, 2)``.
        phi: output, :math:`\phi_i`, shape ``(N,)``.
        goals: output, :math:`p_{di}`, shape ``(N, 3)``.
        status: output, each agent's status (``OK``, ``GOAL``, ``FACTOR``, or ``POSE`` for
            non-finite outputs), shape ``(N,)``.

    Returns:
        The first agent whose pose is not finite (nothing written), or -1.
    """
    bad = _bad_pose(poses)
    if bad >= 0:
        return bad
    grad = np.empty(3)
    for i in range(poses.shape[0]):
        result, _, _, u, omega, value, _, _, _, _ = _law(i, poses, law, grad)
        if result == OK and not (math.isfinite(u) and math.isfinite(omega)):
            result = POSE
        status[i] = result
        if result == OK:
            out[i, 0], out[i, 1], phi[i] = u, omega, value
            goals[i, 0], goals[i, 1], goals[i, 2] = _goal_of(i, poses, law)
    return -1
