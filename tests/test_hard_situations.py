"""Legal but hard situations: each is handled, the loop never raises (issue 6).

Goals outside the allowed set, infeasible QPs, a singular (straight) arm, goals far out of
reach, a start at the goal, the critical points of each law, and short versions of the
soak and random-run benchmarks (``benchmarks/soak.py``, ``benchmarks/random_runs.py``).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dualnav import Controller, DualnavWarning, load_robot, load_robot_scenario
from dualnav.navigation import (
    DynamicNavigation,
    DynamicParams,
    FingerNavigation,
    FingerParams,
    Formation,
    NonholonomicNavigation,
    NonholonomicParams,
    Sector,
)

sys.path.insert(0, str(Path(__file__).parent))

from test_bad_inputs_robot import GRASP, _joint_on_d_min_boundary  # noqa: E402

BENCHMARKS = Path(__file__).parent.parent / "benchmarks"
JOINT_TOLERANCE = 1e-9
LEFT_GOAL = "goal = [0.1, 0.0, -3.141592653589793]"


def _benchmark(name: str):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@functools.cache
def robot():
    return load_robot("dualnav-bimanual")


def scenario(text: str, duration: float = 10.0):
    return load_robot_scenario("hard", text.replace("duration = 0.01", f"duration = {duration}"))


def joint_margin(q: np.ndarray) -> float:
    model = robot().model
    return min(
        float(np.min(q - model.lowerPositionLimit)), float(np.min(model.upperPositionLimit - q))
    )


def closed_loop(controller: Controller, ticks: int, q: np.ndarray | None = None):
    """Run ``ticks`` ticks; every tick must be finite. Returns the ticks."""
    q = controller.q0 if q is None else q
    out = []
    for _ in range(ticks):
        tick = controller.step(q)
        for value in (
            tick.velocity,
            tick.q_next,
            tick.hand_states,
            tick.finger_margins,
            tick.finger_positions,
            tick.hand_controls,
            tick.finger_controls,
        ):
            assert np.all(np.isfinite(value))
        assert tick.status in ("optimal", "relaxed", "zero")
        out.append(tick)
        q = tick.q_next
    return out


def index_of(joint: str) -> int:
    model = robot().model
    return model.joints[model.getJointId(joint)].idx_q


# --------------------------------------------------------------------------------------
# Goals the robot cannot reach


def test_finger_goals_far_outside_their_sectors_stop_safely_inside():
    text = GRASP
    for old, new in (
        ("left.index = { goal = [0.057436, -0.008072] }", "left.index = { goal = [-0.5, 0.3] }"),
        ("left.thumb = { goal = [0.049187, -0.030735] }", "left.thumb = { goal = [0.3, -0.3] }"),
        ("right.middle = { goal = [0.049187, -0.030735] }", "right.middle = { goal = [0.0, 0.0] }"),
    ):
        text = text.replace(old, new)
    controller = Controller(robot(), scenario(text))
    ticks = closed_loop(controller, 500)
    margins = np.array([t.finger_margins for t in ticks])
    assert margins.min() >= 0.0
    final = ticks[-1]
    assert final.finger_margins.min() > 0.0  # strictly inside, not on the boundary
    moved = np.linalg.norm(ticks[-1].finger_positions - ticks[-10].finger_positions, axis=1)
    assert moved.max() < 1e-4  # stopped: under 0.1 mm in the last 9 ticks


def test_hand_goals_far_out_of_reach_hold_the_joint_limits_for_a_long_time():
    text = GRASP.replace("dt = 0.002", "dt = 0.01").replace(LEFT_GOAL, "goal = [1.5, 1.5, 0.0]")
    controller = Controller(robot(), scenario(text, duration=100.0))
    ticks = closed_loop(controller, 700)  # 7 s, most of it pressed against the limits
    margins = np.array([joint_margin(t.q_next) for t in ticks])
    assert margins.min() >= -JOINT_TOLERANCE
    assert np.mean(margins < 1e-6) > 0.5  # a joint was held at its limit most of the time
    assert min(t.finger_margins.min() for t in ticks) >= 0.0


def test_a_straight_singular_arm_is_driven_without_nan_or_runaway_velocities():
    model = robot().model
    assert model.upperPositionLimit[index_of("left_elbow")] == 0.0  # straight = at the limit
    text = GRASP + "\n[initial]\njoints = { left_elbow = 0.0, right_elbow = 0.0 }\n"
    controller = Controller(robot(), scenario(text))
    ticks = closed_loop(controller, 400)
    assert all(t.status == "optimal" for t in ticks)
    assert min(joint_margin(t.q_next) for t in ticks) >= -JOINT_TOLERANCE
    # The QP's velocity bounds hold at the singularity: no runaway joint speed.
    assert np.all(np.abs([t.velocity for t in ticks]) <= model.velocityLimit + 1e-12)
    errors = [np.linalg.norm(t.hand_states[0, :2] - t.hand_goals[0, :2]) for t in ticks]
    # The leader makes progress from the singularity (it does not converge: see the README).
    assert errors[-1] < 0.8 * errors[0]


# --------------------------------------------------------------------------------------
# Infeasible QPs: a safe command, the reason in the tick, the run goes on


def test_contradictory_constraints_are_relaxed_and_the_run_continues():
    text = GRASP + "\n[qp]\nhand_separation = 2.0\n"  # the hands are 0.5 m apart
    with pytest.warns(DualnavWarning, match="not below the hands' start separation"):
        controller = Controller(robot(), scenario(text))
    ticks = closed_loop(controller, 100)
    assert {t.status for t in ticks} <= {"relaxed", "zero"}
    assert all(t.reason for t in ticks)
    # the reason names the row that could not be met
    assert all("relaxed: hand_separation" in t.reason for t in ticks if t.status == "relaxed")
    # ... and the joint bounds that held it: arm joints (which move the hands), the finger
    # joints resting at their lower bounds do not move the row and are not named
    finger_joints = {j for h in robot().description.hands for f in h.fingers for j in f.joints}
    for t in ticks:
        if t.status == "relaxed":
            held = t.reason.split("held by the bounds of: ")[1].split("; ")[0].split(", ")
            joints = [name.rsplit(" ", 1)[0] for name in held if not name.endswith("more")]
            assert joints and not finger_joints & set(joints), t.reason
    assert min(joint_margin(t.q_next) for t in ticks) >= -JOINT_TOLERANCE
    assert min(t.finger_margins.min() for t in ticks) >= 0.0
    assert max(np.abs(t.velocity).max() for t in ticks) <= np.max(robot().model.velocityLimit)


def test_a_fingertip_measured_exactly_on_its_boundary_is_held_and_comes_back_inside():
    controller = Controller(robot(), scenario(GRASP))
    q = controller.q0.copy()
    q[index_of("left_index_joint2")] = _joint_on_d_min_boundary()
    ticks = closed_loop(controller, 20, q)
    first = ticks[0]
    assert first.finger_margins[0, 1] <= 0.0  # on the d_min circle (to the last ulp)
    assert "left.index" in first.reason and "d_min" in first.reason and "holding it" in first.reason
    d_min_margins = [t.finger_margins[0, 1] for t in ticks]
    assert all(
        b >= a for a, b in zip(d_min_margins, d_min_margins[1:], strict=False)
    )  # never worse
    assert d_min_margins[-1] > 0.0


def test_a_fingertip_pushed_outside_by_a_disturbance_recovers_under_a_relaxed_qp():
    controller = Controller(robot(), scenario(GRASP))
    q = controller.q0.copy()
    q[index_of("left_index_joint2")] = 1.92  # about 4 mm inside d_min: outside the sector
    ticks = closed_loop(controller, 40, q)
    assert ticks[0].finger_margins[0, 1] < -1e-3
    assert ticks[0].status == "relaxed" and "d_min is violated" in ticks[0].reason
    d_min_margins = [t.finger_margins[0, 1] for t in ticks]
    assert all(b >= a for a, b in zip(d_min_margins, d_min_margins[1:], strict=False))
    assert d_min_margins[-1] > 0.0 and ticks[-1].status == "optimal"
    assert min(joint_margin(t.q_next) for t in ticks) >= -JOINT_TOLERANCE


# --------------------------------------------------------------------------------------
# At the goal: zero command


def test_hands_started_at_their_goals_get_a_zero_command_and_stay():
    base = GRASP.split("[arms]")[0]
    start = Controller(robot(), scenario(base)).hand_states0
    text = (
        base + '[arms]\nlaw = "nonholonomic"\n'
        f"left = {{ goal = {start[0].tolist()!r} }}\nright = {{ goal = {start[1].tolist()!r} }}\n"
    )
    controller = Controller(robot(), scenario(text))
    ticks = closed_loop(controller, 100)
    for tick in ticks:
        assert np.all(tick.hand_controls == 0.0) and np.all(tick.hand_phi == 0.0)
        assert np.abs(tick.velocity).max() < 1e-12
    assert np.abs(ticks[-1].q_next - controller.q0).max() < 1e-12


def test_a_leader_and_follower_at_their_goals_are_a_critical_point_of_law_7():
    law = NonholonomicNavigation(
        NonholonomicParams(),
        [np.array([0.1, 0.0, -math.pi]), None],
        [None, Formation.mirror_y_axis(0)],
    )
    poses = np.array([[0.1, 0.0, -math.pi], [-0.1, 0.0, 0.0]])
    for i in range(2):
        control = law.control(i, poses)
        assert control.phi == 0.0 and np.all(control.gradient == 0.0)
        assert control.u == 0.0 and control.omega == 0.0


def test_at_the_goal_position_with_a_wrong_heading_law_7_turns_in_place():
    law = NonholonomicNavigation(NonholonomicParams(), [np.array([0.0, 0.0, 0.0])], [None])
    poses = np.array([[0.0, 0.0, 1.0]])
    control = law.control(0, poses)
    assert control.gradient[0] == 0.0 and control.gradient[1] == 0.0  # grad_q phi = 0 (§A.8)
    assert control.theta_nh == 1.0 and control.u == 0.0  # theta_nh := theta, no translation
    assert control.branch == "descend" and control.omega < 0.0  # towards theta_d = 0
    theta, phi = 1.0, control.phi
    for _ in range(2000):  # Euler in theta alone: phi decreases to 0 without NaN
        theta += 1e-3 * law.control(0, [[0.0, 0.0, theta]]).omega
        new_phi = law.evaluate(0, [[0.0, 0.0, theta]]).phi
        assert math.isfinite(new_phi) and new_phi <= phi + 1e-15
        phi = new_phi
    assert abs(theta) < 0.02  # slow at the end: phi_theta vanishes with theta


def test_a_fingertip_at_its_goal_is_a_critical_point_of_law_12():
    sector = Sector.from_degrees(0.0, 30.0, 0.01, 0.02)
    law = FingerNavigation(
        FingerParams(k=2.0, K=1e-3, spacing=0.001), [sector, sector], [[0.015, 0.0], [0.015, 0.004]]
    )
    positions = np.array([[0.015, 0.0], [0.015, 0.004]])
    for i in range(2):
        value = law.evaluate(i, positions)
        assert value.phi == 0.0 and np.all(value.gradient == 0.0)
        assert np.all(law.control(i, positions) == 0.0)


@pytest.mark.parametrize("rho", [1e-3, 1e-40, 1e-100, 1e-155, 1e-160])
def test_a_fingertip_closing_on_a_goal_at_the_hand_with_d_min_0_stays_finite(rho):
    # Goal and factor rho^2 vanish together: (c N / k) and B / b_m under- and overflowed.
    law = FingerNavigation(
        FingerParams(k=2.0), [Sector.from_degrees(0.0, 5.0, 0.0, 0.005)], [[0.0, 0.0]]
    )
    position = np.array([[rho, 0.01 * rho]])
    value = law.evaluate(0, position)
    assert 0.0 <= value.phi <= 1.0 and np.all(np.isfinite(value.gradient))
    assert np.all(np.isfinite(law.control(0, position)))


def test_a_dynamic_agent_at_its_goal_and_at_rest_only_turns_to_its_heading():
    law = DynamicNavigation(DynamicParams(), [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]], [0.01, 0.01])
    states = np.array([[0.5, 0.0, 0.4, 0.0], [-0.5, 0.0, 0.0, 0.0]])
    control = law.control(0, states, 0.0)
    assert control.phi == 0.0 and np.all(control.gradient == 0.0)
    assert control.theta_nh == 0.0 and control.u == 0.0 and control.Kz == 0.0
    assert control.omega == pytest.approx(-DynamicParams().Ktheta * 0.4)
    second = law.control(1, states, 0.0)
    assert second.u == 0.0 and second.omega == 0.0


# --------------------------------------------------------------------------------------
# Short soak and random runs


def test_a_short_soak_keeps_its_margins_without_drift_and_its_memory_bounded():
    soak = _benchmark("soak")
    # Two goal sets in turn every 0.5 s: a periodic input, so the fingers' margins repeat.
    result = soak.run_soak(ticks=2000, period_s=0.5, samples=16, trace=False, cycle=2)
    assert result.nan_ticks == 0 and result.goal_changes == 8
    assert result.worst_joint_margin() >= -JOINT_TOLERANCE
    assert np.all(result.worst_finger_margin() >= 0.0)
    fingers = np.array([i.finger_margin for i in result.intervals])
    # One input period is 4 intervals; after the first two periods the margins repeat.
    np.testing.assert_allclose(fingers[8:], fingers[4:-4], rtol=0.0, atol=1e-9)
    objects = [i.objects for i in result.intervals]
    assert objects[-1] - objects[0] < 200  # one object kept per tick would be 1875
    assert result.intervals[-1].rss_mb - result.intervals[0].rss_mb < 5.0


def test_short_random_runs_never_violate_a_limit_or_raise():
    runs = _benchmark("random_runs")
    totals = runs.random_runs(runs=5, ticks=200, seed=1)
    assert totals.runs == 5 and totals.ticks == 1000, totals.failures
    assert totals.exceptions == 0 and totals.nan_ticks == 0, totals.failures
    assert totals.joint_violations == 0 and totals.worst_joint_margin >= -JOINT_TOLERANCE
    assert totals.negative_finger_margins == 0 and totals.worst_finger_margin >= 0.0


# --------------------------------------------------------------------------------------
# §B.6 spacing on the robot: the law's factor and the QP's rows keep it


@pytest.mark.parametrize("gain", [1.0, 10.0])
def test_the_fingertip_spacing_holds_at_every_tick_on_the_robot(gain):
    # index and middle sent to goals 13.8 mm apart, at the facing edges of their sectors,
    # with a 20 mm spacing: they cannot both arrive, and must stop 20 mm apart. With k = 50
    # the spacing factor is stiff: without the QP's spacing rows, K = 10 broke it by
    # 1.6e-5 m (765 ticks with the law held); the rows keep the pair 1 % beyond it
    spacing = 0.02
    goals = {
        "index": (0.066 * math.cos(math.radians(14)), 0.066 * math.sin(math.radians(14))),
        "middle": (0.066 * math.cos(math.radians(26)), 0.066 * math.sin(math.radians(26))),
    }
    text = GRASP.replace(
        'params = { k = 2.0, K = 0.01, angle = "abs" }',
        f'params = {{ k = 50.0, K = {gain}, angle = "abs", spacing = {spacing} }}',
    )
    for name, (x, y) in goals.items():
        text = "\n".join(
            f"left.{name} = {{ goal = [{x:.6f}, {y:.6f}] }}"
            if line.startswith(f"left.{name} =")
            else line
            for line in text.splitlines()
        )
    controller = Controller(robot(), scenario(text))
    assert any(limit.name == "finger_spacing" for limit in controller.limits)
    ticks = closed_loop(controller, 1500)
    gaps = [
        np.linalg.norm(t.finger_positions[0, :2] - t.finger_positions[1, :2]) - spacing
        for t in ticks
    ]
    assert min(gaps) >= 0.0, min(gaps)
    assert not any(t.held for t in ticks)  # the law never met a violated factor
    assert min(t.finger_margins.min() for t in ticks) >= 0.0
    # they did close in on each other (26 mm beyond the spacing at the start)
    assert gaps[0] > 0.025 and gaps[-1] < 0.01, (gaps[0], gaps[-1])


def test_a_robot_finger_law_flat_at_its_start_is_warned():
    tick = _benchmark("tick")
    alex = load_robot("alex_psyonic_hands")
    text = builtin_text_robot("alex-enclose") + "\n[fingers]\n"
    text += 'params = { k = 2.0, K = 0.01, angle = "abs", spacing = 0.001 }\n'
    text += "\n".join(tick.finger_goals(alex)) + "\n"
    with pytest.warns(DualnavWarning) as record:
        Controller(alex, load_robot_scenario("flat", text))
    messages = [str(w.message) for w in record]
    for hand in ("left", "right"):  # one warning per hand, naming its flat fingertips
        assert any(m.startswith(f"law (12) is flat at the start of {hand}.") for m in messages)
    assert all("spacing factors of s = 0.001 m" in m for m in messages)


def builtin_text_robot(name: str) -> str:
    from dualnav.control.builtin import builtin_text

    return builtin_text("robot", name)


def test_a_hand_pushed_into_an_obstacle_is_held_and_the_other_hand_still_driven():
    # the hands' law is evaluated for both at once; the one it cannot evaluate is held for
    # the reason its own evaluation gives, the other gets its law (7) command as before
    from dualnav.control.builtin import builtin_text

    text = builtin_text("robot", "enclose")
    robot = load_robot("dualnav-bimanual")
    free = Controller(robot, load_robot_scenario("enclose", text))
    q = free.q0
    for _ in range(300):  # the left hand moves ~15 cm towards its goal
        q = free.step(q).q_next
    x, y = free.measure_hands(free.configuration)[0, :2].tolist()
    blocked = text + f"\n[[obstacles]]\ncenter = [{x!r}, {y!r}]\nradius = 0.01\n"
    controller = Controller(robot, load_robot_scenario("enclose", blocked))  # start: clear
    tick = controller.step(q)
    assert tick.held == ("left",)
    assert tick.reason.startswith("hand left: obstacle 0 (center (")
    assert "for agent 'left' is violated" in tick.reason and "holding it" in tick.reason
    assert tick.hand_controls[0].tolist() == [0.0, 0.0] and tick.hand_phi[0] == 1.0
    assert controller.twist_tasks[0]._command == (0.0, 0.0)
    right = controller.hand_nav.control(1, tick.hand_states)
    assert tick.hand_controls[1].tolist() == [right.u, right.omega]
    assert tick.hand_phi[1] == right.phi > 0.0
    np.testing.assert_array_equal(tick.hand_goals[1], controller.hand_nav.goal(1, tick.hand_states))
    # the obstacle's QP row is violated too: relaxed, with the joint limits kept
    assert tick.status == "relaxed" and np.isfinite(tick.q_next).all()
