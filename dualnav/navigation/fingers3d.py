r"""3-D fingers: the finger law on the fingertip's position in the hand frame (EQUATIONS.md §D.4).

For a hand whose fingertips leave the palm plane, finger :math:`j` runs the law of §B on its
3-D position :math:`r_j = p_j - p_{H}` in the hand frame: :math:`\rho_j = \|r_j\|` and the
angle is the cone angle about the finger's nominal direction :math:`n_j` (a unit vector),

.. math::

    \theta_j = \operatorname{atan2}(\|r_j \times n_j\|,\ r_j \cdot n_j) \in [0, \pi], \qquad
    \beta_{j03} = d_\theta^2 - \theta_j^2 \quad (\text{the } |\cdot| \text{ variant only}).

:math:`\theta^2` is smooth on the axis :math:`\theta = 0`, but the chain rule through
:math:`\|r\times n\|` is 0/0 there. With :math:`c = r\cdot n`, :math:`w = r\times n`,
:math:`s = \|w\| = \rho\sin\theta` and :math:`r_\perp = r - c\,n = n\times w`,

.. math::

    \nabla\theta = \frac{c\,r_\perp/s - s\,n}{\rho^2}
    \quad\Longrightarrow\quad
    \nabla\theta^2 = \frac{2}{\rho^3}\,\frac{\theta}{\sin\theta}\,\big(c\,r_\perp - s^2 n\big),

where :math:`\theta/\sin\theta \to 1` on the axis: nothing divides by :math:`\|r\times n\|`.
In the plane, with :math:`n = (\cos\theta_n, \sin\theta_n, 0)`, this is §B with the |·| variant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from numpy.typing import ArrayLike

from dualnav.errors import InvalidParameter
from dualnav.navigation import finger_kernel
from dualnav.navigation.finger_law import FingerLaw
from dualnav.navigation.sector import ConeSector, FingerParams

__all__ = ["ConeSector", "FingerNavigation3D"]


class FingerNavigation3D(FingerLaw):
    r"""3-D finger navigation functions, one per fingertip (EQUATIONS.md §D.4 with §B).

    Args:
        params: the law's parameters; ``params.angle`` must be ``"abs"`` (the cone angle is
            >= 0, so the one-sided variant has no meaning here).
        sectors: one :class:`ConeSector` per finger, in the hand frame.
        goals: targets relative to the hand, in the hand frame [m], shape ``(n, 3)``.
        names: finger names used in error messages (default ``"0"``, ``"1"``, ...).

    Positions are fingertip positions relative to the hand, in the hand frame [m]:
    ``(n, 3)`` for all fingers, ``(3,)`` for one; gradients and controls are ``(3,)``.
    """

    _dim = 3

    def __init__(
        self,
        params: FingerParams,
        sectors: Sequence[ConeSector],
        goals: ArrayLike,
        names: Sequence[str] | None = None,
    ) -> None:
        if isinstance(params, FingerParams) and params.angle != "abs":
            raise InvalidParameter(
                f"finger parameter angle = {params.angle!r}: expected 'abs' for 3-D fingers "
                "(the cone angle of §D.4 is two-sided)"
            )
        super().__init__(params, sectors, goals, names, ConeSector)
        self._axis = tuple(tuple(s.direction.tolist()) for s in self.sectors)

    def _cone(
        self, i: int, x: float, y: float, z: float, rho2: float
    ) -> tuple[float, float, float, float, float]:
        r"""``(theta, beta_3, grad beta_3)`` with :math:`\nabla\theta^2` in the stable form."""
        nx, ny, nz = self._axis[i]
        c = x * nx + y * ny + z * nz
        wx, wy, wz = y * nz - z * ny, z * nx - x * nz, x * ny - y * nx  # r x n
        s2 = wx * wx + wy * wy + wz * wz
        theta = math.atan2(math.sqrt(s2), c)
        b3 = self._half2[i] - theta * theta
        if not rho2 > 0.0:
            return theta, b3, 0.0, 0.0, 0.0
        # theta / sin(theta) = 1 + theta^2/6 + ...: below 1e-8 the series' next term is < 2e-17
        ratio = theta / math.sin(theta) if theta > 1e-8 else 1.0
        coef = -2.0 * ratio / (rho2 * math.sqrt(rho2))  # grad beta_3 = -grad theta^2
        px, py, pz = ny * wz - nz * wy, nz * wx - nx * wz, nx * wy - ny * wx  # r_perp = n x w
        return (
            theta,
            b3,
            coef * (c * px - s2 * nx),
            coef * (c * py - s2 * ny),
            coef * (c * pz - s2 * nz),
        )

    def _mode(self) -> int:
        return finger_kernel.CONE

    def _angle_factor(
        self, i: int, r: list[float], rho2: float
    ) -> tuple[float, float, list[float]]:
        theta, b3, gx, gy, gz = self._cone(i, r[0], r[1], r[2], rho2)
        return theta, b3, [gx, gy, gz]

    def _angle_margin(self, i: int, theta: float) -> float:
        return self._half[i] - theta

    def _angle_detail(self, i: int, theta: float) -> str:
        return (
            f"cone angle = {math.degrees(theta):.6g} deg from the nominal direction, "
            f"expected < half_angle = {math.degrees(self._half[i]):.6g} deg"
        )
