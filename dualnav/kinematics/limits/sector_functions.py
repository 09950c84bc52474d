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
    gradient: bool = True,
) -> tuple[FloatArray, FloatArray | None]:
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
        gradient: ``False`` skips the gradients (returned as ``None``).
    """
    position = np.asarray(position, dtype=float)
    x, y = position[..., 0], position[..., 1]
    rho2 = x * x + y * y
    theta = wrap_angle(np.arctan2(y, x) - center)
    signed = angle_variant == "signed"
    values = np.empty(position.shape[:-1] + (3,))
    values[..., 0] = np.square(d_max) - rho2
    values[..., 1] = rho2 - np.square(d_min)
    values[..., 2] = half_angle - theta if signed else np.square(half_angle) - theta * theta
    if not gradient:
        return values, None
    # grad theta = [-y, x] / rho^2, set to 0 where the bearing is undefined
    defined = rho2 > MIN_RHO_SQUARED
    factor = (-1.0 if signed else -2.0 * theta) * defined / np.maximum(rho2, MIN_RHO_SQUARED)
    gradients = np.empty(position.shape[:-1] + (3, 2))
    gradients[..., 1, :] = position + position
    gradients[..., 0, :] = -gradients[..., 1, :]
    gradients[..., 2, 0] = -factor * y
    gradients[..., 2, 1] = factor * x
    return values, gradients


def cone_sector_constraints(
    position: FloatArray,
    direction: FloatArray,
    half_angle: FloatArray | float,
    d_min: FloatArray | float,
    d_max: FloatArray | float,
    gradient: bool = True,
) -> tuple[FloatArray, FloatArray | None]:
    r"""``(c, \nabla c)`` of a 3-D cone sector: shapes ``(3,)`` and ``(3, 3)`` (or batched, §D.4).

    Args:
        position: fingertip position ``r`` in the hand frame [m], ``(3,)`` or ``(N, 3)``.
        direction: the finger's nominal direction ``n``, unit vectors, ``(3,)`` or ``(N, 3)``.
        half_angle: cone half angle ``d_\theta`` [rad].
        d_min: minimum distance [m].
        d_max: maximum distance [m].
        gradient: ``False`` skips the gradients (returned as ``None``).
    """
    return cone_constraints_squared(
        position, direction, np.square(half_angle), np.square(d_min), np.square(d_max), gradient
    )


def cone_constraints_squared(
    position: FloatArray,
    direction: FloatArray,
    half_angle2: FloatArray | float,
    d_min2: FloatArray | float,
    d_max2: FloatArray | float,
    gradient: bool = True,
) -> tuple[FloatArray, FloatArray | None]:
    r""":func:`cone_sector_constraints` from the squared sizes ``d_\theta^2``, ``d_{\min}^2``, ...

    ``d_{\max}^2`` too: the batched limits square them once.

    With ``a = r\cdot n``: ``s^2 = \rho^2 - a^2`` (clamped at 0; near the axis this loses
    ``s`` to rounding where ``\theta^2`` is below ``10^{-15}`` anyway) and the bracket of
    the module docstring is ``a\,r_\perp - s^2 n = a\,r - \rho^2 n``.
    """
    r = np.asarray(position, dtype=float)
    n = np.asarray(direction, dtype=float)
    rho2 = (r * r).sum(axis=-1)  # the method: np.sum's dispatch costs more than the sum
    along = (r * n).sum(axis=-1)
    theta = np.arctan2(np.sqrt(np.maximum(rho2 - along * along, 0.0)), along)
    values = np.empty(r.shape[:-1] + (3,))
    np.subtract(d_max2, rho2, out=values[..., 0])
    np.subtract(rho2, d_min2, out=values[..., 1])
    np.subtract(half_angle2, theta * theta, out=values[..., 2])
    if not gradient:
        return values, None
    # theta / s = (theta / sin theta) / rho; the bracket vanishes where s = 0, so the guard
    # on sin only has to keep the ratio finite there
    safe_rho2 = np.maximum(rho2, MIN_RHO_SQUARED)
    scale = (theta / np.maximum(np.sin(theta), 1e-300)) * (
        (-2.0 * (rho2 > MIN_RHO_SQUARED)) / (safe_rho2 * np.sqrt(safe_rho2))
    )
    gradients = np.empty(r.shape[:-1] + (3, 3))
    np.add(r, r, out=gradients[..., 1, :])
    np.negative(gradients[..., 1, :], out=gradients[..., 0, :])
    bracket = along[..., None] * r - rho2[..., None] * n
    np.multiply(scale[..., None], bracket, out=gradients[..., 2, :])
    return values, gradients
