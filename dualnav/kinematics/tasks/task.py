r"""The base of every task: a quantity, its Jacobian and a velocity target (EQUATIONS.md §D.3).

A task ``t`` of dimension ``k`` contributes ``w_t\,\|J_t\dot q - v^*_t\|^2`` to the QP cost,
with the target rate

.. math::  v^*_t = v^{ff}_t - K_t\,e_t(q),

a feed-forward velocity ``v^{ff}`` (the navigation law's command: ``u\cos\theta`` ... for an
end effector, ``u_{j0}`` for a fingertip; zero for a pure regulation task) plus a proportional
correction of the task error ``e_t`` with gain ``K_t`` [1/s] (zero for tasks without a
position reference). Subclasses supply :meth:`Task.compute_error` and
:meth:`Task.compute_jacobian`; this class turns them into the quadratic cost. The QP of
:func:`~dualnav.kinematics.solve_ik` reads consecutive tasks of one kind as a
:class:`TaskGroup` (:meth:`Task.make_group`): by default each task's
:meth:`Task.compute_rows` (Jacobian and target at once, overridden when both share work) in
turn; a kind whose tasks batch well (fingertips) returns a group evaluating them at once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration, all_finite
from dualnav.kinematics.term_plan import number

if TYPE_CHECKING:
    from dualnav.kinematics.term_plan import CompiledTerm

FloatArray = NDArray[np.float64]


def _as_weights(
    cost: float | FloatArray | Sequence[float], dimension: int, what: str
) -> FloatArray:
    weights = np.asarray(cost, dtype=float)
    if weights.ndim == 0:
        weights = np.full(dimension, float(weights))
    if weights.shape != (dimension,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise InvalidParameter(
            f"{what} = {cost!r}: expected a finite number >= 0 or {dimension} of them"
        )
    return weights


def _checked_gain(gain: float) -> float:
    value = number(gain)
    if not (np.isfinite(value) and value >= 0.0):
        raise InvalidParameter(f"gain = {gain!r}: expected a finite value >= 0 [1/s]")
    return value


class Task(ABC):
    r"""A velocity-level task: cost ``w\,\|J\dot q - v^*\|^2``.

    Args:
        dimension: number of task rows ``k``.
        cost: weight per row ``w`` (scalar or ``(k,)``), >= 0, in 1/(row unit / s)^2.
        gain: proportional gain ``K`` on the task error [1/s], >= 0.
    """

    def __init__(
        self, dimension: int, cost: float | FloatArray | Sequence[float], gain: float = 1.0
    ) -> None:
        self.dimension = int(dimension)
        self._cost = _as_weights(cost, self.dimension, f"{type(self).__name__} cost")
        self._gain = np.array([_checked_gain(gain)])
        self._feedforward = np.zeros(self.dimension)

    @property
    def cost(self) -> FloatArray:
        """The weight per row ``w``, shape ``(k,)``; set it to a number or ``k`` of them."""
        return self._cost

    @cost.setter
    def cost(self, cost: float | FloatArray | Sequence[float]) -> None:
        if "dimension" not in self.__dict__:  # set by a subclass before Task.__init__
            self._cost = np.asarray(cost, dtype=float)
            return
        weights = _as_weights(cost, self.dimension, f"{type(self).__name__} cost")
        if "_parameter_fields" in self.__dict__:  # a view its compiled term reads: in place
            self._cost[...] = weights
        else:
            self._cost = weights

    @property
    def gain(self) -> float:
        """The proportional gain ``K`` on the task error [1/s]."""
        return float(self._gain[0])

    @gain.setter
    def gain(self, gain: float) -> None:
        if "_gain" in self.__dict__:
            self._gain[0] = _checked_gain(gain)
        else:  # set by a subclass before Task.__init__
            self._gain = np.array([_checked_gain(gain)])

    @abstractmethod
    def compute_error(self, configuration: Configuration) -> FloatArray:
        """Task error ``e(q)``, shape ``(k,)`` (zero rows where the task holds no reference)."""

    @abstractmethod
    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        r"""Jacobian ``J`` of the task quantity, shape ``(k, nv)``: its rate is ``J\dot q``."""

    @property
    def feedforward(self) -> FloatArray:
        """The feed-forward target rate ``v^{ff}``, shape ``(k,)`` (a copy)."""
        return self._feedforward.copy()

    def set_feedforward(self, velocity: FloatArray) -> None:
        """Set the feed-forward target rate ``v^{ff}``, shape ``(k,)`` [row unit / s]."""
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (self.dimension,) or not all_finite(velocity):
            raise InvalidParameter(
                f"{type(self).__name__} target velocity {velocity!r}: expected "
                f"{self.dimension} finite numbers"
            )
        self._feedforward[...] = velocity  # in place: no new array per tick

    def compute_target_velocity(self, configuration: Configuration) -> FloatArray:
        r"""Target rate ``v^* = v^{ff} - K e(q)``, shape ``(k,)``."""
        return self._feedforward - self.gain * self.compute_error(configuration)

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        r"""``(J, v^*)``: the Jacobian ``(k, nv)`` and the target rate ``(k,)`` at once."""
        return self.compute_jacobian(configuration), self.compute_target_velocity(configuration)

    def compute_qp_objective(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        r"""Cost terms ``(H, c)`` with ``\tfrac12\dot q^T H\dot q + c^T\dot q``.

        ``H = J^T W J``, ``c = -J^T W v^*`` (``W = diag(w)``): up to a constant, half of
        ``w\,\|J\dot q - v^*\|^2``. Shapes ``(nv, nv)`` and ``(nv,)``.
        """
        jacobian, target = self.compute_rows(configuration)
        weighted = jacobian.T * self.cost
        return weighted @ jacobian, -weighted @ target

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """This task for the QP's compiled assembly (:mod:`~dualnav.kinematics.term_plan`).

        ``None`` (this default): the QP calls :meth:`compute_rows` at every tick. Built-in
        tasks return their term, for their own class only (a subclass may have changed
        the arithmetic), called once per model.
        """
        return None

    @classmethod
    def make_group(cls, tasks: Sequence[Task]) -> TaskGroup:
        """A group evaluating consecutive ``tasks`` (all of them sharing this method).

        The QP groups consecutive tasks whose classes share one ``make_group``.
        """
        return TaskGroup(tasks)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dimension={self.dimension}, gain={self.gain})"


class TaskGroup:
    """Consecutive tasks of one kind, evaluated together by the QP.

    This default evaluates them one after the other; :meth:`Task.make_group` of a kind
    returns a subclass when its tasks are cheaper evaluated at once.

    Args:
        tasks: the tasks, in their order in the QP.
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        self.tasks = tuple(tasks)

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        r"""The stacked Jacobians ``(\sum k, nv)`` and targets ``(\sum k,)`` of the tasks."""
        if len(self.tasks) == 1:
            return self.tasks[0].compute_rows(configuration)
        rows = [task.compute_rows(configuration) for task in self.tasks]
        return np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])

    def weights(self) -> FloatArray:
        r"""The stacked row weights, shape ``(\sum k,)`` (read at every tick)."""
        if len(self.tasks) == 1:
            return self.tasks[0].cost
        return np.concatenate([task.cost for task in self.tasks])


def make_group(tasks: Sequence[Task]) -> TaskGroup:
    """The group of consecutive tasks of one kind (see :meth:`Task.make_group`)."""
    return type(tasks[0]).make_group(tasks)
