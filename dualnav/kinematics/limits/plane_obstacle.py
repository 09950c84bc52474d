r"""Hands outside circular obstacles of the work plane, as barrier rows (§A.5, §D.3).

The navigation function keeps a hand *agent* out of an obstacle only as well as the QP
tracks the law's twist. This limit makes the same set a hard constraint of the QP, like the
fingertip sectors: for each (hand, obstacle) pair,

.. math::

    c = \|q_{xy} - c_o\|^2 - (r_o + r_H)^2 \ge 0, \qquad
    q_{xy} = [e_x, e_y]^T (p_H - o_w),\qquad \nabla_q c = 2 (q_{xy} - c_o)^T [e_x, e_y]^T J^v_H .
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.limit import BarrierLimit

FloatArray = NDArray[np.float64]


class PlaneObstacleLimit(BarrierLimit):
    """Keep hand frames outside discs of the work plane.

    Args:
        hand_frames: the hand frames.
        plane_origin: ``o_w`` [m], shape ``(3,)``.
        plane_x: ``e_x``, shape ``(3,)``.
        plane_y: ``e_y``, shape ``(3,)``.
        centers: obstacle centres in the plane [m], shape ``(n, 2)``.
        radii: obstacle radii [m], shape ``(n,)``.
        hand_radius: radius ``r_H`` added to each obstacle [m], >= 0.
        alpha: barrier rate in (0, 1].
        margin_fraction: the rows keep ``(1 + f) (r_o + r_H)`` to first order.
    """

    name = "plane_obstacles"

    def __init__(
        self,
        hand_frames: Sequence[str],
        plane_origin: FloatArray,
        plane_x: FloatArray,
        plane_y: FloatArray,
        centers: FloatArray,
        radii: FloatArray,
        hand_radius: float = 0.0,
        alpha: float = 0.5,
        margin_fraction: float = 0.02,
    ) -> None:
        super().__init__(alpha)
        centers = np.asarray(centers, dtype=float).reshape(-1, 2)
        radii = np.asarray(radii, dtype=float).reshape(-1)
        if radii.shape != (centers.shape[0],) or np.any(radii < 0) or hand_radius < 0:
            raise InvalidParameter("obstacle radii must be >= 0, one per centre")
        self.hand_frames = tuple(hand_frames)
        self.origin = np.asarray(plane_origin, dtype=float)
        self.axes = np.stack([np.asarray(plane_x, float), np.asarray(plane_y, float)])  # (2, 3)
        self.centers = centers
        reach = radii + hand_radius
        self._reach2 = np.tile(reach**2, len(self.hand_frames))
        self.offsets = np.tile(
            ((1.0 + margin_fraction) ** 2 - 1.0) * reach**2, len(self.hand_frames)
        )
        self._names = tuple(
            f"{self.name}: {h} - obstacle {k}" for h in self.hand_frames for k in range(len(radii))
        )

    def margin_names(self) -> tuple[str, ...]:
        """``plane_obstacles: <hand> - obstacle <k>`` for each pair."""
        return self._names

    def _offsets(self, configuration: Configuration) -> FloatArray:
        rows = []
        for frame in self.hand_frames:
            xy = self.axes @ (configuration.get_frame_position(frame) - self.origin)
            rows.append(xy[None, :] - self.centers)
        return np.concatenate(rows) if rows else np.zeros((0, 2))

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        r"""``\|q_{xy}-c_o\|^2-(r_o+r_H)^2`` [m^2] for every pair, shape ``(H n,)``."""
        d = self._offsets(configuration)
        return np.einsum("ij,ij->i", d, d) - self._reach2

    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        """``2 d^T [e_x; e_y] J^v_H`` for every pair, shape ``(H n, nv)``."""
        d = self._offsets(configuration)
        n = self.centers.shape[0]
        rows = []
        for h, frame in enumerate(self.hand_frames):
            planar = self.axes @ configuration.get_frame_jacobian(frame)[:3]  # (2, nv)
            rows.append(2.0 * d[h * n : (h + 1) * n] @ planar)
        return np.concatenate(rows) if rows else np.zeros((0, configuration.nv))
