"""The built-in tasks and limits as compiled terms: the same QP as their Python methods.

Every built-in task and limit is assembled by one compiled call
(:mod:`dualnav.kinematics.term_kernel`). Each test compares that assembly with the one of
*Python twins*: the same objects whose class overrides one of its arithmetic methods (by
calling the original), which the QP then evaluates through the Python methods, as it does
any custom task.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_kinematics import ROBOT_CASES, inline_start  # noqa: E402
from test_qp import INLINE_CASES, make_stack  # noqa: E402

from dualnav.errors import InvalidParameter  # noqa: E402
from dualnav.kinematics import Configuration, IKProblem, PostureTask, solve_ik  # noqa: E402
from dualnav.kinematics.limits.limit import Limit  # noqa: E402
from dualnav.kinematics.tasks.task import Task  # noqa: E402

DT = 0.01
ARRAYS = ("P", "c", "G", "h", "lb", "ub")


def python_twin(item):
    """``item`` with a class that overrides one arithmetic method (calling the original)."""
    base = type(item)
    name = "compute_rows" if isinstance(item, Task) else "compute_qp_inequalities"
    original = getattr(base, name)

    def method(self, *args):
        return original(self, *args)

    item.__class__ = type(f"Python{base.__name__}", (base,), {name: method})
    return item


def assembled(configuration, tasks, limits, damping=1e-6):
    problem = IKProblem(tasks, limits)
    problem.assemble(configuration, DT, damping)
    return problem


def assert_same_qp(compiled, python, atol=1e-13):
    for name in ARRAYS:
        a, b = getattr(compiled, name), getattr(python, name)
        assert a.shape == b.shape, name
        scale = max(1.0, float(np.max(np.abs(b[np.isfinite(b)]), initial=0.0)))
        finite = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), finite), name
        assert np.array_equal(a[~finite], b[~finite]), name  # the same infinities
        assert np.max(np.abs(a[finite] - b[finite]), initial=0.0) <= atol * scale, name
    assert compiled.names == python.names


def stacks(case, q, **kwargs):
    """Two equal stacks of tasks and limits: built-in, and every item a Python twin."""
    built_in = make_stack(case, q, **kwargs)
    twins = make_stack(case, q, **kwargs)
    for item in [*twins.tasks, *twins.limits]:
        python_twin(item)
    return built_in, twins


def set_targets(stack, rng):
    for twist in stack.twists:
        twist.set_unicycle_command(rng.uniform(-0.2, 0.2), rng.uniform(-1.0, 1.0))
    for hold in stack.holds:
        hold.set_feedforward(rng.uniform(-0.1, 0.1, 3))
    for tip in stack.tips:
        tip.set_feedforward(rng.uniform(-0.05, 0.05, tip.dimension))


@pytest.mark.parametrize("case", INLINE_CASES, ids=[c.name for c in INLINE_CASES])
def test_the_compiled_assembly_is_the_python_methods_one(case):
    q0 = inline_start(case.model)
    reference = pin.integrate(case.model, q0, np.full(case.model.nv, 0.2))
    built_in, twins = stacks(case, q0, posture_reference=reference, posture_cost=1e-2)
    problem = IKProblem(built_in.tasks, built_in.limits)
    problem.assemble(built_in.configuration, DT, 1e-6)
    assert len(problem.plan.owners) == len(built_in.tasks) + 2  # + joint limits and fingers
    twin_problem = assembled(twins.configuration, twins.tasks, twins.limits)
    assert not twin_problem.plan.owners  # every twin through its Python methods
    rng = np.random.default_rng(11)
    for _ in range(6):
        q = case.random_q(rng, 0.15)
        for stack in (built_in, twins):
            stack.configuration.update(q)
        seed = int(rng.integers(1 << 30))
        set_targets(built_in, np.random.default_rng(seed))
        set_targets(twins, np.random.default_rng(seed))
        problem.assemble(built_in.configuration, DT, 1e-6)
        expected = assembled(twins.configuration, twins.tasks, twins.limits)
        assert_same_qp(problem, expected)
        assert np.array_equal(problem.P, problem.P.T)
        # the finger limit's margins are kept from the assembly, as its Python method keeps them
        assert np.array_equal(
            built_in.limits[1].compute_margins(built_in.configuration),
            twins.limits[1].compute_margins(twins.configuration),
        )


@pytest.mark.parametrize("name", ["dualnav-bimanual", "alex_psyonic_hands"])
def test_the_controllers_qp_is_the_python_methods_one_along_a_run(name):
    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    import tick

    from dualnav.control.controller import Controller
    from dualnav.control.robot_scenario import load_robot_scenario
    from dualnav.robot_models import load_robot

    robot = load_robot(name)
    text = tick.scenario_text(robot, name, "daqp")
    compiled = Controller(robot, load_robot_scenario(name, text))
    python = Controller(robot, load_robot_scenario(name, text))
    for item in [*python.tasks, *python.limits]:
        python_twin(item)
    q = compiled.q0
    for _ in range(30):
        a, b = compiled.step(q), python.step(q)
        problem = IKProblem(compiled.tasks, compiled.limits)
        problem.assemble(compiled.configuration, compiled.dt, compiled.scenario.qp["damping"])
        expected = IKProblem(python.tasks, python.limits)
        expected.assemble(python.configuration, python.dt, python.scenario.qp["damping"])
        assert_same_qp(problem, expected)
        assert np.allclose(a.velocity, b.velocity, rtol=0.0, atol=1e-9)
        assert np.array_equal(a.finger_margins, b.finger_margins)
        q = a.q_next


def test_parameters_changed_through_attributes_reach_the_compiled_terms():
    case = INLINE_CASES[0]
    q0 = inline_start(case.model)
    reference = pin.integrate(case.model, q0, np.full(case.model.nv, 0.2))
    built_in, twins = stacks(case, q0, posture_reference=reference, posture_cost=1e-2)
    problem = IKProblem(built_in.tasks, built_in.limits)

    def check():
        problem.assemble(built_in.configuration, DT, 1e-6)
        assert_same_qp(problem, assembled(twins.configuration, twins.tasks, twins.limits))

    check()
    rotated = pin.exp3(np.array([0.0, 0.0, 0.3]))
    changes = [
        lambda s: setattr(s.twists[0], "cost", [2.0, 3.0, 4.0]),
        lambda s: s.twists[1].cost.__setitem__(0, 7.0),  # in place
        lambda s: setattr(s.twists[0], "heading_axis", [1.0, 0.2, 0.0]),
        lambda s: s.twists[1].set_feedforward([0.1, -0.1, 0.5]),
        lambda s: setattr(
            s.holds[0],
            "plane",
            s.holds[0].plane._replace(
                x=rotated @ s.holds[0].plane.x, y=rotated @ s.holds[0].plane.y
            ),
        ),
        lambda s: setattr(s.twists[0], "plane", s.holds[0].plane),
        lambda s: setattr(s.holds[0], "height", s.holds[0].height + 0.02),
        lambda s: setattr(s.holds[1], "gain", 9.0),
        lambda s: setattr(s.holds[1], "normal_in_hand", [0.1, 0.0, 1.0]),
        lambda s: setattr(s.tips[0], "references", [0.01, np.nan, 0.002]),
        lambda s: setattr(s.tips[1], "gain", 4.0),
        lambda s: setattr(s.posture, "reference", s.posture.reference + 0.1),
        lambda s: setattr(s.posture, "gain", 3.0),
        lambda s: setattr(s.posture, "cost", 0.5),
        lambda s: setattr(s.limits[0], "velocity_limit", 0.3),
        lambda s: setattr(s.limits[0], "position_gain", 0.5),
        lambda s: setattr(s.limits[1], "alpha", 0.2),
        lambda s: setattr(s.limits[1], "offsets", 1e-4),
    ]
    for number, change in enumerate(changes):
        change(built_in)
        change(twins)
        try:
            check()
        except AssertionError as exc:
            raise AssertionError(f"after change {number}: {exc}") from None


def test_an_undefined_heading_raises_the_tasks_own_error():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    twist = stack.twists[0]
    rotation = configuration.get_frame_rotation(twist.hand_frame)
    twist.heading_axis = rotation.T @ twist.plane.z  # the plane normal, seen from the hand
    with pytest.raises(InvalidParameter) as compiled:
        solve_ik(configuration, stack.tasks, stack.limits, DT)
    with pytest.raises(InvalidParameter) as python:
        twist.compute_rows(configuration)
    assert str(compiled.value) == str(python.value)
    assert "normal to the work plane" in str(compiled.value)


class Damped(Task):
    """A custom task (no compiled term): damp two joints."""

    def __init__(self, nv):
        super().__init__(2, [0.3, 0.5], gain=0.0)
        self.nv = nv

    def compute_error(self, configuration):
        return np.zeros(2)

    def compute_jacobian(self, configuration):
        jacobian = np.zeros((2, self.nv))
        jacobian[0, 1] = jacobian[1, 3] = 1.0
        return jacobian


class Halfspace(Limit):
    """A custom limit (no compiled term): a velocity bound and one row."""

    name = "halfspace"

    def compute_qp_bounds(self, configuration, dt):
        nv = configuration.nv
        return np.full(nv, -0.4), np.full(nv, 0.25)

    def compute_qp_inequalities(self, configuration, dt):
        G = np.zeros((1, configuration.nv))
        G[0, 2] = 1.0
        return G, np.array([0.1])

    def compute_margins(self, configuration):
        return np.ones(1)

    def margin_names(self):
        return ("halfspace: row",)


def test_custom_tasks_and_limits_between_built_in_ones_join_the_same_qp():
    case = INLINE_CASES[1]
    q0 = inline_start(case.model)
    built_in, twins = stacks(case, q0)
    nv = case.model.nv
    tasks = [*built_in.tasks[:2], Damped(nv), *built_in.tasks[2:]]
    twin_tasks = [*twins.tasks[:2], Damped(nv), *twins.tasks[2:]]
    limits = [built_in.limits[0], Halfspace(), *built_in.limits[1:]]
    twin_limits = [twins.limits[0], Halfspace(), *twins.limits[1:]]
    problem = assembled(built_in.configuration, tasks, limits)
    expected = assembled(twins.configuration, twin_tasks, twin_limits)
    assert_same_qp(problem, expected)  # the cost's terms in another order: rounding only
    assert expected.ub.max() == 0.25 and problem.names[2 * nv] == "halfspace: row 0"


def test_compiled_parameters_of_the_wrong_size_are_refused_naming_the_task():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    solve_ik(stack.configuration, stack.tasks, stack.limits, DT)
    stack.twists[0].compiled_parameters = np.zeros(5)
    with pytest.raises(InvalidParameter, match=r"PlanarTwistTask: its compiled parameters have"):
        solve_ik(stack.configuration, stack.tasks, stack.limits, DT)


def test_a_posture_task_on_a_free_flyer_model_keeps_its_python_methods():
    model = ROBOT_CASES[3].model  # the sample humanoid: a free-flyer root
    assert model.joints[1].nq == 7
    configuration = Configuration(model)
    reference = pin.integrate(model, pin.neutral(model), np.full(model.nv, 0.1))
    posture = PostureTask(reference, cost=0.2, gain=1.0)
    assert posture.compiled_term(configuration) is None
    problem = assembled(configuration, [posture], [])
    jacobian, target = posture.compute_rows(configuration)
    assert np.allclose(problem.P, 0.2 * jacobian.T @ jacobian + 1e-6 * np.eye(model.nv))
    assert np.allclose(problem.c, -0.2 * jacobian.T @ target)


@pytest.mark.parametrize("case", INLINE_CASES, ids=[c.name for c in INLINE_CASES])
def test_the_finger_margins_at_a_new_state_are_the_python_evaluations(case):
    """The safety step's margins at each candidate: one compiled call, same values."""
    stack = make_stack(case, inline_start(case.model))
    limit = stack.limits[1]
    configuration = stack.configuration
    rng = np.random.default_rng(5)
    for _ in range(8):
        configuration.update(case.random_q(rng, 0.3))
        margins = limit.compute_margins(configuration)  # compiled: nothing cached yet
        expected = limit._evaluate(configuration, jacobian=False)[0]
        assert np.array_equal(margins, expected)
        assert np.array_equal(limit.compute_margins(configuration), margins)  # cached copy


def test_the_hand_states_measured_at_once_are_each_tasks_own():
    from dualnav.kinematics.tasks.planar_twist_task import HandStates

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    states = HandStates(stack.twists)
    other = make_stack(case, configuration.q).twists[0]
    base = type(other)
    other.__class__ = type(
        "Measured", (base,), {"compute_value": lambda s, c: base.compute_value(s, c)}
    )
    assert not HandStates([other]).compiled and states.compiled
    rng = np.random.default_rng(2)
    for _ in range(5):
        configuration.update(case.random_q(rng, 0.3))
        expected = np.array([task.compute_value(configuration) for task in stack.twists])
        assert np.array_equal(states.measure(configuration), expected)
    stack.twists[1].heading_axis = (
        configuration.get_frame_rotation(stack.twists[1].hand_frame).T @ stack.twists[1].plane.z
    )
    with pytest.raises(InvalidParameter, match="normal to the work plane"):
        states.measure(configuration)
