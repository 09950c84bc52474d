r"""Tasks on one hand frame's twist, evaluated for several hands at once (EQUATIONS.md §D.2).

A :class:`HandFrameTask` gives its rows as a map ``M`` ``(k, 6)`` of the hand's world-aligned
twist ``[v_H; \omega_H]``: its Jacobian is ``M [J^v_H; J^\omega_H]``. Consecutive such tasks
in the QP (each hand's planar twist and height/tilt hold) are multiplied by their hands'
Jacobians in one batched product (:class:`HandFrameTaskGroup`).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tasks.task import Task, TaskGroup

FloatArray = NDArray[np.float64]


class HandFrameTask(Task):
    """A task whose rows are a map of one frame's twist (subclasses set ``hand_frame``)."""

    hand_frame: Frame

    @abstractmethod
    def compute_frame_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """The map ``M`` ``(k, 6)`` of the frame's twist and the target ``(k,)``."""

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """``M [J^v; J^w]`` and the target, from one measurement of the frame."""
        rows, target = self.compute_frame_rows(configuration)
        return rows @ configuration.frame_jacobian(self.hand_frame), target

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

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """Every task's rows and targets, stacked in order."""
        if len(self.tasks) == 1 or len(self._sizes) != 1:
            return super().compute_rows(configuration)
        parts = [
            task.compute_frame_rows(configuration)  # type: ignore[attr-defined]
            for task in self.tasks
        ]
        maps = np.array([part[0] for part in parts])  # (n, k, 6)
        jacobians = np.array([configuration.frame_jacobian(f) for f in self._frames])
        rows = (maps @ jacobians).reshape(-1, configuration.nv)
        return rows, np.concatenate([part[1] for part in parts])
