r"""The finger navigation function and laws (11)/(12) of [S0] (EQUATIONS.md §B).

Finger :math:`i` is a single integrator relative to its hand (agent 0, at the origin of its own
frame with :math:`\theta_0 = 0`, §D.1). Its navigation function is eq. (4),

.. math::

    \phi_i = \frac{\gamma_i}{(\gamma_i^k + G_i)^{1/k}}, \qquad
    \gamma_i = \|q_i - q_{di}\|^2, \qquad
    G_i = \beta_{i01}\,\beta_{i02}\,\beta_{i03}\prod_{j \ne i} \sigma_{ij},

with the extended obstacle function eq. (10) (§B.3),

.. math::

    \beta_{i01} = d_{\max}^2 - \rho_i^2, \quad \beta_{i02} = \rho_i^2 - d_{\min}^2, \quad
    \beta_{i03} = d_\theta^2 - \theta_i^2 \ (\text{abs}) \ \text{or}\ d_\theta - \theta_i
    \ (\text{signed}),

:math:`\theta_i = \langle\operatorname{atan2}(y_i, x_i) - \theta_{ni}\rangle` (eq. 5),
:math:`\nabla\theta_i = [-y_i, x_i]/\rho_i^2` (§B.2), and, with a spacing :math:`s` (§B.6), the
collision factors :math:`\sigma_{ij} = \|q_i - q_j\|^2 - s^2` against the other fingertips'
measured positions. The gradient is the §0 log-domain formula over the individual factors,
compiled in :mod:`dualnav.navigation.finger_kernel` (this module and
:class:`~dualnav.navigation.finger_law.FingerLaw`, which the 3-D law shares, keep the checks
and the messages). Laws (11)/(12):
:math:`u_{i0} = -K\,\nabla_{q_{i0}}\phi_i`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from numpy.typing import ArrayLike

from dualnav.navigation import finger_kernel
from dualnav.navigation.core import wrap_angle
from dualnav.navigation.finger_law import FingerLaw
from dualnav.navigation.sector import FingerMargins, FingerParams, Sector

__all__ = [
    "FingerLaw",
    "FingerMargins",
    "FingerNavigation",
    "FingerParams",
    "Sector",
]

_PI, _TWO_PI = math.pi, 2.0 * math.pi


class FingerNavigation(FingerLaw):
    r"""Planar finger navigation functions, one per fingertip (EQUATIONS.md §B.1-§B.6).

    Args:
        params: the law's parameters (``params.angle`` picks the eq. (10) variant).
        sectors: one :class:`Sector` per finger, relative to the hand.
        goals: targets :math:`q_{di} = c_{i0}` relative to the hand, in the hand frame [m],
            shape ``(n, 2)``; a target may lie outside the allowed set (§V-B runs B2, B3).
        names: finger names used in error messages (default ``"0"``, ``"1"``, ...).

    Positions passed to the methods are fingertip positions :math:`q_{i0} = q_i - q_0`
    relative to the hand, in the hand frame [m]: ``(n, 2)`` for all fingers, ``(2,)`` for one.

    With ``angle="signed"`` the allowed angles are :math:`-\pi < \theta < d_\theta`. On the
    ray opposite the sector centre (:math:`\theta = \pm\pi`, the wrap of eq. 5)
    :math:`\beta_{i03}` jumps from :math:`d_\theta + \pi` to :math:`d_\theta - \pi`: that
    side of the set is bounded by the wrap, not by a zero of :math:`G_i`, so :math:`\phi_i`
    does not tend to 1 there; a state past it is reported as an angle violation.
    """

    _dim = 2

    def __init__(
        self,
        params: FingerParams,
        sectors: Sequence[Sector],
        goals: ArrayLike,
        names: Sequence[str] | None = None,
    ) -> None:
        super().__init__(params, sectors, goals, names, Sector)
        self._signed = params.angle == "signed"
        self._center = tuple(s.center for s in self.sectors)

    def _mode(self) -> int:
        signed = self.params.angle == "signed"
        return finger_kernel.PLANAR_SIGNED if signed else finger_kernel.PLANAR_ABS

    def _angle_factor(
        self, i: int, r: list[float], rho2: float
    ) -> tuple[float, float, list[float]]:
        r""":math:`\theta_i` (eq. 5), :math:`\beta_{i03}` and its gradient (§B.3)."""
        x, y = r
        theta = wrap_angle(math.atan2(y, x) - self._center[i])
        tx, ty = (-y / rho2, x / rho2) if rho2 > 0.0 else (0.0, 0.0)
        if self._signed:
            return theta, self._half[i] - theta, [-tx, -ty]
        g = -2.0 * theta
        return theta, self._half2[i] - theta * theta, [g * tx, g * ty]

    def _angle_margin(self, i: int, theta: float) -> float:
        return self._half[i] - (theta if self._signed else abs(theta))

    def _angle_detail(self, i: int, theta: float) -> str:
        bound = "theta" if self._signed else "|theta|"
        return (
            f"theta = {math.degrees(theta):.6g} deg from the sector centre, "
            f"expected {bound} < half_angle = {math.degrees(self._half[i]):.6g} deg"
        )
