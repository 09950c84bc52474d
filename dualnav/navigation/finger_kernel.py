r"""Law (12)'s navigation function, compiled: the one implementation of every finger's hot path.

:class:`~dualnav.navigation.finger_law.FingerLaw` (planar, §B) and
:class:`~dualnav.navigation.fingers3d.FingerNavigation3D` (§D.4) keep the checks, the names
and the messages; the arithmetic of :math:`\phi_i` (eq. 4 with the factors of eq. 10 and
§B.6) and its gradient is here, compiled with numba (``nopython``, no ``fastmath``: the
operations are evaluated in the order written, as in Python). The robot controller calls
:func:`finger_phi` for every fingertip of a hand in one compiled loop (``control.targets``);
the Python methods of the laws call it one finger at a time.

A violated factor is not raised here (the compiled code has no message to build): the
functions return a status, the factor's value and, for a spacing factor, the other finger,
and the law's Python side raises the :class:`~dualnav.errors.ConstraintViolation`.

The log-domain form of §0 is :func:`log_domain_weights`; :math:`\ln B` is summed as
``math.fsum`` sums it (:func:`~dualnav.navigation.kernel_math.exact_sum`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.navigation.kernel_math import exact_sum, wrap_angle

__all__ = [
    "ANGLE",
    "CONE",
    "DISTANCE",
    "OK",
    "PLANAR_ABS",
    "PLANAR_SIGNED",
    "SPACING",
    "finger_law_data",
    "finger_phi",
    "log_domain_weights",
    "pack_finger_law",
]

#: Angle factor of the allowed set: planar |theta| (eq. 10), planar signed, 3-D cone (§D.4).
PLANAR_ABS, PLANAR_SIGNED, CONE = 0, 1, 2
#: Statuses of :func:`finger_phi`: evaluated; ``d_min`` / ``d_max`` factor ``<= 0`` (or a
#: non-finite position); angle factor ``<= 0``; spacing factor ``<= 0`` (or NaN).
OK, DISTANCE, ANGLE, SPACING = 0, 1, 2, 3

_PI = math.pi


#: Where :func:`pack_finger_law` puts the law's sizes and scalars.
_N, _D, _MODE, _SPACING2, _K, _ARRAYS = range(6)


def pack_finger_law(
    goals: np.ndarray,
    dmin2: np.ndarray,
    dmax2: np.ndarray,
    half: np.ndarray,
    half2: np.ndarray,
    center: np.ndarray,
    axis: np.ndarray,
    mode: int,
    spacing2: float,
    k: float,
) -> tuple[np.ndarray, tuple]:
    """A finger law's data as one read-only float array, and its tuple of views of it.

    The arguments are :func:`finger_phi`'s ``law`` (goals ``(n, d)``, five ``(n,)``
    arrays, the axes ``(n, 3)``, the mode, :math:`s^2` and :math:`k`). Compiled code that
    receives the array reads the same tuple from it with :func:`finger_law_data` (one
    argument instead of ten: a tenth of the call's cost of passing them).
    """
    n, d = np.shape(goals)
    header = [n, d, mode, spacing2, k]
    parts = [header, goals, dmin2, dmax2, half, half2, center, axis]
    packed = np.concatenate([np.asarray(part, dtype=float).reshape(-1) for part in parts])
    packed.setflags(write=False)
    return packed, finger_law_data(packed)


@njit(cache=True)
def finger_law_data(packed: np.ndarray) -> tuple:
    """The tuple :func:`pack_finger_law` packed into ``packed``: views of it."""
    n, d = int(packed[_N]), int(packed[_D])
    start = _ARRAYS
    goals = packed[start : start + n * d].reshape((n, d))
    start += n * d
    dmin2 = packed[start : start + n]
    dmax2 = packed[start + n : start + 2 * n]
    half = packed[start + 2 * n : start + 3 * n]
    half2 = packed[start + 3 * n : start + 4 * n]
    center = packed[start + 4 * n : start + 5 * n]
    axis = packed[start + 5 * n : start + 8 * n].reshape((n, 3))
    return (
        goals,
        dmin2,
        dmax2,
        half,
        half2,
        center,
        axis,
        int(packed[_MODE]),
        packed[_SPACING2],
        packed[_K],
    )


@njit(cache=True)
def log_domain_weights(
    goal_term: float, factors: np.ndarray, m: int, k: float, w: np.ndarray
) -> tuple[float, float, float]:
    r"""The §0 formula of :func:`dualnav.navigation.core.navigation_function` on ``m`` factors.

    .. math::

        L = \operatorname{logaddexp}(k\ln N, \ln B), \quad c = e^{-L/k}, \quad \phi = N c,
        \quad \nabla\phi = a\,\nabla N - \sum_m w_m \nabla b_m, \quad
        a = c\,e^{\ln B - L}, \quad w_m = c\,\frac{N}{k}\,e^{\ln B - \ln b_m - L},

    and :math:`a = B^{-1/k}`, :math:`w_m = 0` at :math:`N = 0`. Nothing divides by a factor;
    the caller has checked every factor ``> 0``. Writes ``w[:m]``.

    Returns:
        ``(phi, a, ln B)``.
    """
    for idx in range(m):
        w[idx] = math.log(factors[idx])  # the logs, overwritten by the weights below
    log_b = exact_sum(w, m, np.empty(m))
    if goal_term <= 0.0:
        # B^(-1/k) multiplies grad N = 0 here; capped so that a vanishing B cannot overflow.
        for idx in range(m):
            w[idx] = 0.0
        return 0.0, math.exp(min(-log_b / k, 700.0)), log_b
    log_n = math.log(goal_term)
    kl = k * log_n
    if kl >= log_b:
        big_l = kl + math.log1p(math.exp(log_b - kl))
    else:
        big_l = log_b + math.log1p(math.exp(kl - log_b))
    c = math.exp(-big_l / k)
    base = log_b - big_l
    # w_m as one exponential: (c N / k) and e^(ln B - ln b_m - L) apart under- and overflow
    # (0 * inf) when a factor is below ~1e-308, e.g. rho^2 with d_min = 0 near the hand.
    log_scale = log_n - math.log(k) - big_l / k + base
    for idx in range(m):
        w[idx] = math.exp(log_scale - w[idx])
    # N c rounds above 1 (by an ulp or two) where N^k >> B; there phi = exp((k ln N - L)/k)
    # is accurate and <= 1 by construction, since L >= k ln N (as in the core, §0).
    phi = math.exp((kl - big_l) / k) if kl >= log_b else goal_term * c
    return phi, c * math.exp(base), log_b


@njit(cache=True)
def finger_phi(i: int, rows: np.ndarray, law: tuple, grad: np.ndarray) -> tuple:
    r""":math:`\phi_i` (eq. 4) and :math:`\nabla\phi_i` of finger ``i``, written to ``grad``.

    Args:
        i: the finger.
        rows: every fingertip's position relative to its hand [m], ``(n, d)``, ``d`` = 2
            (planar modes) or 3 (``CONE``).
        law: the law's data (``FingerLaw.kernel_args``): ``(goals, dmin2, dmax2, half,
            half2, center, axis, mode, spacing2, k)``: the goals ``(n, d)`` [m],
            :math:`d_{\min}^2` and :math:`d_{\max}^2` [m^2], :math:`d_\theta` [rad] and
            :math:`d_\theta^2` per finger, the planar sectors' centres :math:`\theta_n`
            [rad], the cones' unit directions ``(n, 3)``, the mode (``PLANAR_ABS``,
            ``PLANAR_SIGNED`` or ``CONE``), :math:`s^2` of §B.6 [m^2] (negative: no
            spacing factors) and the exponent :math:`k` of eq. (4).
        grad: output, shape ``(d,)``.

    Returns:
        ``(status, phi, ln B, value, other)``: ``status`` is ``OK`` or the failed factor
        (``DISTANCE``, ``ANGLE``, ``SPACING``), ``value`` that factor's value (for
        ``DISTANCE``, :math:`\rho_i^2`), ``other`` the other finger of a failed spacing
        factor (else -1). ``phi`` and ``grad`` are meaningful only for ``OK``.
    """
    goals, dmin2, dmax2, half, half2, center, axis, mode, spacing2, k = law
    n = rows.shape[0]
    x = rows[i, 0]
    y = rows[i, 1]
    z = rows[i, 2] if mode == CONE else 0.0
    rho2 = x * x + y * y + z * z if mode == CONE else x * x + y * y
    b1 = dmax2[i] - rho2
    b2 = rho2 - dmin2[i]
    if not (b1 > 0.0 and b2 > 0.0):
        return DISTANCE, 1.0, 0.0, rho2, -1
    g3z = 0.0
    if mode == CONE:
        nx, ny, nz = axis[i, 0], axis[i, 1], axis[i, 2]
        c = x * nx + y * ny + z * nz
        wx, wy, wz = y * nz - z * ny, z * nx - x * nz, x * ny - y * nx  # r x n
        s2 = wx * wx + wy * wy + wz * wz
        theta = math.atan2(math.sqrt(s2), c)
        b3 = half2[i] - theta * theta
        # theta / sin(theta) = 1 + theta^2/6 + ...: below 1e-8 the next term is < 2e-17;
        # grad beta_3 = -grad theta^2 in the stable form of fingers3d's docstring
        ratio = theta / math.sin(theta) if theta > 1e-8 else 1.0
        coef = -2.0 * ratio / (rho2 * math.sqrt(rho2))
        px, py, pz = ny * wz - nz * wy, nz * wx - nx * wz, nx * wy - ny * wx  # n x w
        g3x = coef * (c * px - s2 * nx)
        g3y = coef * (c * py - s2 * ny)
        g3z = coef * (c * pz - s2 * nz)
    else:
        theta = math.atan2(y, x) - center[i]
        if not -_PI < theta <= _PI:
            theta = wrap_angle(theta)
        tx, ty = -y / rho2, x / rho2  # grad theta (§B.2)
        if mode == PLANAR_SIGNED:
            b3 = half[i] - theta
            g3x, g3y = -tx, -ty
        else:
            b3 = half2[i] - theta * theta
            g3x, g3y = -2.0 * theta * tx, -2.0 * theta * ty
    if not b3 > 0.0:
        return ANGLE, 1.0, 0.0, b3, -1
    ex = x - goals[i, 0]
    ey = y - goals[i, 1]
    ez = z - goals[i, 2] if mode == CONE else 0.0
    gamma = ex * ex + ey * ey + ez * ez if mode == CONE else ex * ex + ey * ey
    m = 3 if spacing2 < 0.0 else 2 + n
    factors = np.empty(m)
    factors[0], factors[1], factors[2] = b1, b2, b3
    if spacing2 >= 0.0:
        slot = 3
        for j in range(n):
            if j != i:
                dx, dy = x - rows[j, 0], y - rows[j, 1]
                if mode == CONE:
                    dz = z - rows[j, 2]
                    b = dx * dx + dy * dy + dz * dz - spacing2
                else:
                    b = dx * dx + dy * dy - spacing2
                if not b > 0.0:
                    return SPACING, 1.0, 0.0, b, j
                factors[slot] = b
                slot += 1
    w = np.empty(m)
    phi, a, log_b = log_domain_weights(gamma, factors, m, k, w)
    d, a2 = 2.0 * (w[0] - w[1]), 2.0 * a  # grad b1 = -2 r, grad b2 = +2 r
    outx = a2 * ex + d * x - w[2] * g3x
    outy = a2 * ey + d * y - w[2] * g3y
    outz = a2 * ez + d * z - w[2] * g3z
    if spacing2 >= 0.0:
        slot = 3
        for j in range(n):  # grad sigma_ij = 2 (r_i - r_j)
            if j != i:
                wm = w[slot]
                outx -= 2.0 * wm * (x - rows[j, 0])
                outy -= 2.0 * wm * (y - rows[j, 1])
                if mode == CONE:
                    outz -= 2.0 * wm * (z - rows[j, 2])
                slot += 1
    grad[0] = outx
    grad[1] = outy
    if mode == CONE:
        grad[2] = outz
    return OK, phi, log_b, 0.0, -1
