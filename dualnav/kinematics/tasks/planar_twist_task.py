r"""The end effector's planar twist in the work plane (EQUATIONS.md §D.1, §D.2).

Rows: ``\dot x = e_x\cdot v_H``, ``\dot y = e_y\cdot v_H`` and ``\dot\theta`` (the projected
heading rate of §D.1). A unicycle command ``(u, \omega)`` of §A.7 / §C becomes the target

.. math::  v^* = [u\cos\theta,\ u\sin\theta,\ \omega],

with ``\theta`` measured at the current configuration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import Plane, hand_state_rows, unit_vector
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tasks.hand_frame_task import HandFrameTask, WorkPlaneViews
from dualnav.kinematics.term_plan import HAND_TWIST, CompiledTerm, bind_parameters, inherits

FloatArray = NDArray[np.float64]


class PlanarTwistTask(WorkPlaneViews, HandFrameTask):
    r"""Track a planar velocity ``[\dot x, \dot y, \dot\theta]`` of a hand in the work plane.

    A pure velocity task: it holds no position reference, so its error is zero and only the
    target set by :meth:`set_unicycle_command` or :meth:`set_feedforward` drives it.

    Args:
        hand_frame: the hand frame.
        heading_axis: the heading axis ``a_H`` in the hand frame, shape ``(3,)``.
        plane: the work plane (origin set).
        position_cost: weight on the ``x, y`` rows [(m/s)^-2].
        orientation_cost: weight on the ``theta`` row [(rad/s)^-2].
    """

    def __init__(
        self,
        hand_frame: Frame,
        heading_axis: FloatArray,
        plane: Plane,
        position_cost: float = 1.0,
        orientation_cost: float = 1.0,
    ) -> None:
        super().__init__(3, [position_cost, position_cost, orientation_cost], gain=0.0)
        self.hand_frame = hand_frame
        self._heading_axis = unit_vector(heading_axis, "heading_axis")
        self._command: tuple[float, float] | None = (0.0, 0.0)
        self._command_numbers = np.array([1.0, 0.0, 0.0])  # [commanded, u, omega]
        # one array the compiled term reads (term_plan.bind_parameters; HAND_TWIST's order)
        fields = [("_cost", 3), ("_command_numbers", 3), ("_feedforward", 3), ("_heading_axis", 3)]
        self.compiled_parameters = bind_parameters(self, fields + self._plane_fields(plane))
        self._bind_plane()
        # the last measurement, keyed by the configuration's version: the controller reads
        # the hand state and the QP its rows from one evaluation per tick
        self._measured: tuple[int, FloatArray, FloatArray] = (-1, np.zeros(3), np.zeros((3, 6)))

    @property
    def heading_axis(self) -> FloatArray:
        """The heading axis ``a_H`` in the hand frame, a unit vector ``(3,)``."""
        return self._heading_axis

    @heading_axis.setter
    def heading_axis(self, axis: FloatArray) -> None:
        self._heading_axis[...] = unit_vector(axis, "heading_axis")

    def set_unicycle_command(self, u: float, omega: float) -> None:
        r"""Set the command: speed ``u`` [m/s] along the heading, turn rate ``\omega`` [rad/s]."""
        try:
            command = (float(u), float(omega))
        except (TypeError, ValueError):
            command = (math.nan, math.nan)
        if not (math.isfinite(command[0]) and math.isfinite(command[1])):
            raise InvalidParameter(
                f"unicycle command (u={u!r}, omega={omega!r}): expected finite numbers"
            )
        self._command = command
        self._command_numbers[:] = (1.0, *command)

    def set_feedforward(self, velocity: FloatArray) -> None:
        r"""Set ``[\dot x, \dot y, \dot\theta]`` [m/s, m/s, rad/s] ; replaces the command."""
        super().set_feedforward(velocity)
        self._command = None
        self._command_numbers[:] = 0.0

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The hand-twist term of :mod:`~dualnav.kinematics.term_kernel` (this class only)."""
        if not inherits(self, PlanarTwistTask, ("compute_rows", "compute_frame_rows", "_measure")):
            return None
        frame = configuration.get_frame_id(self.hand_frame)
        return CompiledTerm(
            HAND_TWIST,
            self.compiled_parameters.size,
            ints=np.array([frame], dtype=np.int64),
            masks=configuration.support_mask(frame)[None],
        )

    def compute_error(self, configuration: Configuration) -> FloatArray:
        """Zero, shape ``(3,)``: the task tracks a velocity, not a pose."""
        return np.zeros(3)

    def compute_value(self, configuration: Configuration) -> FloatArray:
        r"""The measured state ``[x, y, \theta]`` whose rate the rows are, shape ``(3,)``."""
        return self._measure(configuration)[0].copy()

    def _measure(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """``hand_state_rows`` at this configuration state, evaluated once per state."""
        version, state, rows = self._measured
        if version != configuration.version:
            state, rows = hand_state_rows(
                configuration, self.hand_frame, self.heading_axis, self.plane
            )
            self._measured = (configuration.version, state, rows)
        return state, rows

    def compute_target_velocity(self, configuration: Configuration) -> FloatArray:
        r"""``[u\cos\theta, u\sin\theta, \omega]`` at the measured ``\theta``."""
        return self.compute_frame_rows(configuration)[1]

    def compute_frame_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """The twist map of :func:`~dualnav.kinematics.hand_state_jacobian` and the target."""
        state, rows = self._measure(configuration)
        if self._command is None:
            return rows, self._feedforward.copy()
        u, omega = self._command
        theta = float(state[2])
        return rows, np.array([u * math.cos(theta), u * math.sin(theta), omega])
