"""Every built-in robot scenario completes safely; the converging ones converge (issue 4)."""

from __future__ import annotations

import numpy as np
import pytest

from dualnav.control.builtin import builtin_names, builtin_text
from dualnav.control.robot_run import robot_metrics, simulate_robot
from dualnav.control.robot_scenario import load_robot_scenario

REQUIRED = [
    "enclose",
    "enclose-obstacle",
    "fingers-dmin",
    "fingers-dmax",
    "fingers-angle",
    "grasp",
    "dynamic-hands",
    "alex-enclose",
]
CONVERGING_HANDS = ["enclose", "enclose-obstacle", "grasp", "alex-enclose"]


@pytest.fixture(scope="module")
def runs():
    cache = {}

    def get(name):
        if name not in cache:
            scenario = load_robot_scenario(name, builtin_text("robot", name))
            run = simulate_robot(scenario)
            cache[name] = (run, robot_metrics(run))
        return cache[name]

    return get


def test_every_required_robot_scenario_is_built_in():
    assert set(REQUIRED) <= set(builtin_names("robot"))


@pytest.mark.parametrize("name", REQUIRED)
def test_joint_limits_hold_at_every_tick(runs, name):
    run, metrics = runs(name)
    model = run.controller.robot.model
    qs = np.array([t.q for t in run.ticks] + [run.ticks[-1].q_next])
    assert np.all(qs >= model.lowerPositionLimit - 1e-9)
    assert np.all(qs <= model.upperPositionLimit + 1e-9)
    assert metrics["min_joint_limit_margin"] >= -1e-9


@pytest.mark.parametrize("name", REQUIRED)
def test_every_finger_margin_stays_non_negative_at_every_tick(runs, name):
    run, metrics = runs(name)
    margins = np.array([t.finger_margins for t in run.ticks])
    assert np.all(np.isfinite(margins))
    assert margins.min() >= 0.0
    assert not metrics["constraint_violation"]


@pytest.mark.parametrize("name", REQUIRED)
def test_no_qp_failure_and_no_nan(runs, name):
    run, metrics = runs(name)
    assert metrics["status"] == "completed"
    assert metrics["qp_failures"] == 0
    for tick in run.ticks:
        assert np.all(np.isfinite(tick.velocity)) and np.all(np.isfinite(tick.q_next))


@pytest.mark.parametrize("name", CONVERGING_HANDS)
def test_hands_converge_within_2cm_and_0_1rad(runs, name):
    _, metrics = runs(name)
    for hand in ("left", "right"):
        agent = metrics["agents"][hand]
        assert agent["final_position_error"] < 0.02, (hand, agent)
        assert abs(agent["final_heading_error"]) < 0.1, (hand, agent)


def test_obstacle_is_avoided(runs):
    _, metrics = runs("enclose-obstacle")
    assert not metrics["collision"]
    assert metrics["agents"]["right"]["min_obstacle_clearance"] > 0


@pytest.mark.parametrize("name", ["fingers-dmin", "grasp"])
def test_fingers_reach_goals_inside_their_sectors(runs, name):
    _, metrics = runs(name)
    for label, agent in metrics["agents"].items():
        if "." in label:
            assert agent["final_position_error"] < 2e-3, (label, agent)


@pytest.mark.parametrize("name, key", [("fingers-dmax", "d_max"), ("fingers-angle", "angle")])
def test_unreachable_finger_goals_stop_strictly_inside(runs, name, key):
    _, metrics = runs(name)
    for label, agent in metrics["agents"].items():
        if label.startswith("left."):
            assert agent["min_margin"][key] > 0
            assert agent["final_position_error"] > 5e-3  # outside: not reached


def test_hand_distance_metrics_follow_the_planar_definitions(runs):
    """SCENARIOS.md §1 fields in a robot run: the distance between §C hands is the centre
    distance minus both radii; the heading error is wrapped and signed (theta - theta_d)."""
    run, metrics = runs("dynamic-hands")
    radii = run.controller.hand_nav.radii
    assert np.all(radii > 0)
    states = np.array([t.hand_states for t in run.ticks])
    centres = np.linalg.norm(states[:, 0, :2] - states[:, 1, :2], axis=1).min()
    for name in ("left", "right"):
        agent = metrics["agents"][name]
        assert agent["min_distance_to_agents"] == pytest.approx(centres - radii.sum(), abs=1e-12)
    final = run.ticks[-1]
    for i, name in enumerate(run.controller.hand_names):
        error = final.hand_states[i, 2] - final.hand_goals[i, 2]
        wrapped = (error + np.pi) % (2 * np.pi) - np.pi
        assert metrics["agents"][name]["final_heading_error"] == pytest.approx(wrapped, abs=1e-12)


def test_ticks_without_a_qp_solution_are_counted_and_explained_in_the_message():
    import dataclasses

    run = simulate_robot(load_robot_scenario("grasp"), duration=0.02)
    assert robot_metrics(run)["message"] == ""
    reason = "daqp found no solution; relaxed problem: daqp found no solution"
    for k in (3, 5):  # as solve_ik reports a tick whose QP and relaxed QP both failed
        run.ticks[k] = dataclasses.replace(run.ticks[k], status="zero", reason=reason)
    metrics = robot_metrics(run)
    assert metrics["qp_failures"] == 2 and metrics["qp_zero"] == 2
    assert metrics["message"] == (
        f"the QP had no solution at 2 of {len(run.ticks)} ticks (the robot held still), "
        f"first at t = 0.006 s: {reason}"
    )


def test_sideways_fractions_measure_the_motion_a_unicycle_cannot_make():
    from dualnav.control.robot_run import sideways_fractions

    t = np.linspace(0.0, 1.0, 101)
    heading = 0.3
    forward = np.stack([0.1 * t * np.cos(heading), 0.1 * t * np.sin(heading), 0 * t + heading], 1)
    sideways = np.stack([-0.1 * t * np.sin(heading), 0.1 * t * np.cos(heading), 0 * t + heading], 1)
    # an arc driven as a unicycle (heading tangent to the path), across the +-pi seam
    arc = np.stack([np.cos(t * 2 - 0.5), np.sin(t * 2 - 0.5), t * 2 - 0.5 + np.pi / 2], 1)
    arc[:, 2] = np.angle(np.exp(1j * arc[:, 2]))
    still = np.zeros((101, 3))
    poses = np.stack([forward, sideways, arc, still], axis=1)  # (T, H, 3)
    fractions = sideways_fractions(poses)
    assert fractions[0] == pytest.approx(0.0, abs=1e-12)
    assert fractions[1] == pytest.approx(1.0, abs=1e-12)
    assert fractions[2] < 1e-3  # chord vs tangent at the step's mean heading: second order
    assert np.isnan(fractions[3])  # no path to judge


def test_the_built_ins_move_their_hands_as_unicycles():
    from dualnav.control.robot_run import SIDEWAYS_FRACTION, sideways_fractions

    run = simulate_robot(load_robot_scenario("grasp"), duration=4.0)
    fractions = sideways_fractions(np.array([t.hand_states for t in run.ticks]))
    assert np.all(fractions < 0.1 * SIDEWAYS_FRACTION), fractions
