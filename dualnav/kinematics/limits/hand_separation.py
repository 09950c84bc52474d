r"""A minimum distance between two hands as one barrier row (EQUATIONS.md §D.3).

.. math::  c = \|p_{H_1}-p_{H_2}\|^2 - d_{sep}^2 \ge 0,\qquad
    \nabla_q c = 2\,(p_{H_1}-p_{H_2})^T\big(J^v_{H_1}-J^v_{H_2}\big).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.limits.limit import BarrierLimit
from dualnav.kinematics.tracking import FrameIndices

FloatArray = NDArray[np.float64]


class HandSeparation(BarrierLimit):
    r"""Keep two hand frames at least ``d_{sep}`` apart.

    Args:
        first_frame: frame of the first hand.
        second_frame: frame of the second hand.
        distance: ``d_{sep}`` [m], > 0.
        alpha: barrier rate ``\alpha`` in (0, 1].
        margin_fraction: the row keeps the hands (to first order) ``(1 + f) d_{sep}`` apart,
            offset ``m = ((1+f)^2 - 1)\,d_{sep}^2``; the constraint stays ``c >= 0``.
    """

    name = "hand_separation"

    def __init__(
        self,
        first_frame: Frame,
        second_frame: Frame,
        distance: float,
        alpha: float = 0.5,
        margin_fraction: float = 0.01,
    ) -> None:
        super().__init__(alpha)
        if not (np.isfinite(distance) and distance > 0.0):
            raise InvalidParameter(f"hand separation distance = {distance!r}: expected > 0 [m]")
        self.first_frame = first_frame
        self.second_frame = second_frame
        self.distance = float(distance)
        if not (np.isfinite(margin_fraction) and margin_fraction >= 0.0):
            raise InvalidParameter(f"margin_fraction = {margin_fraction!r}: expected >= 0")
        self.offsets = np.array([((1.0 + margin_fraction) ** 2 - 1.0) * self.distance**2])
        self._names = (f"{self.name}: {first_frame} - {second_frame}",)
        self._frames = FrameIndices([first_frame, second_frame])

    def margin_names(self) -> tuple[str, ...]:
        """One name: the hand pair."""
        return self._names

    def _offset(self, configuration: Configuration) -> FloatArray:
        positions = configuration.placements()[self._frames.ids(configuration), 9:]
        return positions[0] - positions[1]

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        r"""``[\|p_1 - p_2\|^2 - d_{sep}^2]`` [m^2], shape ``(1,)``."""
        offset = self._offset(configuration)
        return np.array([offset @ offset - self.distance**2])

    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        """Gradient of the margin, shape ``(1, nv)``."""
        return self.compute_margins_and_jacobian(configuration)[1]

    def compute_margins_and_jacobian(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray]:
        """The margin and its gradient from one reading of the two hands."""
        offset = self._offset(configuration)
        first, second = self.first_frame, self.second_frame
        linear = configuration.frame_jacobian(first)[:3] - configuration.frame_jacobian(second)[:3]
        gradient = (offset + offset) @ linear
        return np.array([offset @ offset - self.distance**2]), gradient[None, :]
