r"""A minimum distance between the fingertips of one hand as barrier rows (EQUATIONS.md §B.6).

§B.6 puts the spacing factor :math:`\|q_i-q_j\|^2-s^2` into each finger's navigation
function, so law (12) keeps the fingertips apart; like the sector rows of §D.3 for the
sector factors, these rows make it hold for the robot too, whatever the tracking error
(a stiff finger law, sampled at dt, can otherwise step through it). For each pair of
fingertips of one hand, in the coordinates of the law (the finger plane ``(x, y)`` for
planar fingers, the hand frame for 3-D ones):

.. math::  c_{ij} = \|r_i - r_j\|^2 - s^2 \ge 0,\qquad
    \nabla_q c_{ij} = 2\,(r_i - r_j)^T (J_i - J_j),

with :math:`r` and :math:`J` the fingertip positions relative to their hand and their
Jacobians (:class:`~dualnav.kinematics.FingertipSet`, shared with the sector rows).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.finger_constraint import FingerConstraint
from dualnav.kinematics.limits.limit import BarrierLimit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


class FingertipSpacing(BarrierLimit):
    r"""Keep pairs of fingertips at least ``s`` apart (§B.6), one row per pair.

    Args:
        fingers: the sector constraint whose fingertips (and shared fingertip set) are used.
        pairs: ``(i, j)`` indices into ``fingers.fingertips``, both of one hand.
        spacing: ``s`` [m], > 0.
        alpha: barrier rate ``\alpha`` in (0, 1].
        margin_fraction: the rows keep the pairs (to first order) ``(1 + f) s`` apart,
            offset ``m = ((1+f)^2 - 1) s^2``; the constraint stays ``c >= 0``.
    """

    name = "finger_spacing"

    def __init__(
        self,
        fingers: FingerConstraint,
        pairs: Sequence[tuple[int, int]],
        spacing: float,
        alpha: float = 0.5,
        margin_fraction: float = 0.01,
    ) -> None:
        super().__init__(alpha)
        if not (np.isfinite(spacing) and spacing > 0.0):
            raise InvalidParameter(f"fingertip spacing = {spacing!r}: expected > 0 [m]")
        if not (np.isfinite(margin_fraction) and margin_fraction >= 0.0):
            raise InvalidParameter(f"margin_fraction = {margin_fraction!r}: expected >= 0")
        tips = fingers.fingertips
        for i, j in pairs:
            if not (0 <= i < len(tips) and 0 <= j < len(tips) and i != j):
                raise InvalidParameter(
                    f"fingertip pair ({i}, {j}): expected two different indices below {len(tips)}"
                )
            if tips[i].hand_frame != tips[j].hand_frame or tips[i].dimension != tips[j].dimension:
                raise InvalidParameter(
                    f"fingertip pair {tips[i].tip_frame} - {tips[j].tip_frame}: expected two "
                    "fingertips of one hand"
                )
        self.fingers = fingers
        self.spacing = float(spacing)
        self._first: IntArray = np.array([i for i, _ in pairs], dtype=np.intp)
        self._second: IntArray = np.array([j for _, j in pairs], dtype=np.intp)
        # the law's coordinates: (x, y) in the finger plane, or the hand frame's three
        self._mask = np.array(
            [[1.0, 1.0, 1.0 if tips[i].dimension == 3 else 0.0] for i, _ in pairs]
        )
        self.offsets = np.full(len(pairs), ((1.0 + margin_fraction) ** 2 - 1.0) * self.spacing**2)
        self._names = tuple(
            f"{self.name}: {tips[i].tip_frame} - {tips[j].tip_frame}" for i, j in pairs
        )

    def margin_names(self) -> tuple[str, ...]:
        """One name per pair."""
        return self._names

    def _offsets(self, configuration: Configuration) -> FloatArray:
        positions = self.fingers.fingertip_set.positions(configuration)
        return (positions[self._first] - positions[self._second]) * self._mask

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        r"""``\|r_i - r_j\|^2 - s^2`` [m^2] per pair, shape ``(P,)``."""
        if not self._names:
            return np.zeros(0)
        offsets = self._offsets(configuration)
        return np.einsum("ij,ij->i", offsets, offsets) - self.spacing**2

    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        """Gradients of the margins, shape ``(P, nv)``."""
        return self.compute_margins_and_jacobian(configuration)[1]

    def compute_margins_and_jacobian(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray]:
        """The margins and their gradients from one reading of the fingertips."""
        if not self._names:
            return np.zeros(0), np.zeros((0, configuration.nv))
        offsets = self._offsets(configuration)
        jacobians = self.fingers.fingertip_set.jacobians(configuration)  # (N, 3, nv)
        relative = jacobians[self._first] - jacobians[self._second]
        gradients = 2.0 * np.einsum("pk,pkv->pv", offsets, relative)
        return np.einsum("ij,ij->i", offsets, offsets) - self.spacing**2, gradients
