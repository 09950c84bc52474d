"""Fingers given a sector their neutral posture misses, and a finger gain too high for dt.

SCENARIOS.md §2's own example gives the bundled robot's left index finger a sector centred
at 30° (its neutral fingertip is at 2°) and K = 1: the run must start the finger inside its
sector (pre-shaped, with a warning) and keep every finger steady at its goal.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from dualnav import Controller, load_robot, load_robot_scenario
from dualnav.errors import DualnavWarning, ScenarioError

# SCENARIOS.md §2, verbatim but for the duration
SPEC_EXAMPLE = """
name = "enclose"
robot = "dualnav-bimanual"
duration = 1.0
dt = 0.002
solver = "osqp"

[arms]
law = "nonholonomic"
params = { k = 80.0, Kc = 0.1 }
left = { goal = [0.1, 0.0, -3.141592653589793] }
right = { follow = { agent = "left", matrix = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]], offset = [0, 0, -3.141592653589793] } }

[fingers]
params = { k = 2.0, K = 1.0 }
left.index = { goal = [0.05, 0.02], sector = { center_deg = 30.0, half_angle_deg = 20.0, d_min = 0.03, d_max = 0.09 } }
"""  # noqa: E501


def controller(text: str) -> Controller:
    robot = load_robot("dualnav-bimanual")
    return Controller(robot, load_robot_scenario("spec", text))


def closed_loop(ctrl: Controller, ticks: int) -> list:
    q, out = ctrl.q0, []
    for _ in range(ticks):
        tick = ctrl.step(q)
        assert np.all(np.isfinite(tick.velocity)) and tick.status == "optimal", tick.reason
        out.append(tick)
        q = tick.q_next
    return out


def test_the_spec_example_starts_the_finger_inside_its_sector_and_says_so():
    with pytest.warns(DualnavWarning, match=r"fingers\.left\.index: the fingertip starts outside"):
        ctrl = controller(SPEC_EXAMPLE)
    robot = ctrl.robot
    neutral = robot.q_neutral
    moved = np.flatnonzero(ctrl.q0 != neutral)
    assert moved.size  # the index finger was moved ...
    model = robot.model
    joint_of_q = {int(model.joints[j].idx_q): model.names[j] for j in range(1, model.njoints)}
    # ... and nothing else
    assert {joint_of_q[int(i)] for i in moved} <= {"left_index_joint1", "left_index_joint2"}
    margins = ctrl.finger_constraint.compute_set_margins(ctrl.configuration)
    assert margins.min() > 0.0  # every fingertip inside its set at the start


def test_the_spec_example_runs_and_holds_every_finger_steady_with_k_1():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DualnavWarning)
        ctrl = controller(SPEC_EXAMPLE)
    ticks = closed_loop(ctrl, 500)
    assert min(t.finger_margins.min() for t in ticks) >= 0.0  # at every tick
    positions = np.array([t.finger_positions for t in ticks])  # (T, F, 2)
    index = [f.label for f in ctrl.fingers].index("left.index")
    goal = np.array([0.05, 0.02])
    assert np.linalg.norm(positions[-1, index] - goal) < 1e-4
    # the fingers without a goal hold their start: no sampled-gain oscillation (with K = 1
    # and the law's stiffness at the goal, u = -K grad phi alone overshoots tenfold a tick)
    held = [i for i, f in enumerate(ctrl.fingers) if not f.commanded]
    assert held
    steps = np.linalg.norm(np.diff(positions[:, held], axis=0), axis=2)
    assert steps.sum(axis=0).max() < 1e-6  # path length [m] over 1 s
    # the commanded finger approaches without overshooting: its distance never grows
    distance = np.linalg.norm(positions[:, index] - goal, axis=1)
    assert np.all(np.diff(distance) <= 1e-9)


def test_a_finger_set_by_initial_joints_is_not_moved_and_is_reported():
    text = SPEC_EXAMPLE + "\n[initial]\njoints = { left_index_joint1 = 0.0 }\n"
    with pytest.raises(ScenarioError, match=r"fingertip left\.index starts outside"):
        controller(text)


def test_a_start_already_inside_its_set_is_left_alone():
    text = SPEC_EXAMPLE.replace("center_deg = 30.0", "center_deg = 5.0")
    with warnings.catch_warnings():
        warnings.simplefilter("error", DualnavWarning)
        ctrl = controller(text)
    np.testing.assert_array_equal(ctrl.q0, ctrl.robot.q_neutral)


def test_a_goal_outside_d_max_with_k_1_stops_inside_without_chattering():
    """The README's example: left.thumb's goal (rho = 0.078) is beyond d_max = 0.076 and
    K = 1. Sampled at 2 ms, law (12) overshot the stopping point by the barrier and the
    thumb flipped between two points every tick at its joints' velocity limit."""
    text = SPEC_EXAMPLE + (
        "left.thumb = { goal = [0.06, -0.05], sector = { center_deg = -40.0, "
        "half_angle_deg = 15.0, d_min = 0.056, d_max = 0.076 } }\n"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DualnavWarning)
        ctrl = controller(text)
    ticks = closed_loop(ctrl, 500)
    thumb = [f.label for f in ctrl.fingers].index("left.thumb")
    positions = np.array([t.finger_positions[thumb] for t in ticks])
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert steps.sum() < 0.02  # [m]: it moves to its stopping point, ~8 mm (was 0.18 m)
    assert steps[-100:].max() < 1e-6  # and rests there
    margins = np.array([t.finger_margins[thumb] for t in ticks])
    assert margins.min() >= 0.0 and margins[-1, 0] < 2e-3  # stops just inside d_max
