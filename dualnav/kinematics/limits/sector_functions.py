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
``(N, 3, 2)`` or ``(N, 3, 3)``. Both call :func:`sector_constraints_into`, compiled with
numba, which :class:`~dualnav.kinematics.FingerConstraint` calls directly for all fingertips
of a robot, of every kind, in one call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Below this squared distance [m^2] the bearing angle is undefined; its gradient is set to 0.
MIN_RHO_SQUARED = 1e-24


#: Kinds of allowed set in :func:`sector_constraints_into`: planar |theta| and signed theta
#: (§B.3), 3-D cone (§D.4); ``NO_SET`` rows are skipped (a custom constraint function).
PLANAR_ABS, PLANAR_SIGNED, CONE, NO_SET = 0, 1, 2, -1

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def sector_constraints_into(
    positions: FloatArray,
    kinds: NDArray[np.int64],
    center: FloatArray,
    half_angle: FloatArray,
    half_angle2: FloatArray,
    d_min2: FloatArray,
    d_max2: FloatArray,
    direction: FloatArray,
    with_gradient: bool,
    values: FloatArray,
    gradients: FloatArray,
) -> None:
    r"""``c`` and ``\nabla c`` of ``N`` fingertips of any kinds, compiled: the one implementation.

    Args:
        positions: ``(N, 3)``: finger-plane ``(x, y, .)`` for planar kinds (the third column
            unused), hand-frame ``r`` for ``CONE`` [m].
        kinds: ``(N,)``, ``PLANAR_ABS``, ``PLANAR_SIGNED``, ``CONE`` or ``NO_SET`` (skipped).
        center: ``(N,)``, planar sector centres ``\theta_n`` [rad].
        half_angle: ``(N,)``, ``d_\theta`` [rad].
        half_angle2: ``(N,)``, ``d_\theta^2``.
        d_min2: ``(N,)``, ``d_{\min}^2`` [m^2].
        d_max2: ``(N,)``, ``d_{\max}^2`` [m^2].
        direction: ``(N, 3)``, the cones' unit directions ``n``.
        with_gradient: also write ``gradients``.
        values: output ``(N, 3)``, ``c_1, c_2, c_3`` of the module docstring.
        gradients: output ``(N, 3, 3)``, ``\nabla c`` with respect to the position (the
            third column 0 for planar kinds).
    """
    for i in range(positions.shape[0]):
        kind = kinds[i]
        if kind == NO_SET:
            continue
        x, y = positions[i, 0], positions[i, 1]
        if kind == CONE:
            z = positions[i, 2]
            nx, ny, nz = direction[i, 0], direction[i, 1], direction[i, 2]
            rho2 = x * x + y * y + z * z
            along = x * nx + y * ny + z * nz
            theta = math.atan2(math.sqrt(max(rho2 - along * along, 0.0)), along)
            c3 = half_angle2[i] - theta * theta
        else:
            z = 0.0
            rho2 = x * x + y * y
            # <a> = ((a + pi) mod 2 pi) - pi, with -pi -> pi
            theta = (math.atan2(y, x) - center[i] + _PI) % _TWO_PI - _PI
            if theta == -_PI:
                theta = _PI
            if kind == PLANAR_SIGNED:
                c3 = half_angle[i] - theta
            else:
                c3 = half_angle2[i] - theta * theta
        values[i, 0] = d_max2[i] - rho2
        values[i, 1] = rho2 - d_min2[i]
        values[i, 2] = c3
        if not with_gradient:
            continue
        gradients[i, 1, 0], gradients[i, 1, 1], gradients[i, 1, 2] = x + x, y + y, z + z
        gradients[i, 0, 0], gradients[i, 0, 1], gradients[i, 0, 2] = -(x + x), -(y + y), -(z + z)
        defined = 1.0 if rho2 > MIN_RHO_SQUARED else 0.0
        safe_rho2 = max(rho2, MIN_RHO_SQUARED)
        if kind == CONE:
            # theta / s = (theta / sin theta) / rho; the bracket a r - rho^2 n vanishes where
            # s = 0, so the guard on sin only has to keep the ratio finite there
            scale = (theta / max(math.sin(theta), 1e-300)) * (
                (-2.0 * defined) / (safe_rho2 * math.sqrt(safe_rho2))
            )
            gradients[i, 2, 0] = scale * (along * x - rho2 * nx)
            gradients[i, 2, 1] = scale * (along * y - rho2 * ny)
            gradients[i, 2, 2] = scale * (along * z - rho2 * nz)
        else:
            # grad theta = [-y, x] / rho^2, set to 0 where the bearing is undefined
            factor = (-1.0 if kind == PLANAR_SIGNED else -2.0 * theta) * defined / safe_rho2
            gradients[i, 2, 0] = -factor * y
            gradients[i, 2, 1] = factor * x
            gradients[i, 2, 2] = 0.0


def _batch(
    position: FloatArray, dim: int, *sizes: FloatArray | float
) -> tuple[FloatArray, tuple[int, ...], list[FloatArray]]:
    """``position`` as ``(N, 3)`` rows, its leading shape, and ``sizes`` broadcast to ``(N,)``."""
    p = np.asarray(position, dtype=float)
    if p.ndim == 0 or p.shape[-1] != dim:
        raise ValueError(f"position has shape {p.shape}: expected (..., {dim})")
    lead = p.shape[:-1]
    n = int(np.prod(lead))
    rows = np.zeros((n, 3))
    rows[:, :dim] = p.reshape(n, dim)
    broadcast = [np.broadcast_to(np.asarray(v, dtype=float), lead).reshape(n) for v in sizes]
    return rows, lead, [np.ascontiguousarray(v) for v in broadcast]


def _run(
    rows: FloatArray,
    lead: tuple[int, ...],
    kind: int,
    sizes: list[FloatArray],
    direction: FloatArray,
    dim: int,
    gradient: bool,
) -> tuple[FloatArray, FloatArray | None]:
    n = rows.shape[0]
    center, half, half2, d_min2, d_max2 = sizes
    values = np.empty((n, 3))
    gradients = np.empty((n, 3, 3))
    kinds = np.full(n, kind, dtype=np.int64)
    sector_constraints_into(
        rows, kinds, center, half, half2, d_min2, d_max2, direction, gradient, values, gradients
    )
    values_out = values.reshape(lead + (3,))
    if not gradient:
        return values_out, None
    return values_out, np.ascontiguousarray(gradients[:, :, :dim]).reshape(lead + (3, dim))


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
    rows, lead, (centers, half, d_min_, d_max_) = _batch(
        position, 2, center, half_angle, d_min, d_max
    )
    sizes = [centers, half, half * half, d_min_ * d_min_, d_max_ * d_max_]
    kind = PLANAR_SIGNED if angle_variant == "signed" else PLANAR_ABS
    return _run(rows, lead, kind, sizes, np.zeros((rows.shape[0], 3)), 2, gradient)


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

    With ``a = r\cdot n``: ``s^2 = \rho^2 - a^2`` (clamped at 0; near the axis this loses
    ``s`` to rounding where ``\theta^2`` is below ``10^{-15}`` anyway) and the bracket of
    the module docstring is ``a\,r_\perp - s^2 n = a\,r - \rho^2 n``.
    """
    rows, lead, (half, d_min_, d_max_) = _batch(position, 3, half_angle, d_min, d_max)
    sizes = [np.zeros(rows.shape[0]), half, half * half, d_min_ * d_min_, d_max_ * d_max_]
    n = np.asarray(direction, dtype=float)
    directions = np.ascontiguousarray(np.broadcast_to(n, lead + (3,)).reshape(-1, 3))
    return _run(rows, lead, CONE, sizes, directions, 3, gradient)
