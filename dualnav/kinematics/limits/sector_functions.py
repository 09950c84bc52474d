r"""A fingertip's allowed set as functions of its relative position (EQUATIONS.md §B.3, §D.4).

Pure functions of the fingertip position relative to its hand; each returns the values
``c`` (all ``>= 0`` inside the allowed set) and their gradients with respect to that
position. :class:`~dualnav.kinematics.FingerConstraint` chains them with the fingertip
Jacobian of §D.1.

Planar (§B.3), position ``q = (x, y)`` in the finger plane, ``\rho^2 = x^2 + y^2``,
``\theta = \langle\operatorname{atan2}(y, x) - \theta_n\rangle``:

.. math::
    c_1 = d_{\max}^2-\rho^2,\quad c_2 = \rho^2-d_{\min}^2,\quad
    c_3 = d_\theta^2-\theta^2\ \ (\text{abs})\ \text{ or }\ d_\theta-\theta\ \ (\text{signed}),
.. math::
    \nabla c_1 = -2q,\quad \nabla c_2 = 2q,\quad
    \nabla\theta = \frac{1}{\rho^2}\begin{bmatrix}-y\\ x\end{bmatrix},\quad
    \nabla c_3 = -2\theta\,\nabla\theta\ \text{ or }\ -\nabla\theta .

3-D cone (§D.4), position ``r`` in the hand frame, unit direction ``n``:
``\theta = \operatorname{atan2}(\|r\times n\|,\ r\cdot n)``, ``c_3 = d_\theta^2-\theta^2``.
With ``r_\perp = r - (r\cdot n)\,n`` and ``s = \|r_\perp\| = \rho\sin\theta``,

.. math::
    \nabla\theta^2 = \frac{2}{\rho^2}\,\frac{\theta}{s}\,\big((r\cdot n)\,r_\perp - s^2 n\big),
    \qquad \frac{\theta}{s} = \frac{1}{\rho}\,\frac{\theta}{\sin\theta},

evaluated through ``\theta/\sin\theta`` (a series near 0), so nothing divides by
``\|r\times n\|`` where the fingertip is on the axis.

Both functions are vectorized: a batch of ``N`` positions ``(N, 2)`` or ``(N, 3)`` with
parameters of shape ``(N,)`` (or scalars) gives values ``(N, 3)`` and gradients
``(N, 3, 2)`` or ``(N, 3, 3)``; :class:`~dualnav.kinematics.FingerConstraint` evaluates all
fingertips of a robot in one call this way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Below this squared distance [m^2] the bearing angle is undefined; its gradient is set to 0.
MIN_RHO_SQUARED = 1e-24


def wrap_angle(angle: FloatArray | float) -> FloatArray:
    r"""``\langle a\rangle`` in ``(-\pi, \pi]`` [rad], elementwise."""
    wrapped = np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def planar_sector_constraints(
    position: FloatArray,
    center: FloatArray | float,
    half_angle: FloatArray | float,
    d_min: FloatArray | float,
    d_max: FloatArray | float,
    angle_variant: str = "abs",
) -> tuple[FloatArray, FloatArray]:
    r"""``(c, \nabla c)`` of a planar sector: shapes ``(3,)`` and ``(3, 2)`` (or batched).

    Args:
        position: fingertip position ``(x, y)`` in the finger plane [m], shape ``(2,)`` or
            ``(N, 2)``.
        center: sector centre ``\theta_n`` [rad].
        half_angle: ``d_\theta`` [rad].
        d_min: minimum distance [m].
        d_max: maximum distance [m].
        angle_variant: ``"abs"`` (two-sided, ``d_\theta^2-\theta^2``) or ``"signed"``
            (one-sided, ``d_\theta-\theta``).
    """
    position = np.asarray(position, dtype=float)
    x, y = position[..., 0], position[..., 1]
    rho2 = x * x + y * y
    theta = wrap_angle(np.arctan2(y, x) - center)
    defined = rho2 > MIN_RHO_SQUARED
    inverse = np.where(defined, 1.0 / np.where(defined, rho2, 1.0), 0.0)
    grad_theta = np.stack([-y * inverse, x * inverse], axis=-1)
    values = np.empty(position.shape[:-1] + (3,))
    gradients = np.empty(position.shape[:-1] + (3, 2))
    values[..., 0] = np.square(d_max) - rho2
    gradients[..., 0, :] = -2.0 * position
    values[..., 1] = rho2 - np.square(d_min)
    gradients[..., 1, :] = 2.0 * position
    if angle_variant == "signed":
        values[..., 2] = half_angle - theta
        gradients[..., 2, :] = -grad_theta
    else:
        values[..., 2] = np.square(half_angle) - theta * theta
        gradients[..., 2, :] = -2.0 * theta[..., None] * grad_theta
    return values, gradients


def cone_sector_constraints(
    position: FloatArray,
    direction: FloatArray,
    half_angle: FloatArray | float,
    d_min: FloatArray | float,
    d_max: FloatArray | float,
) -> tuple[FloatArray, FloatArray]:
    r"""``(c, \nabla c)`` of a 3-D cone sector: shapes ``(3,)`` and ``(3, 3)`` (or batched, §D.4).

    Args:
        position: fingertip position ``r`` in the hand frame [m], ``(3,)`` or ``(N, 3)``.
        direction: the finger's nominal direction ``n``, unit vectors, ``(3,)`` or ``(N, 3)``.
        half_angle: cone half angle ``d_\theta`` [rad].
        d_min: minimum distance [m].
        d_max: maximum distance [m].
    """
    r = np.asarray(position, dtype=float)
    n = np.asarray(direction, dtype=float)
    rho2 = np.sum(r * r, axis=-1)
    along = np.sum(r * n, axis=-1)
    perp = r - along[..., None] * n
    r0, r1, r2 = r[..., 0], r[..., 1], r[..., 2]
    n0, n1, n2 = n[..., 0], n[..., 1], n[..., 2]
    s = np.sqrt(np.square(r1 * n2 - r2 * n1) + np.square(r2 * n0 - r0 * n2)
                + np.square(r0 * n1 - r1 * n0))  # |r x n|, accurate near the axis
    theta = np.arctan2(s, along)
    small = theta < 1e-4
    theta_over_sin = np.where(
        small, 1.0 + theta * theta / 6.0, theta / np.maximum(np.sin(theta), 1e-300)
    )
    defined = rho2 > MIN_RHO_SQUARED
    safe_rho2 = np.where(defined, rho2, 1.0)
    ratio = np.where(defined, theta_over_sin / np.sqrt(safe_rho2), 0.0)  # = theta / s
    values = np.empty(r.shape[:-1] + (3,))
    gradients = np.empty(r.shape[:-1] + (3, 3))
    values[..., 0] = np.square(d_max) - rho2
    gradients[..., 0, :] = -2.0 * r
    values[..., 1] = rho2 - np.square(d_min)
    gradients[..., 1, :] = 2.0 * r
    values[..., 2] = np.square(half_angle) - theta * theta
    scale = -2.0 * ratio / safe_rho2
    gradients[..., 2, :] = scale[..., None] * (along[..., None] * perp - (s * s)[..., None] * n)
    return values, gradients
