r"""Fingertip distance and sector constraints as barrier rows (EQUATIONS.md §B.3, §D.3, §D.4).

For every fingertip ``j`` and each constraint ``c_k \ge 0`` of its allowed set (``c_1``:
``d_{\max}``, ``c_2``: ``d_{\min}``, ``c_3``: the sector angle), one row

.. math::  -\nabla_q c_k\,\dot q \le \alpha\,(c_k(q) - m_k)/\Delta t,\qquad
    \nabla_q c_k = \nabla_{p} c_k\;J_p ,

where ``p`` is the fingertip position relative to its hand (finger-plane coordinates
``(2,)`` for planar fingers, hand-frame position ``(3,)`` for 3-D fingers), ``J_p`` its
Jacobian (§D.1) and ``m_k`` the safety offset of
:func:`~dualnav.kinematics.limits.fingertip_sets.safety_offsets`. The functions ``c(p)`` are
those of :mod:`~dualnav.kinematics.limits.sector_functions`, or any callable
``function(p) -> (values (3,), gradients (3, dim p))``, e.g.
``lambda p: navigation.constraints(i, p)`` of :mod:`dualnav.navigation.fingers`.

All fingertips are evaluated together: one batched call of the sector functions per kind,
and the chain rule ``\nabla_p c\;B\,R_H^T\,(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H)``
(``B`` the finger-plane basis) as batched matrix products.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.fingertip_sets import (
    FingertipCone,
    FingertipSector,
    safety_offsets,
)
from dualnav.kinematics.limits.limit import BarrierLimit
from dualnav.kinematics.limits.sector_functions import (
    cone_sector_constraints,
    planar_sector_constraints,
)

FloatArray = NDArray[np.float64]
CONSTRAINT_LABELS = ("d_max", "d_min", "angle")


class FingerConstraint(BarrierLimit):
    r"""Barrier rows keeping every fingertip inside its allowed set.

    Args:
        fingertips: the fingertips and their sets.
        alpha: barrier rate ``\alpha`` in (0, 1].
        margin_fraction: ``f`` in [0, 0.5): the rows keep the fingertip (to first order) a
            fraction ``f`` of the radial width and of the half angle inside its set (see
            :func:`safety_offsets`); the constraints themselves stay the exact ``c >= 0``.
    """

    name = "fingers"

    def __init__(
        self,
        fingertips: Sequence[FingertipSector | FingertipCone],
        alpha: float = 0.5,
        margin_fraction: float = 0.01,
    ) -> None:
        super().__init__(alpha)
        if not (np.isfinite(margin_fraction) and 0.0 <= margin_fraction < 0.5):
            raise InvalidParameter(
                f"margin_fraction = {margin_fraction!r}: expected a value in [0, 0.5)"
            )
        self.fingertips = tuple(fingertips)
        self.margin_fraction = float(margin_fraction)
        self.offsets = np.concatenate(
            [safety_offsets(tip, margin_fraction) for tip in self.fingertips] or [np.zeros(0)]
        )
        self._names = tuple(
            f"{self.name}: {tip.tip_frame} {label}"
            for tip in self.fingertips
            for label in CONSTRAINT_LABELS
        )
        tips = self.fingertips
        self._basis = np.array([tip.basis for tip in tips]).reshape(len(tips), 3, 3)
        self._groups = []  # (indices, kind, parameters) of the batched kinds
        for kind, select in (
            ("abs", lambda t: isinstance(t, FingertipSector) and t.angle_variant == "abs"),
            ("signed", lambda t: isinstance(t, FingertipSector) and t.angle_variant == "signed"),
            ("cone", lambda t: isinstance(t, FingertipCone)),
        ):
            index = np.array(
                [i for i, t in enumerate(tips) if t.function is None and select(t)], dtype=int
            )
            if index.size:
                chosen = [tips[i] for i in index]
                shared = {key: np.array([getattr(t, key) for t in chosen])
                          for key in ("half_angle", "d_min", "d_max")}
                if kind == "cone":
                    shared["direction"] = np.array([t.direction for t in chosen])
                else:
                    shared["center"] = np.array([t.center for t in chosen])
                self._groups.append((index, kind, shared))
        self._custom = [i for i, t in enumerate(tips) if t.function is not None]

    @classmethod
    def from_hands(
        cls, hands: Sequence[Any], alpha: float = 0.5, margin_fraction: float = 0.01
    ) -> FingerConstraint:
        """Build from :class:`~dualnav.robot_models.description.HandDescription` objects."""
        tips: list[FingertipSector | FingertipCone] = []
        for hand in hands:
            fx, fy = hand.finger_plane_x, hand.finger_plane_y
            for finger in hand.fingers:
                sector = finger.sector
                center = np.radians(sector.center_deg)
                half = np.radians(sector.half_angle_deg)
                frame, tip = hand.frame, finger.tip_frame
                limits = (half, sector.d_min, sector.d_max)
                if hand.finger_model == "3d":
                    direction = finger.direction
                    if direction is None:
                        direction = np.cos(center) * fx + np.sin(center) * fy
                    tips.append(FingertipCone(frame, tip, direction, *limits))
                else:
                    tips.append(FingertipSector(frame, tip, fx, fy, center, *limits))
        return cls(tips, alpha=alpha, margin_fraction=margin_fraction)

    def margin_names(self) -> tuple[str, ...]:
        """``"fingers: <tip> d_max"``, ``... d_min``, ``... angle`` for each fingertip."""
        return self._names

    def compute_positions(self, configuration: Configuration) -> FloatArray:
        """Each fingertip's position in its hand's frame rotated to ``[f_x; f_y; f_n]``, ``(n, 3)``.

        For planar fingers the first two columns are the finger-plane position ``q_{j0}``;
        for 3-D fingers the rows are the hand-frame positions ``r_H``.
        """
        return self._relative(configuration)[0]

    def _relative(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        count = len(self.fingertips)
        hand_rotations = np.empty((count, 3, 3))
        offsets = np.empty((count, 3))
        for i, tip in enumerate(self.fingertips):
            hand_position, hand_rotation = configuration.get_frame_placement(tip.hand_frame)
            hand_rotations[i] = hand_rotation
            offsets[i] = configuration.get_frame_position(tip.tip_frame) - hand_position
        to_local = self._basis @ hand_rotations.transpose(0, 2, 1)  # world -> [f_x; f_y; f_n]
        return np.einsum("nij,nj->ni", to_local, offsets), to_local, offsets

    def _evaluate(
        self, configuration: Configuration, jacobian: bool
    ) -> tuple[FloatArray, FloatArray]:
        count = len(self.fingertips)
        local, to_local, offsets = self._relative(configuration)
        values = np.empty((count, 3))
        gradients = np.zeros((count, 3, 3))  # w.r.t. the local position (planar: 2 columns)
        for index, kind, shared in self._groups:
            if kind == "cone":
                value, gradient = cone_sector_constraints(local[index], **shared)
                gradients[index] = gradient
            else:
                value, gradient = planar_sector_constraints(local[index, :2], **shared,
                                                            angle_variant=kind)
                gradients[index, :, :2] = gradient
            values[index] = value
        for i in self._custom:
            tip = self.fingertips[i]
            function = tip.function
            assert function is not None  # _custom holds exactly the tips with a function
            value, gradient = function(local[i, : tip.dimension])
            value, gradient = np.asarray(value, dtype=float), np.asarray(gradient, dtype=float)
            if value.shape != (3,) or gradient.shape != (3, tip.dimension):
                raise InvalidParameter(
                    f"constraint function of {tip.tip_frame} returned shapes {value.shape}, "
                    f"{gradient.shape}: expected (3,) and (3, {tip.dimension})"
                )
            values[i] = value
            gradients[i, :, : tip.dimension] = gradient
        if not jacobian:
            return values.reshape(-1), np.zeros((0, configuration.nv))
        nv = configuration.nv
        hand = np.empty((count, 6, nv))
        tip_linear = np.empty((count, 3, nv))
        for i, tip in enumerate(self.fingertips):
            hand[i] = configuration.get_frame_jacobian(tip.hand_frame)
            tip_linear[i] = configuration.get_frame_jacobian(tip.tip_frame)[:3]
        angular = hand[:, 3:]
        o0, o1, o2 = (offsets[:, k, None] for k in range(3))
        in_world = tip_linear - hand[:, :3]  # + [offset]x J^w of the hand
        in_world[:, 0] += o1 * angular[:, 2] - o2 * angular[:, 1]
        in_world[:, 1] += o2 * angular[:, 0] - o0 * angular[:, 2]
        in_world[:, 2] += o0 * angular[:, 1] - o1 * angular[:, 0]
        chain = gradients @ to_local  # (n, 3, 3): d c / d (world offset)
        return values.reshape(-1), (chain @ in_world).reshape(3 * count, nv)

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """The values ``c_1, c_2, c_3`` of every fingertip, shape ``(3 n,)``."""
        return self._evaluate(configuration, jacobian=False)[0]

    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        r"""``\nabla_q c`` of every fingertip constraint, shape ``(3 n, nv)``."""
        return self._evaluate(configuration, jacobian=True)[1]

    def compute_margins_and_jacobian(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray]:
        """Both at once (one evaluation of each fingertip)."""
        return self._evaluate(configuration, jacobian=True)
