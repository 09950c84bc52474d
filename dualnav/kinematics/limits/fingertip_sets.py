r"""A fingertip's allowed set relative to its hand: planar sector or 3-D cone (§B.3, §D.4).

Value objects naming the hand and fingertip frames and the set's sizes; they evaluate the
constraint functions of :mod:`~dualnav.kinematics.limits.sector_functions` (or a callable
supplied instead) and give the safety offsets of their barrier rows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import unit_vector
from dualnav.kinematics.fingertip_states import finger_plane_basis
from dualnav.kinematics.limits.sector_functions import (
    cone_sector_constraints,
    planar_sector_constraints,
)

FloatArray = NDArray[np.float64]
ConstraintFunction = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


def _check_sizes(what: str, half_angle: float, d_min: float, d_max: float) -> None:
    if not (np.isfinite(half_angle) and 0.0 < half_angle <= np.pi):
        raise InvalidParameter(f"{what}: half_angle = {half_angle!r} rad: expected (0, pi]")
    if not (np.isfinite(d_max) and 0.0 <= d_min < d_max):
        raise InvalidParameter(
            f"{what}: d_min = {d_min!r}, d_max = {d_max!r}: expected 0 <= d_min < d_max [m]"
        )


@dataclass(frozen=True)
class FingertipSector:
    """A planar fingertip's allowed set in its hand's finger plane (§B.3).

    Attributes:
        hand_frame: the hand frame.
        tip_frame: the fingertip frame.
        plane_x: finger-plane axis ``f_x`` in the hand frame, shape ``(3,)``.
        plane_y: finger-plane axis ``f_y`` in the hand frame, shape ``(3,)``.
        center: sector centre ``theta_n`` [rad].
        half_angle: ``d_theta`` [rad], in (0, pi].
        d_min: minimum distance from the hand origin [m].
        d_max: maximum distance [m].
        angle_variant: ``"abs"`` or ``"signed"`` (§B.3).
        function: optional replacement of the constraint functions, called with the
            finger-plane position ``(2,)``; returns values ``(3,)`` and gradients ``(3, 2)``.
    """

    hand_frame: str
    tip_frame: str
    plane_x: FloatArray
    plane_y: FloatArray
    center: float
    half_angle: float
    d_min: float
    d_max: float
    angle_variant: str = "abs"
    function: ConstraintFunction | None = field(default=None, compare=False)
    basis: FloatArray = field(init=False, repr=False, compare=False)
    dimension = 2  # the constrained position is (x, y) in the finger plane

    def __post_init__(self) -> None:
        _check_sizes(f"fingertip {self.tip_frame}", self.half_angle, self.d_min, self.d_max)
        if self.angle_variant not in ("abs", "signed"):
            raise InvalidParameter(
                f"angle_variant = {self.angle_variant!r}: expected 'abs' or 'signed'"
            )
        # rows f_x, f_y, f_n: hand frame -> finger plane (the position is the first two)
        object.__setattr__(self, "basis", finger_plane_basis(self.plane_x, self.plane_y))

    def evaluate(self, position: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Values ``(3,)`` and gradients ``(3, 2)`` at the finger-plane position ``(2,)``."""
        if self.function is not None:
            return self.function(position)
        values, gradients = planar_sector_constraints(
            position, self.center, self.half_angle, self.d_min, self.d_max, self.angle_variant
        )
        assert gradients is not None  # asked for
        return values, gradients


@dataclass(frozen=True)
class FingertipCone:
    """A 3-D fingertip's allowed set: a spherical shell sector about ``direction`` (§D.4).

    Attributes:
        hand_frame: the hand frame.
        tip_frame: the fingertip frame.
        direction: the nominal direction ``n_j`` in the hand frame, shape ``(3,)``.
        half_angle: cone half angle [rad], in (0, pi].
        d_min: minimum distance [m].
        d_max: maximum distance [m].
        function: optional replacement, called with the hand-frame position ``(3,)``;
            returns values ``(3,)`` and gradients ``(3, 3)``.
    """

    hand_frame: str
    tip_frame: str
    direction: FloatArray
    half_angle: float
    d_min: float
    d_max: float
    function: ConstraintFunction | None = field(default=None, compare=False)
    basis: FloatArray = field(init=False, repr=False, compare=False)
    dimension = 3  # the constrained position is r in the hand frame

    def __post_init__(self) -> None:
        _check_sizes(f"fingertip {self.tip_frame}", self.half_angle, self.d_min, self.d_max)
        object.__setattr__(self, "direction", unit_vector(self.direction, "cone direction"))
        object.__setattr__(self, "basis", np.eye(3))

    def evaluate(self, position: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Values ``(3,)`` and gradients ``(3, 3)`` at the hand-frame position ``(3,)``."""
        if self.function is not None:
            return self.function(position)
        values, gradients = cone_sector_constraints(
            position, self.direction, self.half_angle, self.d_min, self.d_max
        )
        assert gradients is not None  # asked for
        return values, gradients


def safety_offsets(tip: FingertipSector | FingertipCone, fraction: float) -> FloatArray:
    r"""Offsets ``m`` of the rows ``c_1, c_2, c_3`` of a fingertip, in the units of ``c``.

    A band of width ``\delta_d = f\,(d_{\max}-d_{\min})`` [m] inside each distance limit and
    ``\delta_\theta = f\,d_\theta`` [rad] inside the angle limit:
    ``m_1 = d_{\max}^2-(d_{\max}-\delta_d)^2``, ``m_2 = (d_{\min}+\delta_d)^2-d_{\min}^2``,
    ``m_3 = d_\theta^2-(d_\theta-\delta_\theta)^2`` (``\delta_\theta`` for the signed variant).
    """
    band = fraction * (tip.d_max - tip.d_min)
    angle = fraction * tip.half_angle
    signed = isinstance(tip, FingertipSector) and tip.angle_variant == "signed"
    return np.array(
        [
            band * (2.0 * tip.d_max - band),
            band * (2.0 * tip.d_min + band),
            angle if signed else angle * (2.0 * tip.half_angle - angle),
        ]
    )
