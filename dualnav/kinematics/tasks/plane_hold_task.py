r"""Hold a hand in its work plane: height and tilt at reference values (EQUATIONS.md §D.2).

Rows ``[z, \tau_x, \tau_y]`` of :func:`~dualnav.kinematics.agent_states.out_of_plane_state`;
the target rate is ``-K\,(z - z_{ref},\ \tau_x,\ \tau_y)``, so the hand returns to its
reference height and tilt with the proportional gain ``K`` and has zero target velocity
out of the plane otherwise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import (
    Plane,
    out_of_plane_rows,
    plane_axes,
    plane_normal_in_hand,
    unit_vector,
)
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tasks.hand_frame_task import HandFrameTask, WorkPlaneViews
from dualnav.kinematics.term_plan import (
    PLANE_HOLD,
    CompiledTerm,
    bind_parameters,
    inherits,
    number,
    parameter_size,
)

FloatArray = NDArray[np.float64]


class PlaneHoldTask(WorkPlaneViews, HandFrameTask):
    r"""Keep a hand's height and tilt at reference values.

    Args:
        hand_frame: the hand frame.
        plane: the work plane (origin set).
        height: reference height ``z_{ref} = (p_H - o_w)\cdot e_z`` [m].
        normal_in_hand: reference ``b_{ref} = R_H^T e_z`` (the plane normal seen from the
            hand at the reference tilt), shape ``(3,)``.
        height_cost: weight on the height row [(m/s)^-2].
        tilt_cost: weight on the two tilt rows [(rad/s)^-2].
        gain: proportional gain ``K`` [1/s].
    """

    def __init__(
        self,
        hand_frame: Frame,
        plane: Plane,
        height: float,
        normal_in_hand: FloatArray,
        height_cost: float = 1.0,
        tilt_cost: float = 1.0,
        gain: float = 1.0,
    ) -> None:
        super().__init__(3, [height_cost, tilt_cost, tilt_cost], gain=gain)
        if not np.isfinite(height):
            raise InvalidParameter(f"height = {height!r}: expected a finite value [m]")
        self.hand_frame = hand_frame
        self._height = np.array([float(height)])
        self._normal_in_hand = unit_vector(normal_in_hand, "normal_in_hand")
        # one array the compiled term reads (term_plan.bind_parameters; PLANE_HOLD's order)
        fields = [("_cost", 3), ("_feedforward", 3), ("_gain", 1), ("_height", 1)]
        fields += self._plane_fields(plane) + [("_normal_in_hand", 3)]
        self.compiled_parameters = bind_parameters(self, fields)
        self._bind_plane()

    @property
    def height(self) -> float:
        """The reference height ``z_{ref}`` [m]."""
        return float(self._height[0])

    @height.setter
    def height(self, height: float) -> None:
        value = number(height)
        if not np.isfinite(value):
            raise InvalidParameter(f"height = {height!r}: expected a finite value [m]")
        self._height[0] = value

    @property
    def normal_in_hand(self) -> FloatArray:
        """The reference ``b_{ref}``, a unit vector ``(3,)`` in the hand frame."""
        return self._normal_in_hand

    @normal_in_hand.setter
    def normal_in_hand(self, normal: FloatArray) -> None:
        self._normal_in_hand[...] = unit_vector(normal, "normal_in_hand")

    @classmethod
    def from_configuration(
        cls, configuration: Configuration, hand_frame: Frame, plane: Plane, **kwargs: float
    ) -> PlaneHoldTask:
        """A task holding the hand's current height and tilt (the start values)."""
        origin, _, _, ez = plane_axes(plane)
        height = float((configuration.get_frame_position(hand_frame) - origin) @ ez)
        normal = plane_normal_in_hand(configuration, hand_frame, plane)
        return cls(hand_frame, plane, height, normal, **kwargs)

    def compute_value(self, configuration: Configuration) -> FloatArray:
        r"""The measured ``[z, \tau_x, \tau_y]``, shape ``(3,)``."""
        return out_of_plane_rows(configuration, self.hand_frame, self.plane, self.normal_in_hand)[0]

    def compute_error(self, configuration: Configuration) -> FloatArray:
        r"""``[z - z_{ref}, \tau_x, \tau_y]`` [m, rad, rad], shape ``(3,)``."""
        value = self.compute_value(configuration)
        value[0] -= self.height
        return value

    def compute_frame_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        r"""The map of :func:`~dualnav.kinematics.out_of_plane_jacobian`; ``v^{ff} - K e``."""
        value, rows = out_of_plane_rows(
            configuration, self.hand_frame, self.plane, self.normal_in_hand
        )
        value[0] -= self.height
        return rows, self._feedforward - self.gain * value

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The plane-hold term of :mod:`~dualnav.kinematics.term_kernel` (this class only)."""
        if not inherits(self, PlaneHoldTask, ("compute_rows", "compute_frame_rows")):
            return None
        frame = configuration.get_frame_id(self.hand_frame)
        return CompiledTerm(
            PLANE_HOLD,
            parameter_size(self),
            ints=np.array([frame], dtype=np.int64),
            masks=configuration.support_mask(frame)[None],
        )
