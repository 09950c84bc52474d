"""The controller's stages in one compiled call: the same tick as its Python methods.

For law (7) with the built-in twist tasks, `Controller.command_hands` measures the hands,
evaluates the law, saturates and sets the commands in one call (`control.targets.
hand_commands`); a controller whose `_hand_ids` is `None` takes the Python methods
(`HandStates.measure`, `commands_into`, `saturate_unicycle`, `set_unicycle_command`).
With a QP of compiled terms only, `Controller._commands_and_qp` runs the hands' and the
fingertips' stages, the QP's assembly and the minimizer in one call (`control.tick_kernel`):
tick for tick the same as the stages one by one, and it leaves to them every tick where an
agent is held or a Python term takes part.
"""

from __future__ import annotations

import numpy as np
import pytest

from dualnav.control.builtin import builtin_text
from dualnav.control.controller import Controller
from dualnav.control.robot_scenario import load_robot_scenario
from dualnav.errors import InvalidParameter
from dualnav.robot_models import load_robot

FIELDS = ("hand_states", "hand_controls", "hand_phi", "hand_goals", "velocity", "q_next")


def pair(robot_name: str, text: str) -> tuple[Controller, Controller]:
    robot = load_robot(robot_name)
    compiled = Controller(robot, load_robot_scenario("s", text))
    python = Controller(robot, load_robot_scenario("s", text))
    python._hand_ids = None
    assert compiled._hand_ids is not None
    return compiled, python


def assert_same_ticks(compiled: Controller, python: Controller, q: np.ndarray) -> object:
    a, b = compiled.step(q), python.step(q)
    for name in FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.reason == b.reason and a.held == b.held and a.status == b.status
    assert [t._command for t in compiled.twist_tasks] == [t._command for t in python.twist_tasks]
    return a


@pytest.mark.parametrize(
    ("robot", "scenario"),
    [
        ("dualnav-bimanual", "grasp"),
        ("dualnav-bimanual", "enclose-obstacle"),
        ("alex_psyonic_hands", "alex-enclose"),
    ],
)
def test_the_hands_stage_in_one_call_is_the_python_methods_one(robot, scenario):
    compiled, python = pair(robot, builtin_text("robot", scenario))
    q = compiled.q0
    for _ in range(40):
        q = assert_same_ticks(compiled, python, q).q_next


def test_a_held_hand_is_held_the_same_way():
    text = builtin_text("robot", "enclose")
    free, _ = pair("dualnav-bimanual", text)
    q = free.q0
    for _ in range(300):  # the left hand moves ~15 cm towards its goal
        q = free.step(q).q_next
    x, y = free.measure_hands(free.configuration)[0, :2].tolist()
    blocked = text + f"\n[[obstacles]]\ncenter = [{x!r}, {y!r}]\nradius = 0.01\n"
    compiled, python = pair("dualnav-bimanual", blocked)
    tick = assert_same_ticks(compiled, python, q)
    assert tick.held == ("left",) and compiled.twist_tasks[0]._command == (0.0, 0.0)


def test_an_undefined_heading_raises_the_same_error():
    compiled, python = pair("dualnav-bimanual", builtin_text("robot", "grasp"))
    messages = []
    for controller in (compiled, python):
        twist = controller.twist_tasks[0]
        rotation = controller.configuration.get_frame_rotation(twist.hand_frame)
        twist.heading_axis = rotation.T @ twist.plane.z  # normal to the work plane
        with pytest.raises(InvalidParameter, match="normal to the work plane") as error:
            controller.step(controller.q0)
        messages.append(str(error.value))
    assert messages[0] == messages[1]


# --- the stages and the QP's assembly in one call (control.tick_kernel) ----------------------
TICK_FIELDS = (
    "hand_states",
    "hand_controls",
    "hand_phi",
    "hand_goals",
    "finger_positions",
    "finger_controls",
    "finger_phi",
    "finger_margins",
    "velocity",
    "q_next",
)


def fused_and_staged(robot_name: str, text: str) -> tuple[Controller, Controller, list[int]]:
    """Two controllers of one scenario: one as built, one whose ticks run stage by stage.

    The third value counts the first one's ticks that took the one call.
    """
    robot = load_robot(robot_name)
    fused = Controller(robot, load_robot_scenario("s", text))
    staged = Controller(robot, load_robot_scenario("s", text))
    staged._commands_and_qp = lambda config, ik: None  # type: ignore[method-assign]
    one_call = fused._commands_and_qp
    taken = [0]

    def counted(config, ik):
        result = one_call(config, ik)
        taken[0] += result is not None
        return result

    fused._commands_and_qp = counted  # type: ignore[method-assign]
    return fused, staged, taken


def assert_same_tick(a, b) -> None:
    for name in TICK_FIELDS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.reason, a.held, a.status, a.hand_separation) == (
        b.reason,
        b.held,
        b.status,
        b.hand_separation,
    )


def same_ticks(fused: Controller, staged: Controller, q: np.ndarray, count: int) -> object:
    """``count`` ticks of both controllers from ``q``, each the same; the last one."""
    for _ in range(count):
        a, b = fused.step(q), staged.step(q)
        assert_same_tick(a, b)
        q = a.q_next
    return a


@pytest.mark.parametrize(
    ("robot", "scenario", "solver"),
    [
        ("dualnav-bimanual", "grasp", "daqp"),
        ("dualnav-bimanual", "grasp", "osqp"),
        ("alex_psyonic_hands", "alex-enclose", "daqp"),
        ("baxter", "baxter-enclose", "daqp"),
    ],
)
def test_the_one_call_tick_is_the_stage_by_stage_tick(robot, scenario, solver):
    text = builtin_text("robot", scenario).replace('solver = "daqp"', f'solver = "{solver}"')
    text = text if "solver =" in text else f'solver = "{solver}"\n' + text
    fused, staged, taken = fused_and_staged(robot, text)
    assert fused.scenario.solver == solver
    q = fused.q0
    q = same_ticks(fused, staged, q, 60).q_next
    # the first tick lays the QP out; every later one is a single call
    assert taken[0] == 59


def test_the_one_call_tick_leaves_a_held_hand_and_python_limits_to_the_stages():
    text = builtin_text("robot", "enclose")
    fused, staged, taken = fused_and_staged("dualnav-bimanual", text)
    q = fused.q0
    for _ in range(300):
        a, b = fused.step(q), staged.step(q)
        q = a.q_next
    assert taken[0] == 299
    x, y = fused.measure_hands(fused.configuration)[0, :2].tolist()
    blocked = text + f"\n[[obstacles]]\ncenter = [{x!r}, {y!r}]\nradius = 0.01\n"
    fused, staged, taken = fused_and_staged("dualnav-bimanual", blocked)
    for _ in range(3):
        a, b = fused.step(q), staged.step(q)
        assert_same_tick(a, b)
    assert a.held == ("left",)
    assert taken[0] == 0  # the obstacle rows are a Python limit: no one-call tick


def test_the_one_call_tick_reads_what_the_stages_wrote_into_the_tasks_own_arrays():
    fused, staged, taken = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    q = fused.q0
    for _ in range(3):
        q = fused.step(q).q_next
        staged.step(q)
    # the tasks keep their own arrays: one a caller holds is the task's
    twist = fused.twist_tasks[0]
    held = twist.compiled_parameters
    fused.step(q)
    assert twist.compiled_parameters is held and twist._command is not None
    assert held[4] == twist._command[0]  # the command the call wrote, read by the task
    # a task whose array is replaced (what a copy's re-binding does) is read anew
    for controller in (fused, staged):
        task = controller.twist_tasks[0]
        task.compiled_parameters = task.compiled_parameters.copy()
        task._rebind_parameters(own_copy=False)
    before = taken[0]
    q = same_ticks(fused, staged, q, 3).q_next
    assert taken[0] == before + 3
    # parameters the call cannot copy as they are (a list): the stages' copy reads them
    for controller in (fused, staged):
        posture = controller.posture_task
        posture.compiled_parameters = (1.5 * posture.compiled_parameters).tolist()
    q = same_ticks(fused, staged, q, 3).q_next
    assert taken[0] == before + 3
    # and back to an array: the call again, reading the new values
    for controller in (fused, staged):
        posture = controller.posture_task
        posture.compiled_parameters = np.array(posture.compiled_parameters)
    q = same_ticks(fused, staged, q, 3).q_next
    assert taken[0] == before + 6
    # the same array made read-only in place (numba would refuse the call): the stages
    for controller in (fused, staged):
        controller.posture_task.compiled_parameters.flags.writeable = False
    q = same_ticks(fused, staged, q, 3).q_next
    assert taken[0] == before + 6


def test_the_one_call_tick_sees_what_is_changed_between_ticks():
    """New laws (as benchmarks/soak.py sets goals), dt, an in-place edit of a held array."""
    from dataclasses import replace

    from dualnav.control.agents import build_hand_navigation
    from dualnav.control.robot_scenario import HandGoal

    fused, staged, taken = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    # held by the caller since before the first solve
    held_costs = [c.hold_tasks[0].cost for c in (fused, staged)]
    q = fused.q0
    for _ in range(5):
        a = fused.step(q)
        staged.step(q)
        q = a.q_next
    for controller, held in zip((fused, staged), held_costs, strict=True):
        first = controller.hand_names[0]
        hands = {**controller.scenario.hands, first: HandGoal(goal=(0.2, 0.1, -3.0))}
        scenario = replace(controller.scenario, hands=hands)
        controller.hand_nav = build_hand_navigation(
            scenario, controller.hand_names, controller.hand_states0
        )[1]
        controller.dt = 0.5 * controller.dt
        held *= 2.0  # in place: the task reads it
    before = taken[0]
    last = same_ticks(fused, staged, q, 10)
    assert taken[0] == before + 10
    assert np.allclose(last.hand_goals[0], [0.2, 0.1, -3.0])
    assert fused.hold_tasks[0].cost is held_costs[0]


def test_the_one_call_tick_leaves_bad_values_to_the_stages_errors():
    fused, staged, _ = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    q = fused.q0
    for controller in (fused, staged):
        controller.step(q)
        controller.scenario.qp["damping"] = float("nan")
        with pytest.raises(InvalidParameter, match="damping = nan"):
            controller.step(q)


def test_a_solution_handed_to_solve_ik_is_checked_as_a_solvers():
    from dualnav.kinematics import prepare_ik, solve_ik

    fused, _, _ = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    q = fused.q0
    for _ in range(3):
        q = fused.step(q).q_next
    config = fused.configuration
    config.update(q)
    problem, _ = prepare_ik(config, fused.tasks, fused.limits, "daqp")
    problem.assemble(config, fused.dt, fused.scenario.qp["damping"])
    args = (config, fused.tasks, fused.limits, fused.dt)
    kwargs = {"damping": fused.scenario.qp["damping"], "assembled": True}
    good = solve_ik(*args, **kwargs)
    assert good.status == "optimal" and not good.info.reason and good.info.scale == 1.0
    assert np.array_equal(
        solve_ik(*args, solution=good.velocity.copy(), **kwargs).velocity, good.velocity
    )
    bad = problem.ub + 1.0  # outside every upper bound
    result = solve_ik(*args, solution=bad, **kwargs)
    assert "violates the constraints" in result.info.reason
    assert np.all(result.velocity <= problem.ub) and np.all(result.velocity >= problem.lb)
    # a solution checked where it was found (the one call's): judged as a solver's
    from dualnav.kinematics import CheckedSolution
    from dualnav.kinematics.qp import ACTIVE_TOLERANCE
    from dualnav.kinematics.qp_problem import slacks_and_clip

    for x, expected in ((good.velocity.copy(), good.velocity), (bad.copy(), None)):
        slacks = np.empty(2 * x.size + problem.h.size)
        violation, active = slacks_and_clip(
            x, problem.lb, problem.ub, problem.G, problem.h, ACTIVE_TOLERANCE, slacks
        )
        checked = solve_ik(*args, solution=CheckedSolution(x, slacks, violation, active), **kwargs)
        if expected is not None:
            assert np.array_equal(checked.velocity, expected) and not checked.info.reason
            assert checked.info.active == good.info.active
        else:
            assert checked.info.reason == result.info.reason
            assert np.array_equal(checked.velocity, result.velocity)
    # arrays not of the problem's sizes or types: checked as a solver's solution instead
    for malformed in (
        CheckedSolution(bad.copy(), np.empty(3), 0.0, 5),
        CheckedSolution(bad.tolist(), slacks, 0.0, 0),
        CheckedSolution(bad.copy(), slacks, float("nan"), 0),
    ):
        judged = solve_ik(*args, solution=malformed, **kwargs)
        assert judged.info.reason == result.info.reason
        assert np.array_equal(judged.velocity, result.velocity)
    nan = np.full(problem.c.size, np.nan)
    slacks = np.empty(2 * nan.size + problem.h.size)
    violation, active = slacks_and_clip(
        nan, problem.lb, problem.ub, problem.G, problem.h, ACTIVE_TOLERANCE, slacks
    )
    nonfinite = solve_ik(*args, solution=CheckedSolution(nan, slacks, violation, active), **kwargs)
    assert "non-finite solution" in nonfinite.info.reason
    assert np.isfinite(nonfinite.velocity).all()


def test_the_one_call_tick_still_applies_after_another_problem_used_its_tasks():
    from dualnav.kinematics import Configuration, solve_ik

    fused, staged, taken = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    q = fused.q0
    for _ in range(3):
        a = fused.step(q)
        staged.step(q)
        q = a.q_next
    other = Configuration(fused.robot.model, q=fused.q0)
    solve_ik(other, fused.tasks, fused.limits, fused.dt)  # the same tasks, another problem
    before = taken[0]
    q = same_ticks(fused, staged, q, 5).q_next
    assert taken[0] == before + 5
