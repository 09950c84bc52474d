r"""Value objects of the finger law: allowed sets, parameters and margins (EQUATIONS.md §B, §D.4).

A fingertip :math:`i` must stay in an allowed set relative to its hand (§B.3):

* planar (:class:`Sector`): the annular wedge
  :math:`d_{\min} < \rho < d_{\max}`, :math:`|\theta| < d_\theta` (or :math:`\theta < d_\theta`
  for the signed variant), with :math:`\theta = \langle\operatorname{atan2}(y, x) -
  \theta_n\rangle` (eq. 5, hand at the origin with :math:`\theta_0 = 0`, §D.1);
* 3-D (:class:`ConeSector`): the spherical shell :math:`d_{\min} < \rho < d_{\max}` cut by the
  cone :math:`\theta < d_\theta` about a nominal direction :math:`n`, with
  :math:`\theta = \operatorname{atan2}(\|r \times n\|, r \cdot n)` (§D.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter

FloatArray = NDArray[np.float64]

ANGLE_VARIANTS = ("abs", "signed")


def _check_shell(half_angle: float, d_min: float, d_max: float) -> None:
    """Validate the angle and distance limits shared by both allowed sets."""
    if not (math.isfinite(half_angle) and 0.0 < half_angle < math.pi):
        raise InvalidParameter(
            f"sector half_angle = {half_angle!r} rad: expected a value in (0, pi)"
        )
    if not (math.isfinite(d_min) and d_min >= 0.0):
        raise InvalidParameter(f"sector d_min = {d_min!r} m: expected a finite value >= 0")
    if not (math.isfinite(d_max) and d_max > d_min):
        raise InvalidParameter(
            f"sector d_max = {d_max!r} m: expected a finite value > d_min = {d_min!r} m"
        )


def _as_float(value: object, name: str) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{name} = {value!r}: expected a number") from exc


@dataclass(frozen=True)
class Sector:
    r"""A planar allowed set relative to the hand (EQUATIONS.md §B.2, §B.3).

    Attributes:
        center: sector centre :math:`\theta_n` relative to the hand heading [rad], finite.
        half_angle: :math:`d_\theta` [rad], in (0, pi).
        d_min: minimum distance to the hand [m], >= 0.
        d_max: maximum distance to the hand [m], > ``d_min``.
    """

    center: float
    half_angle: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        for name in ("center", "half_angle", "d_min", "d_max"):
            object.__setattr__(self, name, _as_float(getattr(self, name), f"sector {name}"))
        if not math.isfinite(self.center):
            raise InvalidParameter(f"sector center = {self.center!r} rad: expected a finite angle")
        _check_shell(self.half_angle, self.d_min, self.d_max)

    @classmethod
    def from_degrees(
        cls, center_deg: float, half_angle_deg: float, d_min: float, d_max: float
    ) -> Sector:
        """Build a sector from angles in degrees (the scenario files' unit) and distances [m]."""
        return cls(
            math.radians(_as_float(center_deg, "sector center_deg")),
            math.radians(_as_float(half_angle_deg, "sector half_angle_deg")),
            d_min,
            d_max,
        )


@dataclass(frozen=True, eq=False)  # an array field has no ==; compare by identity
class ConeSector:
    r"""A 3-D allowed set relative to the hand: a shell cut by a cone (EQUATIONS.md §D.4).

    Attributes:
        direction: the nominal direction :math:`n` in the hand frame, shape ``(3,)``;
            normalised here (a zero vector is rejected).
        half_angle: cone half angle :math:`d_\theta` [rad], in (0, pi).
        d_min: minimum distance to the hand [m], >= 0.
        d_max: maximum distance to the hand [m], > ``d_min``.
    """

    direction: FloatArray
    half_angle: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        try:
            direction = np.array(self.direction, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter(
                f"cone direction = {self.direction!r}: expected 3 finite numbers"
            ) from exc
        if direction.shape != (3,) or not np.all(np.isfinite(direction)):
            raise InvalidParameter(
                f"cone direction = {direction.tolist()}: expected 3 finite numbers"
            )
        norm = float(np.linalg.norm(direction))
        if not norm > 0.0:
            raise InvalidParameter(
                f"cone direction = {direction.tolist()}: expected a non-zero vector"
            )
        direction = direction / norm
        direction.setflags(write=False)
        object.__setattr__(self, "direction", direction)
        for name in ("half_angle", "d_min", "d_max"):
            object.__setattr__(self, name, _as_float(getattr(self, name), f"cone {name}"))
        _check_shell(self.half_angle, self.d_min, self.d_max)

    @classmethod
    def from_degrees(
        cls, direction: FloatArray, half_angle_deg: float, d_min: float, d_max: float
    ) -> ConeSector:
        """Build a cone sector with its half angle in degrees."""
        return cls(
            direction, math.radians(_as_float(half_angle_deg, "cone half_angle_deg")), d_min, d_max
        )


@dataclass(frozen=True)
class FingerParams:
    r"""Parameters of the finger law (EQUATIONS.md §B.1, §B.4, §B.6; defaults §E).

    Attributes:
        k: exponent of eq. (4), > 1 (not given by the paper; 2 or 4 used in §V-B).
        K: gain of laws (11)/(12) [m²/s per unit of :math:`\nabla\phi`], > 0.
        angle: ``"abs"`` for :math:`\beta_3 = d_\theta^2 - \theta^2` (two-sided) or
            ``"signed"`` for :math:`\beta_3 = d_\theta - \theta` (one-sided), §B.3.
        spacing: fingertip spacing :math:`s` [m] of §B.6, > 0, or ``None`` (off).
    """

    k: float = 2.0
    K: float = 1e-3
    angle: str = "abs"
    spacing: float | None = None

    def __post_init__(self) -> None:
        k = _as_float(self.k, "finger parameter k")
        if not (math.isfinite(k) and k > 1.0):
            raise InvalidParameter(f"finger parameter k = {self.k!r}: expected a finite value > 1")
        gain = _as_float(self.K, "finger parameter K")
        if not (math.isfinite(gain) and gain > 0.0):
            raise InvalidParameter(f"finger parameter K = {self.K!r}: expected a finite value > 0")
        if self.angle not in ANGLE_VARIANTS:
            raise InvalidParameter(
                f"finger parameter angle = {self.angle!r}: expected one of {ANGLE_VARIANTS}"
            )
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "K", gain)
        if self.spacing is not None:
            spacing = _as_float(self.spacing, "finger parameter spacing")
            if not (math.isfinite(spacing) and spacing > 0.0):
                raise InvalidParameter(
                    f"finger parameter spacing = {self.spacing!r} m: "
                    "expected a finite value > 0, or None (off)"
                )
            object.__setattr__(self, "spacing", spacing)


@dataclass(frozen=True)
class FingerMargins:
    """Distances of a fingertip to the bounds of its allowed set (positive inside).

    Attributes:
        d_max: ``d_max - rho`` [m].
        d_min: ``rho - d_min`` [m].
        angle: ``half_angle - |theta|`` (abs, and the 3-D cone angle) or
            ``half_angle - theta`` (signed) [rad].
    """

    d_max: float
    d_min: float
    angle: float
