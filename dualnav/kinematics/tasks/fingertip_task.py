r"""A fingertip's velocity relative to its hand (EQUATIONS.md §D.1, §D.2, §D.4).

Planar fingers (:class:`FingertipTask`): rows ``f_x, f_y, f_n`` of the relative velocity
``\dot r_H`` (§D.1), target ``[u_{j0}, 0]`` with ``u_{j0}`` from law (12) in the finger
plane and zero along the plane normal ``f_n`` (optionally pulled back to a reference
offset ``n_{ref}`` with the gain ``K``: target ``-K (r_H\cdot f_n - n_{ref})``).
3-D fingers (:class:`FingertipTask3D`): the three rows of ``\dot r_H`` in the hand frame.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.fingertip_states import (
    finger_plane_basis,
    fingertip_jacobian,
    fingertip_position,
)
from dualnav.kinematics.tasks.task import Task

FloatArray = NDArray[np.float64]


class FingertipTask(Task):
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
        super().__init__(3, [cost, cost, normal_cost], gain=gain)
        self.hand_frame = hand_frame
        self.tip_frame = tip_frame
        self.basis = finger_plane_basis(plane_x, plane_y)
        if normal_reference is not None and not np.isfinite(normal_reference):
            raise InvalidParameter(f"normal_reference = {normal_reference!r}: expected finite")
        self.normal_reference = normal_reference

    def set_target_velocity(self, velocity: FloatArray) -> None:
        """Set the in-plane target ``u_{j0}`` [m/s], shape ``(2,)``; the normal target is 0."""
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (2,):
            raise InvalidParameter(
                f"fingertip target velocity {velocity!r}: expected 2 numbers (finger plane)"
            )
        self.set_feedforward(np.append(velocity, 0.0))

    def compute_value(self, configuration: Configuration) -> FloatArray:
        r"""``[r_H\cdot f_x,\ r_H\cdot f_y,\ r_H\cdot f_n]`` [m], shape ``(3,)``."""
        return self.basis @ fingertip_position(configuration, self.hand_frame, self.tip_frame)

    def compute_error(self, configuration: Configuration) -> FloatArray:
        """``[0, 0, r_H . f_n - n_ref]`` (all zero without a normal reference), ``(3,)``."""
        error = np.zeros(3)
        if self.normal_reference is not None:
            error[2] = self.compute_value(configuration)[2] - self.normal_reference
        return error

    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        """Rows ``f_x, f_y, f_n`` of the relative fingertip Jacobian, shape ``(3, nv)``."""
        return self.basis @ fingertip_jacobian(configuration, self.hand_frame, self.tip_frame)


class FingertipTask3D(Task):
    r"""Track a 3-D fingertip velocity relative to its hand, in the hand frame (§D.4).

    A pure velocity task (error zero): the target is set with :meth:`set_feedforward`.

    Args:
        hand_frame: the hand frame.
        tip_frame: the fingertip frame.
        cost: weight on the three rows [(m/s)^-2].
    """

    def __init__(self, hand_frame: Frame, tip_frame: Frame, cost: float = 1.0) -> None:
        super().__init__(3, cost, gain=0.0)
        self.hand_frame = hand_frame
        self.tip_frame = tip_frame

    def compute_value(self, configuration: Configuration) -> FloatArray:
        """``r_H = R_H^T (p_j - p_H)`` [m], shape ``(3,)``."""
        return fingertip_position(configuration, self.hand_frame, self.tip_frame)

    def compute_error(self, configuration: Configuration) -> FloatArray:
        """Zero, shape ``(3,)``: the task tracks a velocity, not a position."""
        return np.zeros(3)

    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        """The relative fingertip Jacobian in the hand frame, shape ``(3, nv)``."""
        return fingertip_jacobian(configuration, self.hand_frame, self.tip_frame)
