"""What a new user trips on in the Python API (found by trying the README as one)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import dualnav
from dualnav import (
    Controller,
    DualnavWarning,
    InvalidParameter,
    load_planar_scenario,
    load_robot,
    load_robot_scenario,
    simulate_planar,
    simulate_robot,
)
from dualnav.control.builtin import builtin_text


def test_the_names_the_readme_uses_are_importable_from_dualnav():
    for name in ("DualnavWarning", "Tick", "Controller", "simulate_robot"):
        assert name in dualnav.__all__ and getattr(dualnav, name) is not None
    assert dualnav.Tick.__name__ == "Tick"


def test_load_planar_scenario_takes_a_builtin_name_like_load_robot_scenario():
    assert load_planar_scenario("s0-fig1").name == "s0-fig1"
    assert load_robot_scenario("grasp").name == "grasp"


def test_simulate_robot_with_its_arguments_swapped_says_so():
    robot = load_robot("dualnav-bimanual")
    with pytest.raises(InvalidParameter, match=r"scenario is a Robot, expected a RobotScenario"):
        simulate_robot(robot, load_robot_scenario("grasp"))  # type: ignore[arg-type]


def test_a_start_beyond_a_joint_limit_is_accepted_with_a_warning_and_driven_back():
    robot = load_robot("dualnav-bimanual")
    scenario = load_robot_scenario("grasp")
    model = robot.model
    q0 = Controller(robot, scenario).q0.copy()
    index = model.joints[model.getJointId("left_elbow")].idx_q
    q0[index] = model.upperPositionLimit[index] + 0.05
    with pytest.warns(DualnavWarning, match=r"q0: joint left_elbow = 0.05 is beyond its upper"):
        controller = Controller(robot, scenario, q0=q0)
    q = controller.q0
    for _ in range(50):
        q = controller.step(q).q_next
    assert q[index] <= model.upperPositionLimit[index] + 1e-9  # back inside


def test_a_hand_separation_above_the_start_separation_is_warned():
    text = builtin_text("robot", "grasp") + "\n[qp]\nhand_separation = 2.0\n"
    with pytest.warns(DualnavWarning, match=r"qp.hand_separation = 2 m is not below the hands'"):
        Controller(load_robot("dualnav-bimanual"), load_robot_scenario("sep", text))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DualnavWarning)
        ok = builtin_text("robot", "grasp") + "\n[qp]\nhand_separation = 0.1\n"
        Controller(load_robot("dualnav-bimanual"), load_robot_scenario("sep", ok))


def test_a_robot_path_is_relative_to_the_scenario_file_and_a_typo_fails_at_load(
    tmp_path, monkeypatch
):
    from dualnav.errors import ScenarioError
    from dualnav.robot_models.loader import BUNDLED

    folder = tmp_path / "experiment"
    folder.mkdir()
    source = BUNDLED["dualnav-bimanual"]
    for item in source.parent.iterdir():
        (folder / item.name).write_bytes(item.read_bytes())
    text = builtin_text("robot", "grasp").replace('"dualnav-bimanual"', f'"{source.name}"')
    (folder / "scenario.toml").write_text(text)
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    scenario = load_robot_scenario("experiment/scenario.toml")
    assert scenario.robot == str((folder / source.name).resolve())
    assert load_robot(scenario.robot).model.nq == 26
    with pytest.raises(
        ScenarioError,
        match=r"robot = 'dualnav-bimanul' \(did you mean 'dualnav-bimanual'\?\): not a bundled",
    ):
        load_robot_scenario("typo", text.replace(f'"{source.name}"', '"dualnav-bimanul"'))


def test_a_duration_that_is_not_a_whole_number_of_steps_is_warned_with_the_end_time():
    text = builtin_text("planar", "s0-fig1")  # dt = 0.01 s
    scenario = load_planar_scenario("s0-fig1", text)
    with pytest.warns(DualnavWarning, match=r"duration = 0\.055 s .* the run ends at t = 0\.05 s"):
        result = simulate_planar(scenario, duration=0.055)
    assert result.times[-1] == pytest.approx(0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0.3 / 0.1 = 2.9999999999999996: three whole steps
        simulate_planar(
            load_planar_scenario("s0-fig1", text.replace("dt = 0.01", "dt = 0.1")), duration=0.3
        )
    uneven = text.replace("duration = 60.0", "duration = 0.05").replace("dt = 0.01", "dt = 0.03")
    with pytest.warns(DualnavWarning, match=r"dt = 0\.03 s: the run ends at t = 0\.03 s"):
        simulate_planar(load_planar_scenario("s0-fig1", uneven))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a float32 duration is a whole number of steps too
        fine = text.replace("dt = 0.01", "dt = 0.1")
        simulate_planar(load_planar_scenario("s0-fig1", fine), duration=np.float32(0.3))
    with pytest.raises(InvalidParameter, match=r"duration = True: expected None"):
        simulate_planar(scenario, duration=True)  # a Python value, shown as Python writes it
    robot_scenario = load_robot_scenario("grasp")  # dt = 0.002 s
    with pytest.warns(DualnavWarning, match=r"duration = 0\.011 s .* the run ends at t = 0\.01 s"):
        simulate_robot(robot_scenario, duration=0.011)
