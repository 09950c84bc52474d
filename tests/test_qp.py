"""The differential-IK QP: assembly, tracking, infeasibility policy, safety (EQUATIONS.md §D.3)."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import qpsolvers

sys.path.insert(0, str(Path(__file__).parent))

from test_kinematics import (  # noqa: E402
    ROBOT_CASES,
    RobotCase,
    finger_limits,
    inline_start,
    work_plane,
)

from dualnav.errors import InvalidParameter  # noqa: E402
from dualnav.kinematics import (  # noqa: E402
    Configuration,
    FingertipTask,
    HandSeparation,
    JointLimits,
    PlanarTwistTask,
    PlaneHoldTask,
    PostureTask,
    build_ik,
    safe_step,
    solve_ik,
)

SOLVERS = sorted(qpsolvers.available_solvers)
INLINE_CASES = [case for case in ROBOT_CASES if case.start is not None]
DT = 0.01


@dataclass
class Stack:
    """The tasks and limits of one dual-arm tick."""

    configuration: Configuration
    twists: list = field(default_factory=list)
    holds: list = field(default_factory=list)
    tips: list = field(default_factory=list)
    posture: PostureTask | None = None
    limits: list = field(default_factory=list)

    @property
    def tasks(self):
        return self.twists + self.holds + self.tips + ([self.posture] if self.posture else [])


def make_stack(case: RobotCase, q, alpha=0.5, posture_reference=None, posture_cost=1e-4):
    model = case.model
    configuration = Configuration(model, q=q)
    stack = Stack(configuration)
    for hand in case.hands:
        plane = work_plane(configuration, hand)
        stack.twists.append(PlanarTwistTask(hand.frame, hand.heading_axis, plane))
        stack.holds.append(
            PlaneHoldTask.from_configuration(configuration, hand.frame, plane, gain=5.0)
        )
        for tip in hand.tips:
            # planar: rows f_x, f_y, f_n; 3-D fingers have no rigid normal: weight it lightly
            normal_cost = 100.0 if case.finger_model == "planar" else 0.0
            stack.tips.append(
                FingertipTask(
                    hand.frame, tip, hand.plane_x, hand.plane_y, cost=100.0, normal_cost=normal_cost
                )
            )
    if posture_reference is not None:
        stack.posture = PostureTask(posture_reference, cost=posture_cost, gain=1.0)
    stack.limits = [
        JointLimits(model),
        finger_limits(case, alpha=alpha, start=configuration),
        HandSeparation(case.hands[0].frame, case.hands[1].frame, 0.1, alpha=alpha),
    ]
    return stack


def tracking_error(stack: Stack, velocity) -> float:
    """Worst |J qdot - v*| over the tracked rows (the rows with a positive cost)."""
    configuration = stack.configuration
    return max(
        float(
            np.max(
                np.abs(
                    task.compute_jacobian(configuration) @ velocity
                    - task.compute_target_velocity(configuration)
                )[task.cost > 0]
            )
        )
        for task in stack.tasks
    )


# ----------------------------------------------------------------------------- assembly
def test_build_ik_returns_the_unsolved_problem_in_one_piece():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    problem = build_ik(stack.configuration, stack.tasks, stack.limits, DT)
    nv = case.model.nv
    assert problem.P.shape == (nv, nv) and np.allclose(problem.P, problem.P.T)
    assert problem.G.shape == (3 * 4 + 1, nv) and problem.h.shape == (13,)
    assert problem.lb.shape == problem.ub.shape == (nv,)
    expected_P = 1e-12 * np.eye(nv)
    for task in stack.tasks:
        expected_P += task.compute_qp_objective(stack.configuration)[0]
    assert np.allclose(problem.P, expected_P)


def test_an_unknown_solver_is_refused_with_the_installed_list():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    with pytest.raises(InvalidParameter) as error:
        solve_ik(stack.configuration, stack.tasks, stack.limits, DT, solver="cplex")
    assert str(error.value) == (
        "QP solver 'cplex' is not installed; installed solvers: " + ", ".join(SOLVERS)
    )


# ----------------------------------------------------------------------------- tracking
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", INLINE_CASES, ids=[c.name for c in INLINE_CASES])
def test_feasible_targets_are_tracked_exactly_by_every_solver(case, solver):
    rng = np.random.default_rng(11)
    for _ in range(3):
        stack = make_stack(case, inline_start(case.model))
        for twist in stack.twists:
            twist.set_unicycle_command(rng.uniform(-0.05, 0.05), rng.uniform(-0.2, 0.2))
        for tip in stack.tips:
            tip.set_target_velocity(rng.uniform(-2e-3, 2e-3, 2))
        result = solve_ik(stack.configuration, stack.tasks, stack.limits, DT, solver=solver)
        assert result.status == "optimal" and result.info.active == ()
        assert result.info.scale == 1.0
        assert tracking_error(stack, result.velocity) <= 1e-6


def test_with_the_only_task_already_met_the_velocity_is_zero():
    case = INLINE_CASES[0]
    q = inline_start(case.model)
    configuration = Configuration(case.model, q=q)
    result = solve_ik(
        configuration, [PostureTask(q, cost=1.0)], [JointLimits(case.model)], DT, solver="daqp"
    )
    assert result.status == "optimal" and np.max(np.abs(result.velocity)) < 1e-12


# ----------------------------------------------------------------------------- policy
def infeasible_stack(case):
    """A fingertip 2 mm beyond d_max with joints too slow to bring it back in one tick."""
    model = case.model
    q = inline_start(model)
    j2 = model.joints[model.getJointId("left_f0_j2")].idx_q
    q[j2] = 0.2  # nearly straight finger: rho ~ 0.0218 > d_max = 0.02
    stack = make_stack(case, q)
    stack.limits[0] = JointLimits(model, velocity_limit=1e-3)
    return stack


@pytest.mark.parametrize("solver", SOLVERS)
def test_an_infeasible_tick_falls_back_to_the_relaxed_problem(solver):
    case = INLINE_CASES[0]
    stack = infeasible_stack(case)
    margins = stack.limits[1].compute_margins(stack.configuration)
    assert margins[0] < 0  # the start violates d_max of left_f0
    result = solve_ik(stack.configuration, stack.tasks, stack.limits, DT, solver=solver)
    assert result.status == "relaxed" and result.info.used_slack
    assert result.info.max_slack > 0 and result.info.reason
    lb, ub = stack.limits[0].compute_qp_bounds(stack.configuration, DT)
    assert np.all(result.velocity >= lb - 1e-12) and np.all(result.velocity <= ub + 1e-12)
    after = Configuration(case.model, q=result.q_next)
    assert stack.limits[1].compute_margins(after)[0] >= margins[0]  # not worse


def test_when_every_solve_fails_the_command_is_zero_and_says_why():
    case = INLINE_CASES[0]
    stack = infeasible_stack(case)
    result = solve_ik(stack.configuration, stack.tasks, stack.limits, DT, solver="osqp", max_iter=1)
    assert result.status == "zero" and np.array_equal(result.velocity, np.zeros(case.model.nv))
    assert "osqp found no solution" in result.info.reason
    assert "relaxed problem" in result.info.reason
    assert np.array_equal(result.q_next, stack.configuration.q)


def test_the_active_constraints_are_named():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model), alpha=1.0)
    stack.tips[0].set_target_velocity(np.array([1.0, 0.0]))  # straight out, past d_max
    configuration = stack.configuration
    for _ in range(40):
        result = solve_ik(configuration, stack.tasks, stack.limits, DT, solver="daqp")
        configuration.update(result.q_next)
    assert any(name.startswith("fingers: left_f0_tip") for name in result.info.active)


# ----------------------------------------------------------------------------- safety
def test_the_safety_step_scales_a_step_that_would_cross_a_constraint():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    velocity = np.zeros(case.model.nv)
    velocity[case.model.joints[case.model.getJointId("left_f0_j2")].idx_v] = -100.0
    q_next, scale = safe_step(configuration, velocity, DT, stack.limits)
    assert 0.0 < scale < 1.0
    after = Configuration(case.model, q=q_next)
    for limit in stack.limits:
        assert np.all(limit.compute_margins(after) >= 0.0)


def test_the_safety_step_from_outside_a_set_accepts_no_worse_and_refuses_nan():
    """A margin already negative may not decrease; a NaN margin is never acceptable."""
    from dualnav.kinematics.limits.limit import Limit

    case = INLINE_CASES[0]
    model = case.model
    joint = model.joints[1]

    class Linear(Limit):  # margin = q_j - a, or NaN
        name = "linear"

        def __init__(self, a, nan=False):
            self.a, self.nan = a, nan

        def compute_margins(self, configuration):
            value = configuration.q[joint.idx_q] - self.a
            return np.array([np.nan if self.nan else value, 1.0])

        def margin_names(self):
            return ("linear", "slack")

    configuration = Configuration(model, q=inline_start(model))
    q_j = configuration.q[joint.idx_q]
    velocity = np.zeros(model.nv)
    velocity[joint.idx_v] = 1.0
    outside = Linear(q_j + 0.5)  # margin -0.5 now
    _, scale = safe_step(configuration, velocity, DT, [outside])
    assert scale == 1.0  # -0.5 + 0.01: still negative, but no worse
    _, scale = safe_step(configuration, -velocity, DT, [outside])
    assert scale == 0.0  # decreasing at every scale: refused
    inside = Linear(q_j - 0.004)  # margin 0.004: a full or a half step would cross it
    q_next, scale = safe_step(configuration, -velocity, DT, [inside])
    assert scale == 0.25 and q_next[joint.idx_q] - inside.a >= 0.0
    _, scale = safe_step(configuration, velocity, DT, [Linear(0.0, nan=True)])
    assert scale == 0.0


# ----------------------------------------------------------------------------- closed loop
@dataclass
class LoopStats:
    ticks: int = 0
    relaxed: int = 0
    zero: int = 0
    scaled: int = 0
    worst_joint: float = np.inf
    worst_finger: float = np.inf
    worst_separation: float = np.inf
    times: list = field(default_factory=list)
    finger_min: np.ndarray | None = None  # per constraint row, over all ticks
    joint_min: np.ndarray | None = None  # per joint-limit margin, over all ticks


def closed_loop(case: RobotCase, solver: str, runs: int, ticks: int, seed: int) -> LoopStats:
    """Random targets, re-drawn every 20 ticks, pushing into every joint and finger limit."""
    model = case.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    stats = LoopStats()
    for run in range(runs):
        rng = np.random.default_rng(seed + run)
        q0 = inline_start(model)
        beyond = np.where(rng.random(model.nq) < 0.5, upper + 1.0, lower - 1.0)
        stack = make_stack(
            case,
            q0,
            alpha=rng.uniform(0.2, 1.0),
            posture_reference=beyond,
            posture_cost=rng.choice([1e-4, 1e-2, 1.0]),
        )
        configuration = stack.configuration
        for tick in range(ticks):
            if tick % 20 == 0:
                for twist in stack.twists:
                    twist.set_unicycle_command(rng.uniform(-0.5, 0.5), rng.uniform(-2.0, 2.0))
                for tip in stack.tips:
                    tip.set_target_velocity(rng.normal(size=2) * rng.choice([0.01, 0.1]))
            result = solve_ik(configuration, stack.tasks, stack.limits, DT, solver=solver)
            assert np.all(np.isfinite(result.velocity)) and np.all(np.isfinite(result.q_next))
            stats.ticks += 1
            stats.relaxed += result.status == "relaxed"
            stats.zero += result.status == "zero"
            stats.scaled += result.info.scale < 1.0
            stats.times.append(result.info.solve_time)
            q = result.q_next
            stats.worst_joint = min(
                stats.worst_joint, float(np.min(q - lower)), float(np.min(upper - q))
            )
            configuration.update(q)
            fingers = stack.limits[1].compute_margins(configuration)
            joints = stack.limits[0].compute_margins(configuration)
            stats.finger_min = (
                fingers if stats.finger_min is None else np.minimum(stats.finger_min, fingers)
            )
            stats.joint_min = (
                joints if stats.joint_min is None else np.minimum(stats.joint_min, joints)
            )
            stats.worst_finger = min(stats.worst_finger, float(np.min(fingers)))
            stats.worst_separation = min(
                stats.worst_separation, float(stack.limits[2].compute_margins(configuration)[0])
            )
    return stats


LOOPS = [("inline-planar", "daqp", 20, 200), ("inline-3d", "daqp", 5, 100)] + [
    ("inline-planar", s, 2, 100) for s in SOLVERS if s != "daqp"
]


@pytest.mark.parametrize(("case_name", "solver", "runs", "ticks"), LOOPS)
def test_random_closed_loops_never_leave_the_joint_limits_or_the_sectors(
    case_name, solver, runs, ticks
):
    case = next(c for c in INLINE_CASES if c.name == case_name)
    stats = closed_loop(case, solver, runs, ticks, seed=100)
    offsets = make_stack(case, inline_start(case.model)).limits[1].offsets
    touched_fingers = stats.finger_min <= 2.0 * offsets
    touched_joints = stats.joint_min <= 1e-6
    print(
        f"\n{case_name} {solver}: {stats.ticks} ticks, relaxed {stats.relaxed}, "
        f"zero {stats.zero}, scaled {stats.scaled}, worst joint margin {stats.worst_joint:.3g}, "
        f"worst finger margin {stats.worst_finger:.3g}, worst separation "
        f"{stats.worst_separation:.3g}, solve {1e6 * np.mean(stats.times):.0f} us, "
        f"finger rows reached {touched_fingers.sum()}/{touched_fingers.size}, joint limits "
        f"reached {touched_joints.sum()}/{touched_joints.size}"
    )
    assert stats.worst_joint >= 0.0  # exact, not merely to 1e-9
    assert stats.worst_finger >= 0.0 and stats.worst_separation >= 0.0
    assert stats.zero <= stats.ticks // 100
    if runs >= 20:  # the long run pushes into every finger constraint
        assert np.all(touched_fingers)


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_pushed_beyond_its_limits_every_joint_stops_exactly_at_them(side):
    case = INLINE_CASES[0]
    model = case.model
    limit = model.upperPositionLimit if side == "upper" else model.lowerPositionLimit
    configuration = Configuration(model, q=inline_start(model))
    tasks = [PostureTask(limit + (1.0 if side == "upper" else -1.0), cost=1.0, gain=1.0)]
    limits = [JointLimits(model)]
    for _ in range(60):
        result = solve_ik(configuration, tasks, limits, 0.05, solver="daqp")
        q = result.q_next
        assert np.all(q <= model.upperPositionLimit) and np.all(q >= model.lowerPositionLimit)
        configuration.update(q)
    assert np.array_equal(configuration.q, limit)
