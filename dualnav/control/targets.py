r"""From the laws' outputs to the QP's velocity targets: the saturations of §D.2.

The laws are continuous-time and know nothing of the arm; the controller samples them
every control period ``dt`` and the QP tracks what they ask within the joints' velocity
limits. Two things are added between the two (README, design section):

* **hands**: the unicycle command ``(u, omega)`` scaled by one common factor so that
  ``|u| <= max_speed`` and ``|omega| <= max_turn_rate`` (:func:`saturate_unicycle`): a
  uniform time scaling keeps the path (the ratio ``u / omega``) and the signs the law chose;
* **fingertips**: law (12)'s velocity capped at ``max_speed`` and at
  :data:`GOAL_STEP_FRACTION` of the distance to the goal per period, then halved until the
  law where the step leads does not point back (:func:`finger_targets`): the
  discrete-time stability of law (12) near its goal and near interior stopping points.

The fingertips' stage is one compiled call per tick (:func:`finger_commands`, numba as the
law it calls), and so is the hands' for law (7) (:func:`hand_commands`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.kinematics.fingertip_states import relative_states
from dualnav.kinematics.tasks.planar_twist_task import hand_states_into
from dualnav.navigation.finger_kernel import OK, finger_law_data, finger_phi
from dualnav.navigation.nonholonomic_law_kernel import commands as law_commands

__all__ = [
    "GOAL_STEP_FRACTION",
    "MAX_TARGET_HALVINGS",
    "STABLE_CHECK_STEP",
    "finger_commands",
    "finger_targets",
    "saturate_unicycle",
    "stable_target",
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


@njit(cache=True)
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


@njit(cache=True)
def stable_target(j: int, rows: np.ndarray, target: np.ndarray, law: tuple, dt: float) -> None:
    """``target`` [m/s] halved, in place, until law (12) where it leads does not point back.

    Near an interior stopping point by a barrier (a goal outside the set) the law is
    stiff: sampled at dt, a step can overshoot the critical point, and the next one
    come back (the fingertip flipping between two points every tick at the joints'
    velocity limits). The planar simulator's test, applied to the tick: the target is
    kept if the law at ``rows[j] + target dt`` (the other fingers where they are) does
    not reverse it, else halved, at most :data:`MAX_TARGET_HALVINGS` times (then 0).
    Steps below :data:`STABLE_CHECK_STEP` are not checked. ``rows`` (``(n, d)``
    positions relative to the hand [m]) and ``law`` (``FingerLaw.kernel_args``) are those
    of :func:`~dualnav.navigation.finger_kernel.finger_phi`.
    """
    d = target.shape[0]
    size2 = 0.0
    for c in range(d):
        size2 += target[c] * target[c]
    if size2 * dt * dt <= STABLE_CHECK_STEP * STABLE_CHECK_STEP:
        return
    moved = rows.copy()
    grad = np.empty(d)
    for _ in range(MAX_TARGET_HALVINGS):
        for c in range(d):
            moved[j, c] = rows[j, c] + target[c] * dt
        # law (12) there is -K grad: it keeps the direction iff grad . target <= 0; a step
        # that would leave the set (status not OK) is halved
        if finger_phi(j, moved, law, grad)[0] == OK:
            slope = 0.0
            for c in range(d):
                slope += grad[c] * target[c]
            if slope <= 0.0:
                return
        for c in range(d):
            target[c] *= 0.5
    for c in range(d):
        target[c] = 0.0


@njit(cache=True)
def finger_targets(
    rows: np.ndarray,
    law: tuple,
    gain: float,
    max_speed: float,
    dt: float,
    controls: np.ndarray,
    targets: np.ndarray,
    phi: np.ndarray,
    status: np.ndarray,
    values: np.ndarray,
    others: np.ndarray,
) -> int:
    r"""Law (12) and the velocity targets [m/s] sent to the QP, for every finger of a hand.

    Args:
        rows: the hand's fingertip positions relative to the hand [m], ``(n, d)``.
        law: the hand's finger law's data, ``FingerLaw.kernel_args`` (as
            :func:`~dualnav.navigation.finger_kernel.finger_phi`).
        gain: :math:`-K` of law (12) [1/s].
        max_speed: the fingertips' speed limit [m/s].
        dt: the control period [s].
        controls: output, law (12) :math:`u_j = -K\nabla\phi_j`, ``(n, d)`` (0 where the
            law cannot be evaluated).
        targets: output, ``(n, d)``: ``u_j`` capped at ``min(max_speed,
            GOAL_STEP_FRACTION |r_j - goal_j| / dt)``, then :func:`stable_target`.
        phi: output, :math:`\phi_j` (1 where the law cannot be evaluated).
        status: output, ``finger_phi``'s status per finger (``OK`` = 0 where evaluated).
        values: output, the failed factor's value per finger (``finger_phi``).
        others: output, the other finger of a failed spacing factor (else -1).

    Returns:
        The number of fingers whose law could not be evaluated (``status`` not ``OK``).
    """
    n, d = rows.shape
    goals = law[0]
    grad = np.empty(d)
    failed = 0
    for j in range(n):
        result = finger_phi(j, rows, law, grad)
        status[j], values[j], others[j] = result[0], result[3], result[4]
        if result[0] != OK:
            failed += 1
            phi[j] = 1.0
            for c in range(d):
                controls[j, c] = 0.0
                targets[j, c] = 0.0
            continue
        phi[j] = result[1]
        norm2 = 0.0
        dist2 = 0.0
        for c in range(d):
            u = gain * grad[c]
            controls[j, c] = u
            norm2 += u * u
            e = rows[j, c] - goals[j, c]
            dist2 += e * e
        norm = math.sqrt(norm2)
        cap = min(max_speed, (GOAL_STEP_FRACTION / dt) * math.sqrt(dist2))
        for c in range(d):
            targets[j, c] = controls[j, c] * (cap / norm) if norm > cap else controls[j, c]
        stable_target(j, rows, targets[j], law, dt)
    return failed


@njit(cache=True)
def finger_commands(
    placements: np.ndarray,
    tips: np.ndarray,
    hands: np.ndarray,
    bases: np.ndarray,
    spans: np.ndarray,
    laws: tuple,
    gains: tuple,
    max_speed: float,
    dt: float,
    positions: np.ndarray,
    controls: np.ndarray,
    targets: np.ndarray,
    phi: np.ndarray,
    status: np.ndarray,
    values: np.ndarray,
    others: np.ndarray,
) -> int:
    r"""The fingertips' stage of a tick, in one call: measure, law (12), targets.

    Every fingertip measured relative to its hand as
    :meth:`~dualnav.kinematics.FingerConstraint.compute_positions` measures it
    (:func:`~dualnav.kinematics.fingertip_states.relative_states`), then
    :func:`finger_targets` for every hand's fingers, the targets written into ``targets``
    (the fingertip task's feed-forward, as ``set_target_velocities`` would write them).

    Args:
        placements: the frame placements, ``(nframes, 12)``.
        tips: each fingertip's frame index, ``(F,)``.
        hands: each fingertip's hand frame index, ``(F,)``.
        bases: each fingertip's basis ``B``, ``(F, 3, 3)``.
        spans: hand ``h``'s fingertips are rows ``spans[h, 0]`` to ``spans[h, 1]``, its
            law's dimension ``d`` first columns, ``(H, 2)``.
        laws: each hand's ``FingerLaw.packed_args``.
        gains: each hand's :math:`-K` [1/s].
        max_speed: the fingertips' speed limit [m/s].
        dt: the control period [s].
        positions: output, every fingertip relative to its hand [m], ``(F, 3)``.
        controls: output, law (12), ``(F, >= d)`` (hand ``h``'s rows, first ``d`` columns).
        targets: output, the targets sent to the QP [m/s], ``(F, 3)``: 0 beyond a hand's
            ``d`` columns (a planar finger's normal row) and on fingertips of no law.
        phi: output, ``(F,)``.
        status: output, ``(F,)``.
        values: output, ``(F,)``.
        others: output, ``(F,)``: the other finger of a failed spacing factor, numbered
            within its hand (else -1).

    Returns:
        The number of fingers whose law could not be evaluated.
    """
    count = tips.shape[0]
    relative_states(
        placements, tips, hands, bases, positions, np.empty((count, 3, 3)), np.empty((count, 3))
    )
    targets[:] = 0.0
    failed = 0
    for h in range(len(laws)):
        law = finger_law_data(laws[h])
        first, last = spans[h, 0], spans[h, 1]
        d = law[0].shape[1]
        rows = positions[first:last, :d].copy()
        hand_controls, hand_targets = np.empty((last - first, d)), np.empty((last - first, d))
        failed += finger_targets(
            rows,
            law,
            gains[h],
            max_speed,
            dt,
            hand_controls,
            hand_targets,
            phi[first:last],
            status[first:last],
            values[first:last],
            others[first:last],
        )
        controls[first:last, :d] = hand_controls
        targets[first:last, :d] = hand_targets
    return failed


#: :func:`hand_commands`' return when every hand was measured and its law evaluated.
HANDS_DONE = -1


@njit(cache=True)
def hand_commands(
    placements: np.ndarray,
    frames: np.ndarray,
    parameters: tuple,
    law: np.ndarray,
    max_speed: float,
    max_turn_rate: float,
    states: np.ndarray,
    controls: np.ndarray,
    phi: np.ndarray,
    goals: np.ndarray,
    status: np.ndarray,
) -> int:
    r"""The hands' stage of a tick for law (7), in one call: measure, law, saturate, command.

    Each hand's state as :class:`~dualnav.kinematics.tasks.planar_twist_task.HandStates`
    measures it (:func:`~dualnav.kinematics.tasks.planar_twist_task.hand_states_into`),
    law (7) for every hand as
    :meth:`~dualnav.navigation.NonholonomicNavigation.commands_into`, and each command
    saturated by :func:`saturate_unicycle` and written into the twist task's parameters as
    :meth:`~dualnav.kinematics.PlanarTwistTask.set_unicycle_command` writes it (a hand
    whose law could not be evaluated gets ``(0, 0)``, as its zero controls give).

    Args:
        placements: the frame placements, ``(nframes, 12)``.
        frames: each hand's frame index, ``(H,)``.
        parameters: each hand's twist task's ``compiled_parameters`` (the command written
            into its entries 3 to 5).
        law: the law's data (``NonholonomicNavigation.kernel_args``).
        max_speed: the hands' speed limit [m/s].
        max_turn_rate: their turn-rate limit [rad/s].
        states: output, ``(H, 3)``.
        controls: output, law (7)'s ``(u, omega)``, ``(H, 2)`` (zeros, untouched where it
            could not be evaluated).
        phi: output, ``(H,)``.
        goals: output, ``(H, 3)``.
        status: output, each hand's law status (``OK`` = 0 where evaluated).

    Returns:
        :data:`HANDS_DONE`, or the first hand whose heading is undefined, or ``H`` plus the
        first hand whose pose is not finite (nothing commanded: the caller's Python methods
        raise the reason).
    """
    count = frames.shape[0]
    undefined = hand_states_into(placements, frames, parameters, states)
    if undefined >= 0:
        return undefined
    bad = law_commands(states, law, controls, phi, goals, status)
    if bad >= 0:
        return count + bad
    for i in range(count):
        speed, turn = saturate_unicycle(controls[i, 0], controls[i, 1], max_speed, max_turn_rate)
        p = parameters[i]
        p[3], p[4], p[5] = 1.0, speed, turn
    return HANDS_DONE
