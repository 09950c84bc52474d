"""Circular obstacles in the plane (EQUATIONS.md §A.5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CircleObstacle:
    r"""A disc obstacle; its factor is :math:`\beta = \|q - c\|^2 - r^2` (§A.5).

    Attributes:
        center: centre ``(x, y)`` [m], shape ``(2,)``.
        radius: radius [m], >= 0.
    """

    center: FloatArray
    radius: float

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float)
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise InvalidParameter(
                f"obstacle center = {center.tolist()}: expected 2 finite numbers [m]"
            )
        if not (math.isfinite(self.radius) and self.radius >= 0.0):
            raise InvalidParameter(
                f"obstacle radius = {self.radius!r}: expected a finite value >= 0 [m]"
            )
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", float(self.radius))

    def factor(self, position: FloatArray, agent_radius: float = 0.0) -> float:
        r""":math:`\|q-c\|^2-(r+r_i)^2`, > 0 outside the obstacle."""
        d = np.asarray(position, dtype=float) - self.center
        return float(d @ d) - (self.radius + agent_radius) ** 2

    def factor_gradient(self, position: FloatArray) -> FloatArray:
        r""":math:`\nabla_q\beta = 2(q-c)`, shape ``(2,)``."""
        return 2.0 * (np.asarray(position, dtype=float) - self.center)

    def clearance(self, position: FloatArray) -> float:
        """Distance from ``position`` to the obstacle's boundary [m] (negative inside)."""
        return float(np.linalg.norm(np.asarray(position, dtype=float) - self.center)) - self.radius
