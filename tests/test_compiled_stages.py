"""The controller's hands stage in one compiled call: the same tick as its Python methods.

For law (7) with the built-in twist tasks, `Controller.command_hands` measures the hands,
evaluates the law, saturates and sets the commands in one call (`control.targets.
hand_commands`); a controller whose `_hand_ids` is `None` takes the Python methods
(`HandStates.measure`, `commands_into`, `saturate_unicycle`, `set_unicycle_command`).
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
