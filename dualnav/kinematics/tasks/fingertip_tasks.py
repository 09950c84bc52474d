r"""Many fingertip velocity tasks as one task of ``3 N`` rows (EQUATIONS.md §D.1, §D.2, §D.4).

Each fingertip ``j`` contributes the three rows ``B_j\,\dot r_H`` of its velocity relative to
its hand, in its basis ``B_j`` (rows ``f_x, f_y, f_n`` of a finger plane for planar fingers,
the identity for 3-D fingers in the hand frame), with the target

.. math::  v^*_j = v^{ff}_j - K\,(B_j r_H - r^{ref}_j)

on the rows that hold a position reference ``r^{ref}`` (``NaN`` elsewhere: those rows only
track their feed-forward velocity, the navigation law's command). All fingertips are
evaluated together by a :class:`~dualnav.kinematics.fingertip_states.FingertipSet`: one
batched array operation per step however many fingertips there are. Consecutive fingertip
tasks in a QP (one per finger, or one per hand) are merged into one such set
(:class:`FingertipTaskGroup`), shared with a
:class:`~dualnav.kinematics.FingerConstraint` on the same fingertips.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.fingertip_states import FingertipSet
from dualnav.kinematics.tasks.task import Task, TaskGroup
from dualnav.kinematics.term_plan import (
    FINGERTIPS,
    BoundParameters,
    CompiledTerm,
    bind_parameters,
    inherits,
    parameter_size,
)

FloatArray = NDArray[np.float64]
#: The methods whose arithmetic the compiled term replaces (a subclass overriding one of
#: them is evaluated through its Python methods).
_ARITHMETIC = (
    "compute_rows",
    "compute_value",
    "compute_error",
    "compute_jacobian",
    "compute_target_velocity",
)


class FingertipTasks(BoundParameters, Task):
    r"""Track the velocities of ``N`` fingertips relative to their hands, ``3 N`` rows.

    Args:
        hand_frames: the hand frame of each fingertip.
        tip_frames: the fingertip frames.
        bases: ``B_j`` from the hand frame to each fingertip's rows, ``(N, 3, 3)``;
            ``None``: the hand frame (3-D fingers).
        cost: weight per row [(m/s)^-2]: scalar, ``(3 N,)`` or ``(N, 3)``.
        references: ``r^{ref}`` [m], ``(N, 3)``, ``NaN`` where a row holds no position
            reference; ``None``: no references (a pure velocity task).
        gain: gain ``K`` [1/s] on the referenced rows.
    """

    def __init__(
        self,
        hand_frames: Sequence[Frame],
        tip_frames: Sequence[Frame],
        bases: ArrayLike | None = None,
        cost: float | FloatArray | Sequence[float] = 1.0,
        references: ArrayLike | None = None,
        gain: float = 1.0,
    ) -> None:
        count = len(tip_frames)
        if np.ndim(cost) == 2:  # one row of weights per fingertip
            cost = np.asarray(cost, dtype=float).reshape(-1)
        super().__init__(3 * count, cost, gain)
        self.fingertips = FingertipSet.shared(
            hand_frames, tip_frames, None if bases is None else np.asarray(bases, dtype=float)
        )
        self._references = np.full(3 * count, np.nan)  # NaN rows hold no reference
        # one array the compiled term reads (term_plan.bind_parameters; FINGERTIPS' order)
        fields = [("_cost", 3 * count), ("_feedforward", 3 * count), ("_gain", 1)]
        self.compiled_parameters = bind_parameters(self, [*fields, ("_references", 3 * count)])
        self.references = references

    @property
    def references(self) -> FloatArray | None:
        """``r^{ref}`` [m], ``(3 N,)``, ``NaN`` on the rows without one; ``None``: none.

        Set it (``None`` for none), or change the array it returns in place.
        """
        references = self._references
        return None if np.isnan(references).all() else references

    @references.setter
    def references(self, references: ArrayLike | None) -> None:
        count = self.count
        refs = np.full(3 * count, np.nan)
        if references is not None:
            try:
                refs = np.array(references, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                refs = np.zeros(0)
            if refs.shape != (3 * count,) or np.any(np.isinf(refs)):
                raise InvalidParameter(
                    f"fingertip references {references!r}: expected ({count}, 3) finite "
                    "numbers or NaN (no reference) [m]"
                )
        self._references[...] = refs

    @property
    def count(self) -> int:
        """Number of fingertips ``N``."""
        return len(self.fingertips)

    def set_target_velocities(self, velocities: ArrayLike) -> None:
        """Set every fingertip's feed-forward velocity [m/s], shape ``(N, 3)``."""
        self.set_feedforward(np.asarray(velocities, dtype=float).reshape(-1))

    def compute_value(self, configuration: Configuration) -> FloatArray:
        r"""``B_j r_H`` of every fingertip [m], stacked, shape ``(3 N,)``."""
        return self.fingertips.positions(configuration).reshape(-1)

    def compute_error(self, configuration: Configuration) -> FloatArray:
        r"""``B_j r_H - r^{ref}_j`` on the referenced rows, 0 elsewhere, shape ``(3 N,)``."""
        references = self.references
        if references is None:
            return np.zeros(self.dimension)
        referenced = ~np.isnan(references)  # read now: the array may change in place
        return np.where(referenced, self.compute_value(configuration) - references, 0.0)

    def compute_jacobian(self, configuration: Configuration) -> FloatArray:
        """Rows ``B_j`` of every relative fingertip Jacobian, stacked, shape ``(3 N, nv)``."""
        return self.fingertips.jacobians(configuration).reshape(self.dimension, -1)

    def compute_target_velocity(self, configuration: Configuration) -> FloatArray:
        r"""``v^{ff} - K e``, shape ``(3 N,)`` (a copy of ``v^{ff}`` without references)."""
        if self.references is None:
            return self._feedforward.copy()
        return self._feedforward - self.gain * self.compute_error(configuration)

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The fingertips' term of :mod:`~dualnav.kinematics.term_kernel` (this class only)."""
        if not inherits(self, FingertipTasks, _ARITHMETIC):
            return None
        fingertips = self.fingertips
        tips, hands, mask = fingertips.indices(configuration)
        return CompiledTerm(
            FINGERTIPS,
            parameter_size(self),
            ints=np.concatenate([tips, hands]),
            consts=fingertips.bases.reshape(-1),
            masks=mask,
        )

    @classmethod
    def make_group(cls, tasks: Sequence[Task]) -> TaskGroup:
        """One :class:`FingertipTaskGroup` for consecutive fingertip tasks of any size."""
        return FingertipTaskGroup(tasks)


class FingertipTaskGroup(TaskGroup):
    """Consecutive fingertip tasks evaluated as one :class:`FingertipSet`.

    Args:
        tasks: :class:`FingertipTasks` (or its subclasses), in their QP order.
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        super().__init__(tasks)
        members = [task for task in self.tasks if isinstance(task, FingertipTasks)]
        if len(members) != len(self.tasks):
            raise InvalidParameter("a fingertip task group holds fingertip tasks only")
        sets = [task.fingertips for task in members]
        self.fingertips = FingertipSet.shared(
            [frame for s in sets for frame in s.hand_frames],
            [frame for s in sets for frame in s.tip_frames],
            np.concatenate([s.bases for s in sets]),
        )
        self._members = members

    def compute_rows(self, configuration: Configuration) -> tuple[FloatArray, FloatArray]:
        """Every task's rows from one evaluation of all the fingertips."""
        jacobian = self.fingertips.jacobians(configuration).reshape(-1, configuration.nv)
        if len(self._members) == 1:
            target = self._members[0].compute_target_velocity(configuration)
        else:  # each task's references read now (they may have changed since)
            target = np.concatenate(
                [task.compute_target_velocity(configuration) for task in self._members]
            )
        return jacobian, target
