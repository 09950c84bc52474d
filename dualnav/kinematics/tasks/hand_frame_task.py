r"""Tasks on one hand frame's twist, evaluated for several hands at once (EQUATIONS.md §D.2).

A :class:`HandFrameTask` gives its rows as a map ``M`` ``(k, 6)`` of the hand's world-aligned
twist ``[v_H; \omega_H]``: its Jacobian is ``M [J^v_H; J^\omega_H]``, with the frame
Jacobian built from the joint Jacobians of the update (see
:mod:`~dualnav.kinematics.configuration`),

.. math::  J^v_H = \big(J^v_O - [p_H]_\times J^\omega\big)\,S_H,\qquad
    J^\omega_H = J^\omega S_H ,

in one compiled pass (:func:`frame_map_rows`) that never forms ``J_H``. Consecutive such
tasks in the QP (each hand's planar twist and height/tilt hold) are evaluated in one call
(:class:`HandFrameTaskGroup`).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import Plane, PlaneAxes, plane_axes
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tasks.task import Task, TaskGroup
from dualnav.kinematics.term_plan import BoundParameters
from dualnav.kinematics.tracking import FrameIndices

FloatArray = NDArray[np.float64]


@njit(cache=True)
def frame_map_rows(
    maps: FloatArray,
    frames: NDArray[np.int64],
    masks: FloatArray,
    joint: FloatArray,
    placements: FloatArray,
    out: FloatArray,
) -> None:
    r"""``M_t [J^v_t; J^\omega_t]`` of every task ``t``, stacked into ``out``.

    Args:
        maps: each task's map ``M_t`` of its frame's twist, ``(T, k, 6)``.
        frames: each task's frame index, ``(T,)``.
        masks: each task's ``S_t`` (1 on the joints that move its frame), ``(T, nv)``.
        joint: the joint Jacobians ``[J^v_O; J^\omega]`` in the world frame, ``(6, nv)``.
        placements: every frame's ``[R (column-major), p]``, ``(nframes, 12)``: the frame
            positions ``p_t`` [m] are read from it.
        out: output, ``(T k, nv)``.
    """
    count, k = maps.shape[0], maps.shape[1]
    nv = joint.shape[1]
    for t in range(count):
        frame = frames[t]
        px, py, pz = placements[frame, 9], placements[frame, 10], placements[frame, 11]
        first = t * k
        for j in range(nv):
            if masks[t, j] == 0.0:
                for r in range(k):
                    out[first + r, j] = 0.0
                continue
            wx, wy, wz = joint[3, j], joint[4, j], joint[5, j]
            vx = joint[0, j] - (py * wz - pz * wy)  # the frame origin's velocity, J^v_O - p x w
            vy = joint[1, j] - (pz * wx - px * wz)
            vz = joint[2, j] - (px * wy - py * wx)
            for r in range(k):
                m = maps[t, r]
                out[first + r, j] = (
                    m[0] * vx + m[1] * vy + m[2] * vz + m[3] * wx + m[4] * wy + m[5] * wz
                )


def _checked_maps(tasks: Sequence[Task], maps: list[FloatArray]) -> FloatArray:
    """The maps stacked ``(T, k, 6)``, float64; each task's must be ``(dimension, 6)``."""
    for task, rows in zip(tasks, maps, strict=True):
        if np.shape(rows) != (task.dimension, 6):
            raise InvalidParameter(
                f"{type(task).__name__}.compute_frame_rows returned a map of shape "
                f"{np.shape(rows)}: expected ({task.dimension}, 6)"
            )
    return np.array(maps, dtype=float)


class HandFrameTask(Task):
    """A task whose rows are a map of one frame's twist (subclasses set ``hand_frame``)."""

    hand_frame: Frame

    @abstractmethod
    def compute_frame_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """The map ``M`` ``(k, 6)`` of the frame's twist and the target ``(k,)``."""

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """``M [J^v; J^w]`` and the target, from one measurement of the frame."""
        rows, target = self.compute_frame_rows(configuration)
        maps = _checked_maps([self], [rows])
        frame = configuration.get_frame_id(self.hand_frame)
        jacobian = np.empty((self.dimension, configuration.nv))
        frame_map_rows(
            maps,
            np.array([frame]),
            configuration.support_mask(frame)[None],
            configuration.joint_jacobians(),
            configuration.placements(),
            jacobian,
        )
        return jacobian, target

    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        """``M [J^v; J^w]``, shape ``(k, nv)``."""
        return self.compute_rows(configuration)[0]

    @classmethod
    def make_group(cls, tasks: Sequence[Task]) -> TaskGroup:
        """One :class:`HandFrameTaskGroup` for consecutive hand-frame tasks of any kind."""
        return HandFrameTaskGroup(tasks)


class HandFrameTaskGroup(TaskGroup):
    """Consecutive hand-frame tasks: one stacked product ``M_i [J^v_i; J^w_i]``.

    Args:
        tasks: :class:`HandFrameTask` objects, in their QP order.
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        super().__init__(tasks)
        self._frames = [task.hand_frame for task in self.tasks]  # type: ignore[attr-defined]
        self._sizes = {task.dimension for task in self.tasks}
        self._indices = FrameIndices(self._frames)  # per model, never a configuration

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """Every task's rows and targets, stacked in order (one compiled pass)."""
        if len(self.tasks) == 1 or len(self._sizes) != 1:
            return super().compute_rows(configuration)
        parts = [
            task.compute_frame_rows(configuration)  # type: ignore[attr-defined]
            for task in self.tasks
        ]
        maps = _checked_maps(self.tasks, [part[0] for part in parts])  # (T, k, 6)
        frames = self._indices.ids(configuration)
        masks = self._indices.support_masks(configuration)
        rows = np.empty((maps.shape[0] * maps.shape[1], configuration.nv))
        frame_map_rows(
            maps, frames, masks, configuration.joint_jacobians(), configuration.placements(), rows
        )
        return rows, np.concatenate([part[1] for part in parts])


class WorkPlaneViews(BoundParameters):
    """A task's hand frame, and its work plane as four views of its ``compiled_parameters``.

    :meth:`_plane_fields` gives the fields for
    :func:`~dualnav.kinematics.term_plan.bind_parameters` (origin, x, y, z axes);
    :meth:`_bind_plane` then makes :attr:`plane` of the views. Setting :attr:`plane`
    validates the new plane and writes it in place. :attr:`hand_frame` is set once.
    """

    _plane: PlaneAxes
    _hand_frame: Frame

    def _plane_fields(self, plane: Plane) -> list[tuple[str, int]]:
        axes = plane_axes(plane, validate=True)
        self._plane_origin, self._plane_x, self._plane_y, self._plane_z = axes
        return [("_plane_origin", 3), ("_plane_x", 3), ("_plane_y", 3), ("_plane_z", 3)]

    def _bind_plane(self) -> None:
        self._plane = PlaneAxes(self._plane_origin, self._plane_x, self._plane_y, self._plane_z)

    _after_rebind = _bind_plane  # term_plan.BoundParameters: copies remake the views

    @property
    def plane(self) -> PlaneAxes:
        """The work plane (validated origin and axes, each ``(3,)``)."""
        return self._plane

    @plane.setter
    def plane(self, plane: Plane) -> None:
        for view, value in zip(self._plane, plane_axes(plane, validate=True), strict=True):
            view[...] = value

    @property
    def hand_frame(self) -> Frame:
        """The hand frame (fixed at construction: the QP looks it up once per model)."""
        return self._hand_frame

    @hand_frame.setter
    def hand_frame(self, frame: Frame) -> None:
        if "_hand_frame" in self.__dict__:
            raise InvalidParameter(
                f"hand_frame of {type(self).__name__} is fixed at construction "
                f"({self._hand_frame!r}): make a new task for {frame!r}"
            )
        self._hand_frame = frame
