"""The compiled terms' parameters: copies, setters, sharing, subclasses, the safety step.

The cases a review of the compiled assembly found (each failed before its fix): a copy's
attributes must stay views of its own parameters, the setters validate what they write,
tasks shared by two models' problems, subclasses that set attributes early or override a
method, references changed in place. Compared, as in ``test_term_plan.py``, with the
objects' Python twins.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_kinematics import inline_start  # noqa: E402
from test_qp import INLINE_CASES, make_stack  # noqa: E402
from test_term_plan import (  # noqa: E402
    DT,
    Damped,
    Halfspace,
    assembled,
    assert_same_qp,
    python_twin,
    stacks,
)

from dualnav.errors import InvalidParameter  # noqa: E402
from dualnav.kinematics import Configuration, IKProblem, PostureTask  # noqa: E402


@pytest.mark.parametrize("how", ["copy", "deepcopy", "pickle"])
def test_copies_keep_their_parameters_linked_to_their_own_compiled_term(how):
    import copy
    import pickle

    case = INLINE_CASES[0]
    q0 = inline_start(case.model)
    reference = pin.integrate(case.model, q0, np.full(case.model.nv, 0.2))
    stack = make_stack(case, q0, posture_reference=reference, posture_cost=1e-2)
    items = [*stack.tasks, *stack.limits]
    before = assembled(stack.configuration, stack.tasks, stack.limits)
    make = {
        "copy": copy.copy,
        "deepcopy": copy.deepcopy,
        "pickle": lambda item: pickle.loads(pickle.dumps(item)),
    }[how]
    copies = [make(item) for item in items]
    twins = [python_twin(make(item)) for item in items]
    n_tasks = len(stack.tasks)
    for group in (copies, twins):  # the same changes, through the copies' attributes
        group[0].cost = [3.0, 2.0, 1.0]
        group[0].set_unicycle_command(0.1, 0.4)
        group[2].gain = 7.0
        group[n_tasks - 1].gain = 2.5  # the posture
        group[n_tasks].position_gain = 0.5  # the joint limits
        group[n_tasks + 1].alpha = 0.25  # the fingers
    problem = assembled(stack.configuration, copies[:n_tasks], copies[n_tasks:])
    expected = assembled(stack.configuration, twins[:n_tasks], twins[n_tasks:])
    assert_same_qp(problem, expected)
    # the originals are untouched
    assert_same_qp(assembled(stack.configuration, stack.tasks, stack.limits), before)
    assert items[2].gain == 5.0 and copies[2].gain == 7.0


def one_axis_model(kinds):
    model = pin.Model()
    parent = 0
    for k, kind in enumerate(kinds):
        placement = pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0]))
        parent = model.addJoint(parent, kind(), placement, f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return model


def test_a_posture_task_shared_by_two_models_with_one_nq():
    """4 revolute joints (nv 4), and an unbounded one plus 2 (nq 4, nv 3): one task for both."""
    a = one_axis_model([pin.JointModelRZ] * 4)
    b = one_axis_model([pin.JointModelRUBZ, pin.JointModelRZ, pin.JointModelRZ])
    assert a.nq == b.nq == 4 and (a.nv, b.nv) == (4, 3)
    reference = np.array([1.0, 0.0, 0.1, 0.1])  # unit (cos, sin) for b's first joint
    posture = PostureTask(reference, cost=0.3, gain=2.0)
    problems = [IKProblem([posture], []), IKProblem([posture], [])]
    q = np.array([np.cos(0.4), np.sin(0.4), 0.4, 0.4])
    for model, problem in [(a, problems[0]), (b, problems[1])] * 2:
        configuration = Configuration(model, q=q)
        problem.assemble(configuration, DT, 0.0)
        fresh = PostureTask(reference, cost=0.3, gain=2.0)
        assert_same_qp(problem, assembled(configuration, [fresh], [], damping=0.0))


def test_a_finger_constraint_subclass_changing_its_values_changes_its_margins():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    limit = stack.limits[1]
    base = type(limit)

    class Shifted(base):
        def _evaluate(self, configuration, jacobian):
            values, gradients = super()._evaluate(configuration, jacobian)
            return values + 0.5, gradients

    shifted = python_twin(make_stack(case, inline_start(case.model)).limits[1])
    shifted.__class__ = Shifted
    configuration = stack.configuration
    assert np.allclose(
        shifted.compute_margins(configuration) - limit.compute_margins(configuration), 0.5
    )


def test_references_changed_in_place_reach_both_paths():
    case = INLINE_CASES[0]
    built_in, twins = stacks(case, inline_start(case.model))
    problem = IKProblem(built_in.tasks, built_in.limits)
    for stack in (built_in, twins):
        stack.tips[0].references = [0.01, np.nan, 0.001]
    problem.assemble(built_in.configuration, DT, 1e-6)
    for stack in (built_in, twins):
        stack.tips[0].references[1] = 0.02  # a row that held none now holds one
        stack.tips[1].references = None
    problem.assemble(built_in.configuration, DT, 1e-6)
    assert_same_qp(problem, assembled(twins.configuration, twins.tasks, twins.limits))
    for stack in (built_in, twins):
        stack.tips[0].references[:] = np.nan  # none left: the task holds no reference
    assert built_in.tips[0].references is None
    problem.assemble(built_in.configuration, DT, 1e-6)
    assert_same_qp(problem, assembled(twins.configuration, twins.tasks, twins.limits))


def test_parameters_set_before_the_base_init_and_tasks_that_change_size():
    from dualnav.kinematics import HandSeparation, PlanarTwistTask

    class Early(PlanarTwistTask):
        def __init__(self, *args):
            self.gain = 0.0  # before the base class's __init__, as a subclass may
            self.cost = 2.0
            super().__init__(*args)

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    twist = stack.twists[0]
    early = Early(twist.hand_frame, twist.heading_axis, twist.plane)
    assert early.gain == 0.0 and np.array_equal(early.cost, [1.0, 1.0, 1.0])

    class EarlyAlpha(HandSeparation):
        def __init__(self, *args):
            self.alpha = 0.3
            super().__init__(*args)

    assert EarlyAlpha("left_hand", "right_hand", 0.1).alpha == 0.5

    class Growing(Damped):  # a custom task whose number of rows changes
        def resize(self, rows):
            self.dimension = rows
            self.cost = np.ones(rows)

    task = Growing(case.model.nv)
    task.resize(3)
    assert task.cost.shape == (3,)


def test_the_new_setters_refuse_bad_values_by_name():
    from dualnav.kinematics.agent_states import PlaneAxes

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    joints, fingers = stack.limits[0], stack.limits[1]
    with pytest.raises(InvalidParameter, match=r"velocity_limit .*expected a number or"):
        joints.velocity_limit = np.ones(3)
    with pytest.raises(InvalidParameter, match=r"offsets = nan: expected a finite number"):
        fingers.offsets = np.nan
    with pytest.raises(InvalidParameter, match=r"offsets .*expected a finite number or 12"):
        fingers.offsets = np.ones(5)
    twist = stack.twists[0]
    plane = twist.plane
    for bad in (
        PlaneAxes(np.full(3, np.nan), plane.x, plane.y, plane.z),
        PlaneAxes(plane.origin, plane.x, plane.x, plane.z),
        PlaneAxes(np.float64(0.0), plane.x, plane.y, plane.z),
    ):
        with pytest.raises(InvalidParameter, match="work plane"):
            twist.plane = bad
    twist.plane = plane._replace(z=-plane.z)  # a wrong normal is recomputed, not kept
    assert np.allclose(twist.plane.z, np.cross(plane.x, plane.y))
    twist.gain = np.array([0.0])  # one number in an array, as before
    with pytest.raises(InvalidParameter, match=r"gain = \[1.0, 2.0\]"):
        twist.gain = [1.0, 2.0]
    with pytest.raises(InvalidParameter, match="hand_frame of PlanarTwistTask is fixed"):
        twist.hand_frame = "right_hand"
    from dualnav.kinematics.tasks.planar_twist_task import HandStates

    assert HandStates([]).measure(stack.configuration).shape == (0, 3)


def test_the_safety_step_refuses_margins_that_change_size_and_nan_margins():
    from dualnav.kinematics import safe_step

    case = INLINE_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    velocity = np.zeros(case.model.nv)

    class Shrinking(Halfspace):
        def compute_margins(self, at):
            # negative at the candidate (so the current ones are read), one fewer there
            return -np.ones(2) if at is configuration else -np.ones(1)

    with pytest.raises(InvalidParameter, match=r"margins: 2 at the configuration, 1 at the"):
        safe_step(configuration, velocity, DT, [Shrinking()])

    class Undefined(Halfspace):
        def compute_margins(self, at):
            return np.array([np.nan])

    assert safe_step(configuration, velocity + 0.1, DT, [Undefined()])[1] == 0.0  # refused


def test_the_safety_steps_compiled_check_gives_compute_margins_values_and_defers_to_them():
    """Candidates checked through `compiled_margins` are `compute_margins` bit for bit; a
    custom limit, a subclass overriding the values, or a custom set function is read through
    `compute_margins` (the compiled check is not asked of them)."""
    from dualnav.kinematics.safety import SafetyCheck, collect_margins

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    fingers = stack.limits[1]
    configuration = stack.configuration
    rng = np.random.default_rng(5)
    check = SafetyCheck([fingers])
    for _ in range(20):
        q = pin.integrate(case.model, configuration.q, rng.uniform(-0.3, 0.3, case.model.nv))
        candidate = Configuration(case.model, q=q)
        margins = check.candidate_margins(candidate)
        assert check._functions is not None  # the compiled path was taken
        assert np.array_equal(margins, collect_margins(candidate, [fingers]))
    twice = SafetyCheck([fingers, fingers])  # two compiled functions, into their slices
    assert np.array_equal(
        twice.candidate_margins(candidate), collect_margins(candidate, [fingers, fingers])
    )
    # with a Python limit next to it, every margin through compute_margins
    mixed = SafetyCheck([fingers, Halfspace()])
    assert np.array_equal(
        mixed.candidate_margins(configuration),
        collect_margins(configuration, [fingers, Halfspace()]),
    )
    assert mixed._functions is None

    class Shifted(type(fingers)):
        def compute_margins(self, at):
            return super().compute_margins(at) + 0.5

    shifted = make_stack(case, inline_start(case.model)).limits[1]
    shifted.__class__ = Shifted
    assert shifted.compiled_margins(configuration) is None
    assert np.allclose(
        SafetyCheck([shifted]).candidate_margins(configuration)
        - fingers.compute_margins(configuration),
        0.5,
    )
    # the set margins read back from the overriding values, after the QP stored its own
    shifted.compute_qp_inequalities(configuration, DT)
    fingers.compute_qp_inequalities(configuration, DT)
    assert not np.allclose(
        shifted.compute_set_margins(configuration), fingers.compute_set_margins(configuration)
    )


def test_the_safety_step_refuses_a_negative_or_fractional_number_of_halvings():
    from dualnav.kinematics import safe_step

    case = INLINE_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    velocity = np.zeros(case.model.nv)
    for bad in (-1, 2.5):
        with pytest.raises(InvalidParameter, match=f"max_halvings = {bad!r}"):
            safe_step(configuration, velocity, DT, [Halfspace()], bad)
    with pytest.raises(TypeError):  # as before the compiled integration: not a scalar step
        configuration.integrate(velocity, np.array([DT]))
