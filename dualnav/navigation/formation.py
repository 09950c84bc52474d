r"""A follower's moving goal: an affine map of another agent's pose (EQUATIONS.md §A.3).

A follower :math:`f` of the agent :math:`l` aims at

.. math::

    p_{df}(p_l) = M_f\,p_l + b_f, \qquad \text{angle component wrapped to } (-\pi, \pi],

the "general formation" of EQUATIONS.md §A.3. The paper's mirror formation (§A.9) is
``M = diag(-1, 1, -1)``, ``b = [0, 0, -pi]``, that is :math:`p_{d2} = [-x_1, y_1, -(\theta_1+\pi)]`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import InvalidParameter
from dualnav.navigation import nonholonomic_kernel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)  # arrays have no == / hash; compare by identity
class Formation:
    r"""The goal :math:`p_{df} = M\,p_l + b` of a follower, angle wrapped (§A.3).

    Attributes:
        leader: index of the agent followed (>= 0).
        matrix: :math:`M`, shape ``(3, 3)``, finite.
        offset: :math:`b` [m, m, rad], shape ``(3,)``, finite.
    """

    leader: int
    matrix: FloatArray
    offset: FloatArray
    _coefficients: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.leader, bool) or not isinstance(self.leader, (int, np.integer)):
            raise InvalidParameter(
                f"formation leader = {self.leader!r}: expected an agent index (int >= 0)"
            )
        if self.leader < 0:
            raise InvalidParameter(
                f"formation leader = {self.leader!r}: expected an agent index (int >= 0)"
            )
        matrix = _finite_array(self.matrix, (3, 3), "formation matrix")
        offset = _finite_array(self.offset, (3,), "formation offset")
        object.__setattr__(self, "leader", int(self.leader))
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "offset", offset)
        # M row by row then b, as nonholonomic_kernel.formation_goal reads them
        coefficients = np.concatenate([matrix.ravel(), offset])
        coefficients.setflags(write=False)
        object.__setattr__(self, "_coefficients", coefficients)

    def goal(self, leader_pose: ArrayLike) -> FloatArray:
        r"""The follower's goal :math:`p_{df}(p_l)` [m, m, rad], shape ``(3,)`` (§A.3).

        Args:
            leader_pose: :math:`p_l = [x, y, \theta]` of the agent followed, shape ``(3,)``.
        """
        pose = np.asarray(leader_pose, dtype=float)
        if pose.shape != (3,):
            raise InvalidParameter(
                f"leader pose has shape {pose.shape}: expected (3,) = [x, y, theta]"
            )
        if not np.isfinite(pose).all():
            raise InvalidParameter(
                f"leader pose = {pose.tolist()}: expected 3 finite numbers [x, y, theta]"
            )
        goal = np.array(self.goal_tuple(float(pose[0]), float(pose[1]), float(pose[2])))
        if not np.isfinite(goal).all():
            raise InvalidParameter(
                f"the formation's goal for leader pose {pose.tolist()} is {goal.tolist()}: "
                "M p + b overflowed; expected a pose and a map of representable size"
            )
        return goal

    def goal_tuple(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """:meth:`goal` on scalars; returns ``(x_d, y_d, theta_d)``.

        Computed by :func:`~dualnav.navigation.nonholonomic_kernel.formation_goal`, the map
        law (7) uses (§A.3).
        """
        return nonholonomic_kernel.formation_goal(
            self._coefficients, 0, float(x), float(y), float(theta)
        )

    @classmethod
    def mirror_y_axis(cls, leader: int) -> Formation:
        r"""The paper's formation: mirror the leader in the y-axis, facing it (§A.9).

        :math:`p_{df} = [-x_l,\ y_l,\ -(\theta_l+\pi)]`.
        """
        return cls(leader, np.diag([-1.0, 1.0, -1.0]), np.array([0.0, 0.0, -math.pi]))


def check_formation_chains(formations: Sequence[Formation | None], names: Sequence[str]) -> None:
    """Raise :class:`InvalidParameter` if following leaders from some agent comes back to it.

    Each chain of followers must end at an agent with a static goal; a cycle has no anchor.
    """
    for start in range(len(formations)):
        chain, i = [start], start
        while (form := formations[i]) is not None:
            i = form.leader
            if i in chain:
                loop = " -> ".join(f"'{names[j]}'" for j in chain + [i])
                raise InvalidParameter(
                    f"formations form a cycle {loop}: expected every chain of followers to end "
                    "at an agent with a static goal"
                )
            chain.append(i)


def _finite_array(value: ArrayLike, shape: tuple[int, ...], what: str) -> FloatArray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"{what} = {value!r}: expected numbers of shape {shape}") from exc
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InvalidParameter(
            f"{what} = {array.tolist()} (shape {array.shape}): expected finite numbers of "
            f"shape {shape}"
        )
    array.setflags(write=False)
    return array
