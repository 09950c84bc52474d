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
    for _ in range(60):
        a, b = fused.step(q), staged.step(q)
        assert_same_tick(a, b)
        q = a.q_next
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


def test_the_one_call_tick_reads_what_the_stages_wrote_and_falls_back_on_a_replaced_array():
    fused, staged, taken = fused_and_staged("dualnav-bimanual", builtin_text("robot", "grasp"))
    q = fused.q0
    for _ in range(3):
        q = fused.step(q).q_next
        staged.step(q)
    from dualnav.kinematics import prepare_ik

    problem, _ = prepare_ik(fused.configuration, fused.tasks, fused.limits, "daqp")
    plan = problem.plan
    # every owner's parameters are views of the plan's array: the assembly reads them as is
    assert plan.live() is plan.own_live
    for owner in plan.owners:
        assert np.shares_memory(owner.compiled_parameters, plan.own_live)
    # a task whose parameters are replaced (what a copy does) is concatenated: the one call
    # no longer applies, and the stages see the new array
    twist = fused.twist_tasks[0]
    twist.compiled_parameters = twist.compiled_parameters.copy()
    twist._rebind_parameters(own_copy=False)
    before = taken[0]
    a, b = fused.step(q), staged.step(q)
    assert taken[0] == before and plan.live() is not plan.own_live
    assert_same_tick(a, b)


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
