r"""One fingertip's velocity relative to its hand (EQUATIONS.md §D.1, §D.2, §D.4).

Planar fingers (:class:`FingertipTask`): rows ``f_x, f_y, f_n`` of the relative velocity
``\dot r_H`` (§D.1), target ``[u_{j0}, 0]`` with ``u_{j0}`` from law (12) in the finger
plane and zero along the plane normal ``f_n`` (optionally pulled back to a reference
offset ``n_{ref}`` with the gain ``K``: target ``-K (r_H\cdot f_n - n_{ref})``).
3-D fingers (:class:`FingertipTask3D`): the three rows of ``\dot r_H`` in the hand frame.
Both are :class:`~dualnav.kinematics.FingertipTasks` of one fingertip; a hand with many
fingers is cheaper as one :class:`~dualnav.kinematics.FingertipTasks`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Frame
from dualnav.kinematics.fingertip_states import finger_plane_basis
from dualnav.kinematics.tasks.fingertip_tasks import FingertipTasks

FloatArray = NDArray[np.float64]


class FingertipTask(FingertipTasks):
    r"""Track a planar fingertip velocity ``u_{j0}`` in its hand's finger plane.

    Args:
        hand_frame: the hand frame.
        tip_frame: the fingertip frame.
        plane_x: finger-plane axis ``f_x`` in the hand frame, shape ``(3,)``.
        plane_y: finger-plane axis ``f_y`` in the hand frame, shape ``(3,)``.
        cost: weight on the two in-plane rows [(m/s)^-2].
        normal_cost: weight on the normal row [(m/s)^-2].
        normal_reference: reference offset ``n_{ref}`` [m] along ``f_n``; ``None``: no
            position reference (the normal target is exactly 0).
        gain: gain ``K`` [1/s] pulling the normal offset to ``n_{ref}``.
    """

    def __init__(
        self,
        hand_frame: Frame,
        tip_frame: Frame,
        plane_x: FloatArray,
        plane_y: FloatArray,
        cost: float = 1.0,
        normal_cost: float = 1.0,
        normal_reference: float | None = None,
        gain: float = 1.0,
    ) -> None:
        if normal_reference is not None and not np.isfinite(normal_reference):
            raise InvalidParameter(f"normal_reference = {normal_reference!r}: expected finite")
        self.hand_frame = hand_frame
        self.tip_frame = tip_frame
        self.basis = finger_plane_basis(plane_x, plane_y)
        self.normal_reference = normal_reference
        references = None if normal_reference is None else [[np.nan, np.nan, normal_reference]]
        super().__init__(
            [hand_frame], [tip_frame], self.basis[None], [cost, cost, normal_cost], references, gain
        )

    def set_target_velocity(self, velocity: FloatArray) -> None:
        """Set the in-plane target ``u_{j0}`` [m/s], shape ``(2,)``; the normal target is 0."""
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (2,):
            raise InvalidParameter(
                f"fingertip target velocity {velocity!r}: expected 2 numbers (finger plane)"
            )
        self.set_feedforward(np.append(velocity, 0.0))


class FingertipTask3D(FingertipTasks):
    r"""Track a 3-D fingertip velocity relative to its hand, in the hand frame (§D.4).

    A pure velocity task (error zero): the target is set with :meth:`set_feedforward`.

    Args:
        hand_frame: the hand frame.
        tip_frame: the fingertip frame.
        cost: weight on the three rows [(m/s)^-2].
    """

    def __init__(self, hand_frame: Frame, tip_frame: Frame, cost: float = 1.0) -> None:
        self.hand_frame = hand_frame
        self.tip_frame = tip_frame
        super().__init__([hand_frame], [tip_frame], None, cost, None, gain=0.0)
