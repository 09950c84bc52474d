"""Property-based tests (hypothesis) over random scenarios of every law and of the robot.

For random planar scenarios of §A (starts, goals, obstacles), §B (sectors, goals, some
outside the sector) and §C (agents), and random fingertip goals on the bundled robot:
no NaN, phi in [0, 1], the constraints are never crossed along a trajectory, the joint
limits hold. Each test bounds its examples and its simulated time.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from dualnav.control.planar_scenario import load_planar_scenario
from dualnav.control.planar_simulator import simulate_planar
from dualnav.navigation import (
    CircleObstacle,
    DynamicNavigation,
    DynamicParams,
    FingerNavigation,
    FingerParams,
    Formation,
    NonholonomicNavigation,
    NonholonomicParams,
    Sector,
)

# Derandomized, no example database: every run draws the same examples.
SLOW = settings(
    deadline=None,
    max_examples=30,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
FAST = settings(
    deadline=None,
    max_examples=150,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.filter_too_much],
)

coordinate = st.floats(-0.9, 0.9, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
pose = st.tuples(coordinate, coordinate, angle)
obstacle = st.tuples(coordinate, coordinate, st.floats(0.02, 0.2))
k_values = st.sampled_from([2.0, 4.0, 80.0, 90.0])


def _toml_list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def assert_trajectory_is_sane(result) -> None:
    assert result.status == "completed", result.message
    for array in (result.states, result.phi, result.controls, result.goals):
        assert np.all(np.isfinite(array))
    assert np.all(result.phi >= 0.0) and np.all(result.phi <= 1.0)


# --------------------------------------------------------------------------------------
# §A: random starts, goals and obstacles


@st.composite
def nonholonomic_scenarios(draw):
    # k must exceed the number of factors (pseudo-obstacle, pair, obstacles: each ~ d^2):
    # else phi -> 0 at infinity in the unbounded plane and the agents flee (u ~ Kz d^2).
    k = draw(st.sampled_from([10.0, 80.0]))
    leader_start, follower_start = draw(pose), draw(pose)
    leader_goal = draw(pose)
    obstacles = draw(st.lists(obstacle, max_size=2))
    starts = [leader_start[:2], follower_start[:2]]
    assume(math.dist(*starts) > 0.02)
    for cx, cy, r in obstacles:
        for p in starts:
            assume(math.dist(p, (cx, cy)) > r + 0.01)
        assume(math.dist(leader_goal[:2], (cx, cy)) > r)
    follow = draw(st.booleans())
    follower_goal = draw(pose)
    text = (
        f'name = "prop-a"\nlaw = "nonholonomic"\nduration = 0.3\ndt = 0.05\n\n'
        f"[params]\nk = {k}\nKc = 0.1\nKu = 1.0\nKomega = 10.0\nKz = 1.0\n\n"
        f'[[agents]]\nname = "leader"\nstart = {_toml_list(leader_start)}\n'
        f"goal = {_toml_list(leader_goal)}\n\n"
        f'[[agents]]\nname = "follower"\nstart = {_toml_list(follower_start)}\n'
    )
    if follow:
        text += 'follow = { agent = "leader" }\n'
    else:
        for cx, cy, r in obstacles:
            assume(math.dist(follower_goal[:2], (cx, cy)) > r)
        text += f"goal = {_toml_list(follower_goal)}\n"
    for cx, cy, r in obstacles:
        text += f"\n[[obstacles]]\ncenter = {_toml_list((cx, cy))}\nradius = {r!r}\n"
    return text


@SLOW
@given(nonholonomic_scenarios())
def test_random_nonholonomic_runs_never_collide_and_keep_phi_in_0_1(text):
    scenario = load_planar_scenario("prop-a", text)
    result = simulate_planar(scenario)
    assert_trajectory_is_sane(result)
    tracker = result.tracker
    assert np.all(tracker.min_agent_distance > 0.0)
    if scenario.obstacles:
        assert np.all(tracker.min_obstacle_clearance > 0.0)


@FAST
@given(k_values, st.lists(pose, min_size=2, max_size=3), pose, st.lists(obstacle, max_size=2))
@pytest.mark.filterwarnings("ignore::dualnav.errors.DualnavWarning")  # small k on purpose
def test_the_nonholonomic_law_is_finite_with_phi_in_0_1_wherever_it_is_defined(
    k, poses, goal, obstacles
):
    n = len(poses)
    formations = [None] + [Formation.mirror_y_axis(0)] * (n - 1)
    law = NonholonomicNavigation(
        NonholonomicParams(k=k),
        [np.array(goal)] + [None] * (n - 1),
        formations,
        [CircleObstacle(np.array(o[:2]), o[2]) for o in obstacles],
    )
    table = np.array(poses)
    for i in range(n):
        assume(all(value > 0.0 for _, value in law.factors(i, table)))
        control = law.control(i, table)
        assert 0.0 <= control.phi <= 1.0
        assert all(math.isfinite(v) for v in (control.u, control.omega, control.S, control.Delta))
        assert np.all(np.isfinite(control.gradient))


# --------------------------------------------------------------------------------------
# §B: random sectors and goals (goals may lie outside: the finger stops inside)


@st.composite
def finger_agents(draw):
    center = draw(st.floats(-180.0, 180.0))
    half = draw(st.floats(5.0, 80.0))
    # d_min >= 2 mm: with d_min = 0 and a goal at the hand the flow spins ever faster
    # (grad theta ~ 1/rho) into the singular point rho = 0 and a run never ends (README).
    d_min = draw(st.floats(0.002, 0.04))
    d_max = d_min + draw(st.floats(0.005, 0.04))
    rho = d_min + (d_max - d_min) * draw(st.floats(0.1, 0.9))
    theta = math.radians(center + half * draw(st.floats(-0.9, 0.9)))
    goal = (draw(st.floats(-2.0, 2.0)) * d_max, draw(st.floats(-2.0, 2.0)) * d_max)
    return (rho * math.cos(theta), rho * math.sin(theta)), goal, (center, half, d_min, d_max)


@SLOW
@given(
    st.lists(finger_agents(), min_size=1, max_size=3),
    st.sampled_from([2.0, 4.0]),
    st.sampled_from(["abs", "signed"]),
)
def test_random_fingers_never_leave_their_sectors(agents, k, variant):
    text = (
        f'name = "prop-b"\nlaw = "fingers"\nduration = 1.0\ndt = 0.1\n\n'
        f'[params]\nk = {k}\nK = 1e-3\nangle = "{variant}"\n'
    )
    for j, (start, goal, (center, half, d_min, d_max)) in enumerate(agents):
        text += (
            f'\n[[agents]]\nname = "f{j}"\nstart = {_toml_list(start)}\n'
            f"goal = {_toml_list(goal)}\nsector = {{ center_deg = {center!r}, "
            f"half_angle_deg = {half!r}, d_min = {d_min!r}, d_max = {d_max!r} }}\n"
        )
    result = simulate_planar(load_planar_scenario("prop-b", text))
    assert_trajectory_is_sane(result)
    assert np.all(result.tracker.min_margin >= 0.0), result.tracker.min_margin


@FAST
@given(finger_agents(), st.floats(0.0, 1.0), st.floats(-1.0, 1.0), k_values)
def test_the_finger_law_is_finite_with_phi_in_0_1_inside_the_sector(agent, u, v, k):
    _, goal, (center, half, d_min, d_max) = agent
    law = FingerNavigation(
        FingerParams(k=k), [Sector.from_degrees(center, half, d_min, d_max)], [goal]
    )
    rho = d_min + (d_max - d_min) * u  # anywhere, including on the boundary
    theta = math.radians(center + half * v)
    position = np.array([[rho * math.cos(theta), rho * math.sin(theta)]])
    assume(all(value > 0.0 for _, value in law.factors(0, position)))
    value = law.evaluate(0, position)
    assert 0.0 <= value.phi <= 1.0 and np.all(np.isfinite(value.gradient))
    assert np.all(np.isfinite(law.control(0, position)))


# --------------------------------------------------------------------------------------
# §C: random agents in the workspace


@st.composite
def dynamic_scenarios(draw):
    n = draw(st.integers(2, 3))
    radius = 0.01
    points = st.tuples(st.floats(-0.7, 0.7), st.floats(-0.7, 0.7))
    starts = [draw(points) for _ in range(n)]
    goals = [draw(points) for _ in range(n)]
    for group in (starts, goals):
        for a in range(n):
            for b in range(a):
                assume(math.dist(group[a], group[b]) > 2 * radius + 0.02)
    text = 'name = "prop-c"\nlaw = "dynamic"\nduration = 0.2\ndt = 0.002\n\n[params]\n'
    for j in range(n):
        start = (*starts[j], draw(angle), 0.0)
        goal = (*goals[j], draw(angle))
        text += (
            f'\n[[agents]]\nname = "a{j}"\nstart = {_toml_list(start)}\n'
            f"goal = {_toml_list(goal)}\nradius = {radius}\n"
        )
    return text


@SLOW
@given(dynamic_scenarios())
def test_random_dynamic_runs_never_collide_or_leave_the_workspace(text):
    result = simulate_planar(load_planar_scenario("prop-c", text))
    assert_trajectory_is_sane(result)
    assert np.all(result.tracker.min_agent_distance > 0.0)
    assert np.all(np.hypot(result.states[..., 0], result.states[..., 1]) < 1.0)


@FAST
@given(
    st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=3),
    st.lists(st.tuples(coordinate, coordinate, angle), min_size=3, max_size=3),
    st.sampled_from(["rvf", "product"]),
    st.sampled_from([2.0, 90.0]),
)
def test_the_dynamic_law_is_finite_with_phi_in_0_1_wherever_it_is_defined(
    positions, goals, obstacle_function, k
):
    n = len(positions)
    assume(all(math.hypot(*p) < 0.99 for p in positions))  # inside the workspace, R_w = 1
    law = DynamicNavigation(
        DynamicParams(k=k, obstacle_function=obstacle_function), goals[:n], [0.01] * n
    )
    states = np.array([[x, y, 0.3, 0.1] for x, y in positions])
    for i in range(n):
        assume(all(math.dist(positions[i], positions[j]) > 0.02 for j in range(n) if j != i))
        control = law.control(i, states, 0.0)
        assert 0.0 <= control.phi <= 1.0
        assert all(math.isfinite(v) for v in (control.u, control.omega, control.S, control.Kz))


# --------------------------------------------------------------------------------------
# The robot: random fingertip goals, in and far outside the sectors


@functools.cache
def _robot_and_scenario():
    from dualnav import load_robot, load_robot_scenario

    text = """name = "prop-robot"
robot = "dualnav-bimanual"
duration = 1.0
dt = 0.01
"""
    return load_robot("dualnav-bimanual"), load_robot_scenario("prop-robot", text)


finger_goal = st.tuples(st.floats(0.0, 0.15), st.floats(-math.pi, math.pi))


@settings(deadline=None, max_examples=15, derandomize=True, database=None)
@given(st.lists(finger_goal, min_size=6, max_size=6))
def test_random_robot_finger_goals_keep_sectors_and_joint_limits(goals):
    from dataclasses import replace

    from dualnav import Controller
    from dualnav.control.robot_scenario import FingerGoal

    robot, base = _robot_and_scenario()
    polar = iter(goals)
    fingers = {}
    for hand in robot.description.hands:
        fingers[hand.name] = {}
        for finger in hand.fingers:
            rho, phi = next(polar)
            fingers[hand.name][finger.name] = FingerGoal((rho * math.cos(phi), rho * math.sin(phi)))
    controller = Controller(robot, replace(base, fingers=fingers))
    model = robot.model
    q = controller.q0
    for _ in range(40):
        tick = controller.step(q)
        q = tick.q_next
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(tick.finger_margins))
        assert tick.finger_margins.min() >= 0.0
        assert np.all(q >= model.lowerPositionLimit - 1e-9)
        assert np.all(q <= model.upperPositionLimit + 1e-9)
        phi = tick.finger_phi[np.isfinite(tick.finger_phi)]
        assert np.all((phi >= 0.0) & (phi <= 1.0))
