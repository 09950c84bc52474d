"""The saturations between the laws and the QP (dualnav.control.targets, §D.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualnav.control.targets import (
    GOAL_STEP_FRACTION,
    finger_targets,
    saturate_unicycle,
    stable_target,
)
from dualnav.navigation import FingerNavigation, FingerParams, Sector


@pytest.mark.parametrize(
    ("speed", "turn"), [(2.0, 0.5), (-0.1, 7.0), (0.3, -0.4), (-3.0, -9.0), (0.0, 0.0)]
)
def test_unicycle_saturation_keeps_the_path_and_both_limits(speed: float, turn: float) -> None:
    u, w = saturate_unicycle(speed, turn, 0.5, 2.0)
    assert abs(u) <= 0.5 + 1e-15 and abs(w) <= 2.0 + 1e-15
    assert u * turn == pytest.approx(w * speed, abs=1e-15)  # the ratio u / omega is kept
    assert np.sign(u) == np.sign(speed) and np.sign(w) == np.sign(turn)
    if abs(speed) <= 0.5 and abs(turn) <= 2.0:
        assert (u, w) == (speed, turn)


def _law(goal: tuple[float, float], k: float = 2.0) -> FingerNavigation:
    sector = Sector(d_min=0.02, d_max=0.1, center=0.0, half_angle=math.radians(40))
    return FingerNavigation(FingerParams(k=k, K=1.0), [sector], [goal])


def _targets(law: FingerNavigation, rows: list[list[float]], max_speed: float, dt: float):
    """``finger_targets`` on one hand: ``(law (12), targets, phi, status)``."""
    n, d = law.goals.shape
    out = (np.zeros((n, d)), np.zeros((n, d)), np.ones(n), np.zeros(n, dtype=np.int64))
    extra = (np.zeros(n), np.zeros(n, dtype=np.int64))
    rows_arr = np.array(rows, dtype=float)
    finger_targets(rows_arr, law.kernel_args, -law.params.K, max_speed, dt, *out, *extra)
    return out


def test_fingertip_target_moves_at_most_the_goal_fraction_per_period() -> None:
    law = _law((0.06, 0.0))
    rows = [[0.05, 0.01]]
    u = [-law.params.K * g for g in law.phi_and_gradient(0, rows)[1]]
    dt = 0.002
    controls, targets, phi, status = _targets(law, rows, 10.0, dt)
    assert status[0] == 0 and phi[0] == law.phi_and_gradient(0, rows)[0]
    assert controls[0].tolist() == u  # law (12) itself, as the Python method gives it
    target = targets[0]
    step = math.hypot(*target) * dt
    assert step <= GOAL_STEP_FRACTION * math.dist(rows[0], [0.06, 0.0]) * (1 + 1e-12)
    assert step >= GOAL_STEP_FRACTION * math.dist(rows[0], [0.06, 0.0]) * (1 - 1e-12)
    # the direction is law (12)'s
    assert target[0] * u[1] == pytest.approx(target[1] * u[0], abs=1e-15)
    slow = _targets(law, rows, 1e-3, dt)[1][0]
    assert math.hypot(*slow) == pytest.approx(1e-3)


def test_a_finger_outside_its_set_is_reported_not_commanded() -> None:
    law = _law((0.06, 0.0))
    rows = [[0.15, 0.0]]  # beyond d_max = 0.1
    controls, targets, phi, status = _targets(law, rows, 10.0, 0.002)
    assert status[0] != 0 and phi[0] == 1.0
    assert not controls.any() and not targets.any()


def test_stable_target_halves_a_step_that_overshoots_a_stopping_point() -> None:
    # a goal beyond d_max: the law stops inside d_max where the barrier balances the goal;
    # a step across that point makes the law point back, so it is halved until it does not
    law = _law((0.2, 0.0), k=2.0)
    grid = np.linspace(0.05, 0.0999, 20000)
    slopes = [law.phi_and_gradient(0, [[x, 0.0]])[1][0] for x in grid]
    stop = grid[int(np.argmax(np.asarray(slopes) > 0.0))]  # grad changes sign there
    rows = np.array([[stop - 1e-3, 0.0]])
    dt = 1.0
    big = [2e-3 / dt, 0.0]  # would land 1 mm beyond the stopping point
    out = np.array(big)
    stable_target(0, rows, out, law.kernel_args, dt)
    assert 0.0 < out[0] < big[0]
    landed = [[rows[0][0] + out[0] * dt, 0.0]]
    assert law.phi_and_gradient(0, landed)[1][0] <= 0.0  # the law there still points ahead
    small = np.array([1e-4 / dt, 0.0])
    stable_target(0, rows, small, law.kernel_args, dt)
    assert small.tolist() == [1e-4 / dt, 0.0]


def test_a_step_out_of_the_set_is_halved_until_it_stays_in() -> None:
    law = _law((0.2, 0.0), k=2.0)
    rows = np.array([[0.099, 0.0]])
    out = np.array([0.05, 0.0])  # one period of 0.1 s would leave d_max = 0.1 by 4 mm
    stable_target(0, rows, out, law.kernel_args, 0.1)
    assert 0.0 <= rows[0, 0] + out[0] * 0.1 < 0.1
