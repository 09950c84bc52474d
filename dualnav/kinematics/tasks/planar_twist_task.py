r"""The end effector's planar twist in the work plane (EQUATIONS.md §D.1, §D.2).

Rows: ``\dot x = e_x\cdot v_H``, ``\dot y = e_y\cdot v_H`` and ``\dot\theta`` (the projected
heading rate of §D.1). A unicycle command ``(u, \omega)`` of §A.7 / §C becomes the target

.. math::  v^* = [u\cos\theta,\ u\sin\theta,\ \omega],

with ``\theta`` measured at the current configuration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import (
    MIN_HEADING_PROJECTION,
    Plane,
    _hand_state_into,
    hand_state_rows,
    unit_vector,
)
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tasks.hand_frame_task import HandFrameTask, WorkPlaneViews
from dualnav.kinematics.term_plan import (
    HAND_TWIST,
    CompiledTerm,
    bind_parameters,
    inherits,
    parameter_size,
)
from dualnav.kinematics.tracking import FrameIndices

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
        self._command_numbers = np.array([1.0, 0.0, 0.0])  # [commanded, u, omega]
        # one array the compiled term reads (term_plan.bind_parameters; HAND_TWIST's order)
        fields = [("_cost", 3), ("_command_numbers", 3), ("_feedforward", 3), ("_heading_axis", 3)]
        self.compiled_parameters = bind_parameters(self, fields + self._plane_fields(plane))
        self._bind_plane()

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
        numbers = self._command_numbers  # element by element: 4x cheaper than from a tuple
        numbers[0], numbers[1], numbers[2] = 1.0, command[0], command[1]

    def set_feedforward(self, velocity: FloatArray) -> None:
        r"""Set ``[\dot x, \dot y, \dot\theta]`` [m/s, m/s, rad/s] ; replaces the command."""
        super().set_feedforward(velocity)
        self._command_numbers[:] = 0.0

    @property
    def _command(self) -> tuple[float, float] | None:
        """The unicycle command ``(u, omega)``, or ``None`` when a feed-forward replaces it.

        Read from the parameters, which compiled code may also set
        (:func:`~dualnav.control.targets.hand_commands`).
        """
        numbers = self._command_numbers
        return (float(numbers[1]), float(numbers[2])) if numbers[0] != 0.0 else None

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The hand-twist term of :mod:`~dualnav.kinematics.term_kernel` (this class only)."""
        if not inherits(self, PlanarTwistTask, ("compute_rows", "compute_frame_rows", "_measure")):
            return None
        frame = configuration.get_frame_id(self.hand_frame)
        return CompiledTerm(
            HAND_TWIST,
            parameter_size(self),
            ints=np.array([frame], dtype=np.int64),
            masks=configuration.support_mask(frame)[None],
        )

    def compute_error(self, configuration: Configuration) -> FloatArray:
        """Zero, shape ``(3,)``: the task tracks a velocity, not a pose."""
        return np.zeros(3)

    def compute_value(self, configuration: Configuration) -> FloatArray:
        r"""The measured state ``[x, y, \theta]`` whose rate the rows are, shape ``(3,)``."""
        return self._measure(configuration)[0]

    def _measure(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """``hand_state_rows`` at this configuration, with the current axis and plane."""
        return hand_state_rows(configuration, self.hand_frame, self.heading_axis, self.plane)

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


@njit(cache=True)
def hand_states_into(
    placements: FloatArray, frames: NDArray[np.intp], parameters: tuple, states: FloatArray
) -> int:
    """Each hand's ``[x, y, theta]`` from its frame and its twist task's parameters.

    Args:
        placements: the frame placements, ``(nframes, 12)``.
        frames: each hand's frame index, ``(H,)``.
        parameters: each task's ``compiled_parameters`` (the term's order), ``H`` arrays.
        states: output, ``(H, 3)``.

    Returns:
        The first hand whose heading is undefined (its projected axis vanishes), or -1.
    """
    rows = np.empty((3, 6))
    for i in range(frames.shape[0]):
        p, placement = parameters[i], placements[frames[i]]
        rotation = placement[0:9].reshape((3, 3)).T  # column-major R
        norm2 = _hand_state_into(
            placement[9:12], rotation, p[9:12], p[15:18], p[18:21], p[12:15], states[i], rows
        )
        if norm2 < MIN_HEADING_PROJECTION * MIN_HEADING_PROJECTION:
            return i
    return -1


class HandStates:
    r"""The ``[x, y, \theta]`` of several twist tasks' hands, measured in one compiled call.

    The values of each task's :meth:`~PlanarTwistTask.compute_value` (which measures the
    hands one by one when a task's class changed its measurement or its commands: checked
    here, once, as :attr:`compiled`).

    Args:
        tasks: the twist tasks.
    """

    def __init__(self, tasks: Sequence[PlanarTwistTask]) -> None:
        self.tasks = tuple(tasks)
        self._frames = FrameIndices([task.hand_frame for task in self.tasks])
        self.compiled = all(
            inherits(task, PlanarTwistTask, ("compute_value", "_measure", "set_unicycle_command"))
            for task in self.tasks
        )

    def frame_ids(self, configuration: Configuration) -> NDArray[np.intp]:
        """The hands' frame indices in ``configuration``'s model, ``(H,)``."""
        return self._frames.ids(configuration)

    def measure(self, configuration: Configuration) -> FloatArray:
        """Every hand's state at ``configuration``, ``(H, 3)`` [m, m, rad].

        Raises:
            InvalidParameter: a hand's heading is undefined (the task's own error).
        """
        tasks = self.tasks
        if not tasks:
            return np.zeros((0, 3))
        if not self.compiled:
            return np.array([task.compute_value(configuration) for task in tasks]).reshape(-1, 3)
        states = np.empty((len(tasks), 3))
        undefined = hand_states_into(
            configuration.placements(),
            self._frames.ids(configuration),
            tuple(task.compiled_parameters for task in tasks),
            states,
        )
        if undefined >= 0:
            tasks[undefined].compute_value(configuration)  # raises its error
        return states
