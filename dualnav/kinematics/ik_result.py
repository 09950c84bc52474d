"""What one differential-IK tick returns (EQUATIONS.md §D.3)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter

FloatArray = NDArray[np.float64]

#: The tick solved the QP as posed.
OPTIMAL = "optimal"
#: The QP was infeasible or the solver failed; the slack-relaxed problem was solved instead.
RELAXED = "relaxed"
#: Both failed: the command is zero joint velocity.
ZERO = "zero"


@dataclass(frozen=True)
class IKInfo:
    """Diagnostics of one tick.

    Attributes:
        solver: the qpsolvers backend used.
        reason: why the tick is not ``"optimal"`` (empty when it is).
        used_slack: whether the slack-relaxed problem gave the command.
        max_slack: largest slack of the relaxed problem [velocity units] (0 otherwise).
        active: names of the bounds and rows active at the solution.
        scale: factor applied by the safety step (1: none, 0: the step was refused).
        solve_time: wall time spent in the solver(s) [s].
    """

    solver: str
    reason: str = ""
    used_slack: bool = False
    max_slack: float = 0.0
    active: tuple[str, ...] = ()
    scale: float = 1.0
    solve_time: float = 0.0


@dataclass(frozen=True)
class IKResult:
    """The joint-velocity command of one tick.

    Attributes:
        velocity: joint velocity ``qdot`` [rad/s or m/s], shape ``(nv,)``; finite always.
        status: ``"optimal"``, ``"relaxed"`` or ``"zero"``.
        info: diagnostics.
        q_next: the configuration after integrating ``velocity`` for ``dt``, shape
            ``(nq,)``, when the safety step ran (``None`` otherwise).
    """

    velocity: FloatArray
    status: str
    info: IKInfo
    q_next: FloatArray | None = field(default=None)

    def __post_init__(self) -> None:
        velocity = np.asarray(self.velocity, dtype=float)
        if velocity.ndim != 1 or not np.isfinite(velocity).all():
            raise InvalidParameter(f"IK velocity {velocity!r}: expected a finite (nv,) array")
        if self.status not in (OPTIMAL, RELAXED, ZERO):
            raise InvalidParameter(
                f"IK status {self.status!r}: expected {OPTIMAL!r}, {RELAXED!r} or {ZERO!r}"
            )
        object.__setattr__(self, "velocity", velocity)

    @classmethod
    def from_solver(
        cls, velocity: FloatArray, status: str, q_next: FloatArray | None, **info: object
    ) -> IKResult:
        """The result of :func:`~dualnav.kinematics.solve_ik`, whose fields are checked.

        ``velocity`` a finite float ``(nv,)`` array, ``status`` one of the three, ``info``
        every field of :class:`IKInfo` by name, in its order: both objects are made with
        their ``__dict__`` set at once, without the constructors' checks (which cost more
        than the rest of the tick's bookkeeping). Equal to the constructors' objects.
        """
        details = object.__new__(IKInfo)
        object.__setattr__(details, "__dict__", info)
        result = object.__new__(cls)
        fields = {"velocity": velocity, "status": status, "info": details, "q_next": q_next}
        object.__setattr__(result, "__dict__", fields)
        return result

    @property
    def feasible(self) -> bool:
        """Whether the QP was solved as posed (no relaxation, no zero fallback)."""
        return self.status == OPTIMAL
