r"""From the laws' outputs to the QP's velocity targets: the saturations of §D.2.

The laws are continuous-time and know nothing of the arm; the controller samples them
every control period ``dt`` and the QP tracks what they ask within the joints' velocity
limits. Two things are added between the two (README, design section):

* **hands**: the unicycle command ``(u, omega)`` scaled by one common factor so that
  ``|u| <= max_speed`` and ``|omega| <= max_turn_rate`` (:func:`saturate_unicycle`): a
  uniform time scaling keeps the path (the ratio ``u / omega``) and the signs the law chose;
* **fingertips**: law (12)'s velocity capped at ``max_speed`` and at
  :data:`GOAL_STEP_FRACTION` of the distance to the goal per period, then halved until the
  law where the step leads does not point back (:func:`fingertip_target`): the
  discrete-time stability of law (12) near its goal and near interior stopping points.
"""

from __future__ import annotations

import math
from typing import Any

from dualnav.errors import ConstraintViolation

__all__ = [
    "GOAL_STEP_FRACTION",
    "MAX_TARGET_HALVINGS",
    "STABLE_CHECK_STEP",
    "fingertip_target",
    "saturate_unicycle",
]

#: A fingertip's velocity target moves it at most this fraction of its distance to the goal
#: per control period. Law (12) sampled at dt overshoots the goal once K times its
#: stiffness there exceeds 1/dt (with K = 1 a finger held at its start oscillates, growing
#: tenfold a tick); far from the goal the speed limit binds first.
GOAL_STEP_FRACTION = 0.5
#: Fingertip steps [m per period] above which a target is checked for overshoot.
STABLE_CHECK_STEP = 1e-9
#: Halvings of a fingertip target before it is set to zero.
MAX_TARGET_HALVINGS = 20


def saturate_unicycle(
    speed: float, turn: float, max_speed: float, max_turn_rate: float
) -> tuple[float, float]:
    """``(speed, turn)`` [m/s, rad/s] scaled by one factor ``<= 1`` into both limits."""
    scale = min(
        1.0,
        max_speed / max(abs(speed), 1e-300),
        max_turn_rate / max(abs(turn), 1e-300),
    )
    return scale * speed, scale * turn


def fingertip_target(
    law: Any,
    j: int,
    rows: list[list[float]],
    u: list[float],
    goal: list[float],
    max_speed: float,
    dt: float,
) -> list[float]:
    r"""The velocity target [m/s] sent to the QP for finger ``j`` of a hand, law (12) being ``u``.

    Args:
        law: the hand's finger law (:class:`~dualnav.navigation.FingerLaw`).
        j: the finger's index in the hand.
        rows: the hand's fingertip positions relative to the hand [m], as lists.
        u: law (12)'s velocity :math:`-K\nabla\phi_j` at ``rows`` [m/s].
        goal: the finger's goal relative to the hand [m].
        max_speed: the fingertips' speed limit [m/s].
        dt: the control period [s].

    ``u`` capped at ``min(max_speed, GOAL_STEP_FRACTION |r_j - goal| / dt)``, then
    :func:`stable_target`.
    """
    norm = math.sqrt(sum(c * c for c in u))
    cap = min(max_speed, (GOAL_STEP_FRACTION / dt) * math.dist(rows[j], goal))
    target = [c * (cap / norm) for c in u] if norm > cap else u
    return stable_target(law, j, rows, target, dt)


def stable_target(
    law: Any, j: int, rows: list[list[float]], target: list[float], dt: float
) -> list[float]:
    """``target`` halved until law (12) where it leads in one period does not point back.

    Near an interior stopping point by a barrier (a goal outside the set) the law is
    stiff: sampled at dt, a step can overshoot the critical point, and the next one
    come back (the fingertip flipping between two points every tick at the joints'
    velocity limits). The planar simulator's test, applied to the tick: the target is
    kept if the law at ``rows[j] + target dt`` (the other fingers where they are) does
    not reverse it, else halved, at most :data:`MAX_TARGET_HALVINGS` times (then 0).
    Steps below :data:`STABLE_CHECK_STEP` are not checked.
    """
    if sum(c * c for c in target) * dt * dt <= STABLE_CHECK_STEP**2:
        return target
    moved = list(rows)
    for _ in range(MAX_TARGET_HALVINGS):
        moved[j] = [p + c * dt for p, c in zip(rows[j], target, strict=True)]
        try:
            gradient = law.phi_and_gradient(j, moved)[1]
        except ConstraintViolation:  # the step would leave the set
            gradient = None
        # law (12) there is -K grad: it keeps the direction iff grad . target <= 0
        if gradient is not None:
            slope = sum(g * c for g, c in zip(gradient, target, strict=True))
            if slope <= 0.0:
                return target
        target = [0.5 * c for c in target]
    return [0.0] * len(target)
