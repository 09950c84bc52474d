r"""The base of every task: a quantity, its Jacobian and a velocity target (EQUATIONS.md §D.3).

A task ``t`` of dimension ``k`` contributes ``w_t\,\|J_t\dot q - v^*_t\|^2`` to the QP cost,
with the target rate

.. math::  v^*_t = v^{ff}_t - K_t\,e_t(q),

a feed-forward velocity ``v^{ff}`` (the navigation law's command: ``u\cos\theta`` ... for an
end effector, ``u_{j0}`` for a fingertip; zero for a pure regulation task) plus a proportional
correction of the task error ``e_t`` with gain ``K_t`` [1/s] (zero for tasks without a
position reference). Subclasses supply :meth:`Task.compute_error` and
:meth:`Task.compute_jacobian`; this class turns them into the quadratic cost.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration

FloatArray = NDArray[np.float64]


def _as_weights(cost: float | FloatArray, dimension: int, what: str) -> FloatArray:
    weights = np.asarray(cost, dtype=float)
    if weights.ndim == 0:
        weights = np.full(dimension, float(weights))
    if weights.shape != (dimension,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise InvalidParameter(
            f"{what} = {cost!r}: expected a finite number >= 0 or {dimension} of them"
        )
    return weights


class Task(ABC):
    r"""A velocity-level task: cost ``w\,\|J\dot q - v^*\|^2``.

    Args:
        dimension: number of task rows ``k``.
        cost: weight per row ``w`` (scalar or ``(k,)``), >= 0, in 1/(row unit / s)^2.
        gain: proportional gain ``K`` on the task error [1/s], >= 0.
    """

    def __init__(self, dimension: int, cost: float | FloatArray, gain: float = 1.0) -> None:
        self.dimension = int(dimension)
        self.cost = _as_weights(cost, self.dimension, f"{type(self).__name__} cost")
        if not (np.isfinite(gain) and gain >= 0.0):
            raise InvalidParameter(f"gain = {gain!r}: expected a finite value >= 0 [1/s]")
        self.gain = float(gain)
        self._feedforward = np.zeros(self.dimension)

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
        if velocity.shape != (self.dimension,) or not np.all(np.isfinite(velocity)):
            raise InvalidParameter(
                f"{type(self).__name__} target velocity {velocity!r}: expected "
                f"{self.dimension} finite numbers"
            )
        self._feedforward = velocity.copy()

    def compute_target_velocity(self, configuration: Configuration) -> FloatArray:
        r"""Target rate ``v^* = v^{ff} - K e(q)``, shape ``(k,)``."""
        return self._feedforward - self.gain * self.compute_error(configuration)

    def compute_qp_objective(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        r"""Cost terms ``(H, c)`` with ``\tfrac12\dot q^T H\dot q + c^T\dot q``.

        ``H = J^T W J``, ``c = -J^T W v^*`` (``W = diag(w)``): up to a constant, half of
        ``w\,\|J\dot q - v^*\|^2``. Shapes ``(nv, nv)`` and ``(nv,)``.
        """
        jacobian = self.compute_jacobian(configuration)
        target = self.compute_target_velocity(configuration)
        weighted = jacobian.T * self.cost
        return weighted @ jacobian, -weighted @ target

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dimension={self.dimension}, gain={self.gain})"
