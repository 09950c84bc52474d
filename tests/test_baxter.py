"""Baxter (example-robot-data) as a bundled robot: its description and baxter-enclose.

Baxter's grippers have one prismatic joint per finger and the URDF makes the r finger a
mimic of the l finger; dualnav drives both as independent planar fingers whose tips move
on the jaw axis (see dualnav/robot_models/data/baxter.toml).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dualnav.control.builtin import builtin_names, builtin_text
from dualnav.control.controller import Controller
from dualnav.control.robot_run import robot_metrics, simulate_robot
from dualnav.control.robot_scenario import load_robot_scenario
from dualnav.errors import DualnavWarning, RobotDescriptionError
from dualnav.robot_models import list_robots, load_robot
from dualnav.robot_models.loader import BUNDLED

SCENARIO = "baxter-enclose"
RUN_DURATION = 4.0  # [s] of the scenario's 12 s: 2001 ticks
FINGER_JOINTS = {
    "left": ("l_gripper_l_finger_joint", "l_gripper_r_finger_joint"),
    "right": ("r_gripper_l_finger_joint", "r_gripper_r_finger_joint"),
}
CLOSED_TIP_RHO = 0.01575  # [m] fingertip to hand origin with the jaw closed (q = 0)


@pytest.fixture(scope="module")
def baxter():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def scenario():
    return load_robot_scenario(SCENARIO, builtin_text("robot", SCENARIO))


@pytest.fixture(scope="module")
def run(scenario):
    result = simulate_robot(scenario, duration=RUN_DURATION)
    return result, robot_metrics(result)


def placements(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return lambda name: data.oMf[robot.frame_id(name)]


# --------------------------------------------------------------------------------------
# The description


def test_baxter_is_bundled_and_loads(baxter):
    assert "baxter" in list_robots()
    assert baxter.name == "baxter"
    assert baxter.model.nq == 19  # head_pan, 2 x 7 arm joints, 2 x 2 finger joints
    assert [h.name for h in baxter.hands] == ["left", "right"]
    assert [[f.name for f in h.fingers] for h in baxter.hands] == [["l_finger", "r_finger"]] * 2
    assert all(h.finger_model == "planar" for h in baxter.hands)
    assert len(baxter.visual_model.geometryObjects) > 0


def test_every_described_frame_and_joint_exists(baxter):
    model = baxter.model
    for hand in baxter.hands:
        assert model.existFrame(hand.frame)
        assert hand.frame_parent is None  # the URDF's own endpoint frames
        assert len(hand.arm_joints) == 7
        assert all(model.existJointName(name) for name in hand.arm_joints)
        for finger, joint in zip(hand.fingers, FINGER_JOINTS[hand.name], strict=True):
            assert model.existFrame(finger.tip_frame)
            assert finger.joints == (joint,)
            assert model.joints[model.getJointId(joint)].shortname() == "JointModelPY"


def test_neutral_points_the_grippers_down_with_the_jaws_half_open(baxter):
    model, q = baxter.model, baxter.q_neutral
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    at = placements(baxter, q)
    for hand, side in zip(baxter.hands, (1, -1), strict=True):
        pose = at(hand.frame)
        assert np.allclose(pose.translation, [0.6, side * 0.2, -0.2], atol=1e-3)
        assert pose.rotation @ hand.heading_axis @ [1, 0, 0] > 0.9999
        assert pose.rotation @ hand.finger_plane_normal @ [0, 0, 1] > 0.9999
        assert pose.rotation[:, 2] @ [0, 0, -1] > 0.9999  # gripper +z points down
        iq = baxter.q_indices(hand.arm_joints)
        arm_margin = np.minimum(
            q[iq] - model.lowerPositionLimit[iq], model.upperPositionLimit[iq] - q[iq]
        )
        assert arm_margin.min() > 0.8
        for finger, sign in zip(hand.fingers, (1, -1), strict=True):
            r = pose.actInv(at(finger.tip_frame).translation)
            stroke = abs(q[baxter.q_indices(finger.joints)[0]])
            # the tip sits on the jaw axis (hand y), CLOSED_TIP_RHO + |q| from the origin
            assert np.allclose(r, [0.0, sign * (CLOSED_TIP_RHO + stroke), 0.0], atol=1e-9)
            assert finger.sector.d_min < np.linalg.norm(r) < finger.sector.d_max
    left, right = (q[baxter.q_indices(h.arm_joints)] for h in baxter.hands)
    assert np.allclose(right, left * [-1, 1, -1, 1, -1, 1, -1])  # mirror image


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = BUNDLED["baxter"].read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "baxter_variant.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _error(path: Path, error: type[Exception]) -> str:
    with pytest.raises(error) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(f"{path}: ")
    return message.removeprefix(f"{path}: ")


def test_a_finger_joint_of_the_other_gripper_is_refused(tmp_path):
    path = _variant(
        tmp_path, 'joints = ["l_gripper_l_finger_joint"]', 'joints = ["r_gripper_l_finger_joint"]'
    )
    assert _error(path, RobotDescriptionError) == (
        "hands[0].fingers[0].joints[0] = 'r_gripper_l_finger_joint' is not between the hand "
        "frame 'left_gripper' and the fingertip 'l_gripper_l_finger_tip': expected a joint of "
        "that finger"
    )


def test_a_neutral_jaw_opening_beyond_the_stroke_is_refused(tmp_path):
    path = _variant(tmp_path, "l_gripper_l_finger_joint = 0.01", "l_gripper_l_finger_joint = 0.03")
    assert _error(path, RobotDescriptionError) == (
        "neutral.l_gripper_l_finger_joint = 0.03: outside the joint limits [0, 0.020833]"
    )


def test_the_gripper_axis_as_heading_is_refused_when_it_points_down(tmp_path):
    path = _variant(tmp_path, "heading_axis = [1.0, 0.0, 0.0]", "heading_axis = [0.0, 0.0, 1.0]")
    message = _error(path, RobotDescriptionError)
    assert message.startswith(
        "hands[0].heading_axis = [0.0, 0.0, 1.0]: at the neutral configuration it is (nearly) "
        "normal to the work plane"
    )


# --------------------------------------------------------------------------------------
# baxter-enclose


def test_baxter_enclose_is_built_in_and_names_the_bundled_robot(scenario):
    assert SCENARIO in builtin_names("robot")
    assert scenario.robot == "baxter"


def test_the_start_is_inside_every_set(baxter, scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DualnavWarning)  # no finger needs pre-shaping
        controller = Controller(baxter, scenario)
    assert np.array_equal(controller.q0, baxter.q_neutral)
    tick = controller.step(controller.q0)
    assert tick.status == "optimal"
    assert np.all(tick.finger_margins > 0)
    expected = [[0.2, 0.1, -math.pi / 2], [-0.2, 0.1, -math.pi / 2]]
    assert np.allclose(tick.hand_states, expected, atol=1e-3)


def test_joint_limits_hold_at_every_tick(run):
    result, metrics = run
    model = result.controller.robot.model
    qs = np.array([t.q for t in result.ticks] + [result.ticks[-1].q_next])
    assert np.all(qs - model.lowerPositionLimit >= -1e-9)
    assert np.all(model.upperPositionLimit - qs >= -1e-9)
    assert metrics["min_joint_limit_margin"] >= -1e-9


def test_finger_margins_stay_non_negative_at_every_tick(run):
    result, metrics = run
    margins = np.array([t.finger_margins for t in result.ticks])
    assert margins.shape == (len(result.ticks), 4, 3)
    assert np.all(np.isfinite(margins))
    assert margins.min() >= 0.0
    assert not metrics["constraint_violation"]


def test_no_qp_failure_and_no_nan(run):
    result, metrics = run
    assert metrics["status"] == "completed"
    assert metrics["ticks"] == round(RUN_DURATION / result.scenario.dt) + 1
    assert metrics["qp_failures"] == 0
    for tick in result.ticks:
        assert tick.status == "optimal"
        assert np.all(np.isfinite(tick.velocity)) and np.all(np.isfinite(tick.q_next))
        assert np.all(np.isfinite(tick.hand_states)) and np.all(np.isfinite(tick.hand_phi))


def test_the_hands_make_progress_towards_the_enclose_goals(run):
    """In 4 s of the 12 s scenario (which ends at 6.8 / 4.1 mm, 0.017 / 0.053 rad)."""
    result, metrics = run
    first, last = result.ticks[0], result.ticks[-1]
    start_error = np.linalg.norm(first.hand_states[0, :2] - first.hand_goals[0, :2])
    assert start_error == pytest.approx(math.hypot(0.1, 0.1), abs=1e-3)
    leader, follower = metrics["agents"]["left"], metrics["agents"]["right"]
    assert leader["final_position_error"] < 0.02
    assert abs(leader["final_heading_error"]) < 0.25  # from pi/2
    # the follower starts on its (moving) goal and keeps within 2 cm of it; its heading
    # lags the leader's (the formation term), as on the other robots
    assert follower["final_position_error"] < 0.02
    assert abs(follower["final_heading_error"]) < 0.4
    assert last.hand_phi[0] < 0.05 * first.hand_phi[0]  # the leader's phi_1 (§A.6)


def test_the_fingers_close_on_the_jaw_axis_and_keep_the_mimic_relation(run):
    result, metrics = run
    robot = result.controller.robot
    qs = np.array([t.q for t in result.ticks] + [result.ticks[-1].q_next])
    for hand in ("left", "right"):
        l_joint, r_joint = robot.q_indices(FINGER_JOINTS[hand])
        assert np.max(np.abs(qs[:, l_joint] + qs[:, r_joint])) < 1e-12  # q_r = -q_l
        assert qs[0, l_joint] == pytest.approx(0.01)
        assert qs[-1, l_joint] == pytest.approx(0.021 - CLOSED_TIP_RHO, abs=1e-6)
        for finger in ("l_finger", "r_finger"):
            assert metrics["agents"][f"{hand}.{finger}"]["final_position_error"] < 1e-6
    positions = np.array([t.finger_positions for t in result.ticks])
    assert np.max(np.abs(positions[:, :, 1])) < 1e-12  # on the jaw axis at every tick
    assert metrics["min_finger_margin"]["d_min"] == pytest.approx(0.021 - 0.018, abs=1e-6)
