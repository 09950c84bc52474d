r"""Exact integration of the dynamic law's velocity over a control period (EQUATIONS.md §C).

Law (6) gives :math:`u = -a v + b` with :math:`a = |S| + M + g \approx 200` /s: stiff, so
both the planar simulator and the robot controller hold ``a`` and ``b`` over a period and
integrate the velocity exactly instead of by Euler.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def hold_velocity_into(
    v: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    tau: float,
    set_valued: bool,
    v_new: np.ndarray,
    dist: np.ndarray,
) -> None:
    r"""Exact solution of :math:`\dot v = -a v + b` over ``tau`` [s], per agent, in place.

    Args:
        v: speeds at the start [m/s], shape ``(N,)``.
        a: damping ``a >= 0`` [1/s], shape ``(N,)``, held over ``tau``.
        b: drive [m/s^2], shape ``(N,)``, held over ``tau``.
        tau: duration [s].
        set_valued: reading R0, where ``b = -c sgn(v)`` and sgn is set-valued at 0 (§C.3):
            the speed decays to 0 and stays there.
        v_new: output, the speeds after ``tau`` [m/s].
        dist: output, the distances travelled [m].
    """
    all_positive = True
    for i in range(v.size):
        if not a[i] > 0:
            all_positive = False
    if not set_valued and all_positive:
        for i in range(v.size):
            v_inf = b[i] / a[i]
            decay = math.exp(-a[i] * tau)
            v_new[i] = v_inf + (v[i] - v_inf) * decay
            dist[i] = v_inf * tau + (v[i] - v_inf) * (1.0 - decay) / a[i]
        return
    for i in range(v.size):
        ai, vi = a[i], v[i]
        if set_valued:
            # b = -c sgn(v) with c >= 0; sgn is set-valued at 0: v = 0 stays 0.
            c = abs(b[i])
            if vi == 0.0:
                v_new[i], dist[i] = 0.0, 0.0
                continue
            s = 1.0 if vi > 0 else -1.0
            speed = abs(vi)
            if ai > 0:
                t_stop = math.log1p(ai * speed / c) / ai if c > 0 else math.inf
                t_run = min(tau, t_stop)
                k = c / ai
                e = math.exp(-ai * t_run)
                new_speed = 0.0 if t_run >= t_stop else (speed + k) * e - k
                travelled = (speed + k) * (1 - e) / ai - k * t_run
            else:
                t_stop = speed / c if c > 0 else math.inf
                t_run = min(tau, t_stop)
                new_speed = max(0.0, speed - c * t_run)
                travelled = speed * t_run - 0.5 * c * t_run * t_run
            v_new[i], dist[i] = s * max(new_speed, 0.0), s * max(travelled, 0.0)
            continue
        bi = b[i]
        if ai > 0:
            v_inf = bi / ai
            e = math.exp(-ai * tau)
            v_new[i] = v_inf + (vi - v_inf) * e
            dist[i] = v_inf * tau + (vi - v_inf) * (-math.expm1(-ai * tau)) / ai
        else:
            v_new[i] = vi + bi * tau
            dist[i] = vi * tau + 0.5 * bi * tau * tau


def hold_velocity(
    v: np.ndarray, a: np.ndarray, b: np.ndarray, tau: float, set_valued: bool
) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact solution of :math:`\dot v = -a v + b` over ``tau`` [s], per agent.

    Args:
        v: speeds at the start [m/s], shape ``(N,)``.
        a: damping ``a >= 0`` [1/s], shape ``(N,)``, held over ``tau``.
        b: drive [m/s^2], shape ``(N,)``, held over ``tau``.
        tau: duration [s].
        set_valued: reading R0, where ``b = -c sgn(v)`` and sgn is set-valued at 0 (§C.3):
            the speed decays to 0 and stays there.

    Returns:
        The speeds after ``tau`` and the distances travelled [m], each shape ``(N,)``
        (:func:`hold_velocity_into`, compiled).
    """
    v, a, b = (np.ascontiguousarray(x, dtype=float) for x in (v, a, b))
    v_new, dist = np.empty_like(v), np.empty_like(v)
    hold_velocity_into(v, a, b, float(tau), bool(set_valued), v_new, dist)
    return v_new, dist
