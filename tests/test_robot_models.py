"""Robot models: the bundled URDF, the description files and the loader's checks."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from dualnav.errors import FrameNotFound, RobotDescriptionError
from dualnav.robot_models import bimanual_urdf as gen
from dualnav.robot_models import list_robots, load_robot
from dualnav.robot_models.reachability import (
    default_seeds,
    hand_rotation,
    plane_target,
    reachable,
)

BIMANUAL = "dualnav-bimanual"
ALEX = "alex_psyonic_hands"


@pytest.fixture(scope="module")
def bimanual():
    return load_robot(BIMANUAL)


@pytest.fixture(scope="module")
def alex():
    return load_robot(ALEX)


def placements(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return lambda name: data.oMf[robot.frame_id(name)]


# --------------------------------------------------------------------------------------
# A tiny user robot, written inline: two 2-joint planar arms, one finger per hand, no
# palm or fingertip frames in the URDF (the description adds them).

USER_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"/>
  {arms}
</robot>
"""

ARM = """
  <link name="{s}_upper"/><link name="{s}_fore"/><link name="{s}_finger"/>
  <joint name="{s}_shoulder" type="revolute">
    <parent link="base"/><child link="{s}_upper"/><origin xyz="0 {y} 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="{v}" effort="5"/>
  </joint>
  <joint name="{s}_elbow" type="{elbow_type}">
    <parent link="{s}_upper"/><child link="{s}_fore"/><origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="2" effort="5"/>
  </joint>
  <joint name="{s}_finger_joint" type="revolute">
    <parent link="{s}_fore"/><child link="{s}_finger"/><origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-0.5" upper="0.5" velocity="2" effort="1"/>
  </joint>
"""

USER_TOML = """name = "tiny"
urdf = "tiny.urdf"

[[hands]]
name = "left"
frame = "left_palm"
frame_parent = "left_fore"
frame_offset = [0.3, 0.0, 0.0]
arm_joints = ["left_shoulder", "left_elbow"]
heading_axis = [1.0, 0.0, 0.0]
finger_plane_x = [1.0, 0.0, 0.0]
finger_plane_y = [0.0, 1.0, 0.0]

[[hands.fingers]]
name = "index"
tip_parent = "left_finger"
tip_offset = [0.04, 0.0, 0.0]
joints = ["left_finger_joint"]
sector = { center_deg = 0.0, half_angle_deg = 30.0, d_min = 0.03, d_max = 0.05 }

[[hands]]
name = "right"
frame = "right_palm"
frame_parent = "right_fore"
frame_offset = [0.3, 0.0, 0.0]
arm_joints = ["right_shoulder", "right_elbow"]
heading_axis = [1.0, 0.0, 0.0]
finger_plane_x = [1.0, 0.0, 0.0]
finger_plane_y = [0.0, 1.0, 0.0]

[[hands.fingers]]
name = "index"
tip_parent = "right_finger"
tip_offset = [0.04, 0.0, 0.0]
joints = ["right_finger_joint"]
sector = { center_deg = 0.0, half_angle_deg = 30.0, d_min = 0.03, d_max = 0.05 }

[neutral]
left_elbow = 0.5
right_elbow = -0.5

[work_plane]
origin = [0.4, 0.0, 0.0]
"""


def user_urdf(velocity: str = "2", elbow_type: str = "revolute") -> str:
    arms = "".join(
        ARM.format(s=s, y=y, v=velocity, elbow_type=elbow_type)
        for s, y in (("left", 0.2), ("right", -0.2))
    )
    return USER_URDF.format(arms=arms)


def write_user(tmp_path: Path, toml: str = USER_TOML, urdf: str | None = None) -> Path:
    (tmp_path / "tiny.urdf").write_text(user_urdf() if urdf is None else urdf)
    path = tmp_path / "tiny.toml"
    path.write_text(toml)
    return path


def load_error(
    tmp_path: Path, error: type[Exception], toml: str = USER_TOML, urdf: str | None = None
) -> str:
    path = write_user(tmp_path, toml, urdf)
    with pytest.raises(error) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message, message
    return message.removeprefix(f"{path}: ")


# --------------------------------------------------------------------------------------
# Loading


def test_bundled_names_are_listed_and_load_offline(bimanual, alex):
    assert list_robots() == [BIMANUAL, ALEX, "baxter"]
    assert bimanual.model.nq == 26 and len(bimanual.hands) == 2
    assert alex.model.nq == 39 and [len(h.fingers) for h in alex.hands] == [5, 5]
    assert len(alex.visual_model.geometryObjects) > 0


def test_a_user_robot_loads_with_added_palm_and_fingertip_frames(tmp_path):
    robot = load_robot(write_user(tmp_path))
    assert robot.model.frames[robot.frame_id("left_palm")].type == pin.FrameType.OP_FRAME
    at = placements(robot, robot.q_neutral)
    # the fingertip is 4 cm beyond the finger joint, which sits at the palm origin
    tip = at("left_index_tip").translation - at("left_palm").translation
    assert np.linalg.norm(tip) == pytest.approx(0.04, abs=1e-15)
    assert robot.q_neutral[robot.q_indices(["left_elbow", "right_elbow"])].tolist() == [0.5, -0.5]


def test_loading_is_cached_on_the_resolved_path(tmp_path, bimanual):
    assert load_robot(BIMANUAL) is bimanual
    assert load_robot(gen.SHIPPED_URDF.with_suffix(".toml")) is bimanual
    path = write_user(tmp_path)
    assert load_robot(path) is load_robot(str(path))


def test_tip_parent_and_offset_reproduce_an_existing_fingertip_frame(tmp_path):
    toml = gen.SHIPPED_URDF.with_suffix(".toml").read_text()
    toml = toml.replace('urdf = "dualnav_bimanual.urdf"', f'urdf = "{gen.SHIPPED_URDF}"')
    toml = toml.replace(
        'tip_frame = "left_index_tip"',
        'tip_frame = "my_tip"\ntip_parent = "left_index_link2"\ntip_offset = [0.03, 0, 0]',
    )
    (tmp_path / "r.toml").write_text(toml)
    robot = load_robot(tmp_path / "r.toml")
    q = pin.randomConfiguration(robot.model)
    at = placements(robot, q)
    assert np.allclose(at("my_tip").homogeneous, at("left_index_tip").homogeneous, atol=1e-15)


def test_robot_helpers_name_what_exists(bimanual):
    with pytest.raises(FrameNotFound) as info:
        bimanual.frame_id("left_hnd")
    assert str(info.value).startswith(
        "frame 'left_hnd' not found in robot dualnav-bimanual; its frames are: torso, "
        "left_shoulder_pitch, left_shoulder_pitch_link,"
    )
    with pytest.raises(FrameNotFound, match="joint 'elbow' not found .* left_shoulder_pitch"):
        bimanual.joint_ids(["left_elbow", "elbow"])
    assert bimanual.joint_ids(["left_shoulder_pitch"]) == (1,)
    assert not bimanual.q_neutral.flags.writeable


# --------------------------------------------------------------------------------------
# The bundled URDF


def test_shipped_urdf_is_the_generator_output_with_primitive_shapes_only():
    text = gen.SHIPPED_URDF.read_text(encoding="utf-8")
    assert text == gen.urdf_xml()
    assert "<mesh" not in text and text.count("<material name=") > 5


def _rotation(axis, angle):
    axis = np.asarray(axis, dtype=float)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rpy(roll, pitch, yaw):  # URDF: R = Rz(yaw) Ry(pitch) Rx(roll)
    return _rotation((0, 0, 1), yaw) @ _rotation((0, 1, 0), pitch) @ _rotation((1, 0, 0), roll)


def _forward_by_hand(link: str, values: dict[str, float]) -> np.ndarray:
    """World pose of ``link``: product of the generator's joint transforms, numpy only."""
    _, joints = gen.robot_structure()
    by_child = {joint.child: joint for joint in joints}
    chain = []
    while link != "torso":
        chain.append(by_child[link])
        link = by_child[link].parent
    pose = np.eye(4)
    for joint in reversed(chain):
        step = np.eye(4)
        step[:3, :3] = _rpy(*joint.rpy)
        step[:3, 3] = joint.xyz
        if joint.axis is not None:
            motion = np.eye(4)
            motion[:3, :3] = _rotation(joint.axis, values[joint.name])
            step = step @ motion
        pose = pose @ step
    return pose


@pytest.mark.parametrize("link", ["left_index_tip", "right_thumb_tip", "right_hand"])
def test_forward_kinematics_match_the_joint_transforms_written_out(bimanual, link):
    rng = np.random.default_rng(7)
    model = bimanual.model
    for _ in range(5):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        values = {model.names[j]: q[model.joints[j].idx_q] for j in range(1, model.njoints)}
        expected = _forward_by_hand(link, values)
        assert np.max(np.abs(placements(bimanual, q)(link).homogeneous - expected)) < 1e-12


def test_fingertips_move_in_the_palm_plane_3_to_9_cm_from_the_palm_centre(bimanual):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.array(bimanual.q_neutral)
        for hand in bimanual.hands:
            for finger in hand.fingers:
                iq = bimanual.q_indices(finger.joints)
                q[iq] = rng.uniform(
                    bimanual.model.lowerPositionLimit[iq], bimanual.model.upperPositionLimit[iq]
                )
        at = placements(bimanual, q)
        for hand in bimanual.hands:
            for finger in hand.fingers:
                r = at(hand.frame).actInv(at(finger.tip_frame).translation)
                assert abs(r[2]) < 1e-12
                assert 0.03 <= np.linalg.norm(r) <= 0.09


def test_default_sectors_lie_inside_what_each_finger_can_reach(bimanual):
    """Every point of a sector has an inverse-kinematics solution within the joint limits."""
    b, (l1, l2) = gen.FINGER_BASE_RADIUS, gen.FINGER_LINKS
    (lo1, up1), (lo2, up2) = gen.FINGER_JOINT_LIMITS
    directions = dict(gen.FINGERS)
    for finger in bimanual.hand("left").fingers:
        s, base = finger.sector, math.radians(directions[finger.name])
        zero = base + math.radians(gen.FINGER_ZERO_OFFSET_DEG)
        for angle in np.radians(np.linspace(-s.half_angle_deg, s.half_angle_deg, 13)):
            for rho in np.linspace(s.d_min, s.d_max, 9):
                a = math.radians(s.center_deg) + angle
                px, py = (
                    rho * math.cos(a) - b * math.cos(base),
                    rho * math.sin(a) - b * math.sin(base),
                )
                c2 = (px * px + py * py - l1 * l1 - l2 * l2) / (2 * l1 * l2)
                q2 = math.acos(c2)
                q1 = math.atan2(py, px) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
                q1 -= zero
                assert lo1 <= q1 <= up1 and lo2 <= q2 <= up2, (finger.name, rho, angle)


def test_neutral_is_well_inside_the_limits_with_the_fingers_in_their_sectors(bimanual):
    model, q = bimanual.model, bimanual.q_neutral
    margin = np.minimum(q - model.lowerPositionLimit, model.upperPositionLimit - q)
    assert margin.min() > 0.5
    at = placements(bimanual, q)
    for hand in bimanual.hands:
        for finger in hand.fingers:
            r = at(hand.frame).actInv(at(finger.tip_frame).translation)
            s = finger.sector
            assert s.d_min < np.hypot(r[0], r[1]) < s.d_max
            assert abs(math.degrees(math.atan2(r[1], r[0])) - s.center_deg) < s.half_angle_deg


def test_neutral_palms_are_horizontal_and_point_forward_at_one_height(bimanual):
    at = placements(bimanual, bimanual.q_neutral)
    plane = bimanual.description.work_plane
    for hand, side in zip(bimanual.hands, (1, -1), strict=True):
        pose = at(hand.frame)
        assert np.allclose(pose.rotation @ hand.finger_plane_normal, [0, 0, 1], atol=1e-8)
        assert np.allclose(pose.rotation @ hand.heading_axis, [1, 0, 0], atol=1e-8)
        assert np.allclose(pose.translation, [0.38, side * 0.25, 1.0], atol=1e-8)
        offset = pose.translation - plane.origin
        assert offset @ plane.normal == pytest.approx(0.0, abs=1e-8)
        assert offset @ plane.x_axis == pytest.approx(side * 0.25, abs=1e-8)
        assert 0.2 <= offset @ plane.y_axis <= 0.3


def test_hands_reach_the_enclose_goals_facing_each_other(bimanual):
    plane = bimanual.description.work_plane
    for radius in (0.05, 0.1, 0.15):
        for hand, x, theta in zip(bimanual.hands, (radius, -radius), (-math.pi, 0.0), strict=True):
            target = plane_target(hand, plane, x, 0.0, theta)
            assert reachable(bimanual, hand, target, [bimanual.q_neutral]) is not None


def test_palm_horizontal_region_is_covered_by_the_nearer_hand(bimanual):
    """|y| <= 0.35 m, x in [0.25, 0.6] m at z = 1 m, headings within 100 deg of forward."""
    left, right = bimanual.hands
    seeds = {hand.name: default_seeds(bimanual, hand, 10) for hand in bimanual.hands}
    for x in (0.25, 0.6):
        for y in (-0.35, 0.0, 0.35):
            for heading in np.radians([-100.0, 0.0, 100.0]):
                hands = (left, right) if y >= 0 else (right, left)
                found = False
                for hand in hands:
                    rotation = hand_rotation(
                        hand,
                        np.array([np.cos(heading), np.sin(heading), 0.0]),
                        np.array([0.0, 0.0, 1.0]),
                    )
                    target = pin.SE3(rotation, np.array([x, y, 1.0]))
                    if reachable(bimanual, hand, target, seeds[hand.name]) is not None:
                        found = True
                        break
                assert found, (x, y, math.degrees(heading))


# --------------------------------------------------------------------------------------
# alex_psyonic_hands


def test_alex_neutral_raises_the_hands_palm_down_and_puts_fingertips_in_their_cones(alex):
    model, q = alex.model, alex.q_neutral
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    at = placements(alex, q)
    for hand, side in zip(alex.hands, (1, -1), strict=True):
        pose = at(hand.frame)
        assert pose.rotation @ hand.heading_axis @ [1, 0, 0] > 0.999
        assert pose.rotation @ hand.finger_plane_normal @ [0, 0, 1] > 0.999
        assert np.allclose(pose.translation, [0.35, side * 0.2, 0.2], atol=1e-3)
        assert hand.finger_model == "3d"
        for finger in hand.fingers:
            r = pose.actInv(at(finger.tip_frame).translation)
            cone = math.degrees(
                math.atan2(np.linalg.norm(np.cross(r, finger.direction)), r @ finger.direction)
            )
            assert cone < 1.0  # the nominal direction is the neutral fingertip's
            assert finger.sector.d_min < np.linalg.norm(r) < finger.sector.d_max


# --------------------------------------------------------------------------------------
# Bad descriptions: the named error, one line


def test_unknown_robot_name():
    with pytest.raises(RobotDescriptionError) as info:
        load_robot("dualnav-bimanul")
    assert str(info.value) == (
        "robot 'dualnav-bimanul' (did you mean 'dualnav-bimanual'?): not a bundled robot "
        "(dualnav-bimanual, alex_psyonic_hands, baxter) and not a robot description file "
        f"(no file at {Path('dualnav-bimanul').resolve()})"
    )


def test_missing_frame_lists_the_frames(tmp_path):
    toml = USER_TOML.replace('frame_parent = "left_fore"', 'frame_parent = "left_forearm"')
    assert load_error(tmp_path, FrameNotFound, toml) == (
        "hands[0].frame_parent = 'left_forearm': no such frame in the model (did you mean "
        "'left_fore' or 'left_finger' or 'left_shoulder'?); its frames are: "
        "base, left_upper, left_fore, left_finger, right_upper, right_fore, right_finger, "
        "left_shoulder, left_elbow, left_finger_joint, right_shoulder, right_elbow, "
        "right_finger_joint"
    )


def test_missing_joint_lists_the_joints(tmp_path):
    toml = USER_TOML.replace('"left_shoulder", "left_elbow"', '"left_shoulder", "elbow"')
    assert load_error(tmp_path, FrameNotFound, toml) == (
        "hands[0].arm_joints[1] = 'elbow': no such joint in the model (did you mean "
        "'left_elbow' or 'right_elbow'?); its movable joints are: "
        "left_shoulder, left_elbow, left_finger_joint, right_shoulder, right_elbow, "
        "right_finger_joint"
    )


def test_fingertip_of_the_other_hand_is_refused(tmp_path):
    toml = USER_TOML.replace('tip_parent = "left_finger"', 'tip_parent = "right_finger"')
    assert load_error(tmp_path, RobotDescriptionError, toml) == (
        "hands[0].fingers[0].tip_frame = 'left_index_tip' is not below the hand frame "
        "'left_palm' in the kinematic tree: expected a fingertip of that hand"
    )


def test_finger_and_arm_joints_must_belong_to_their_chain(tmp_path):
    toml = USER_TOML.replace('joints = ["left_finger_joint"]', 'joints = ["left_elbow"]')
    message = load_error(tmp_path, RobotDescriptionError, toml)
    assert message.startswith("hands[0].fingers[0].joints[0] = 'left_elbow' is not between")
    toml = USER_TOML.replace('"left_shoulder", "left_elbow"', '"left_shoulder", "right_elbow"')
    message = load_error(tmp_path, RobotDescriptionError, toml)
    assert message.startswith("hands[0].arm_joints[1] = 'right_elbow': this joint does not move")


@pytest.mark.parametrize(
    "arm",
    ['"left_elbow", "left_shoulder"', '"left_shoulder", "left_elbow", "left_shoulder"'],
)
def test_arm_joints_are_listed_once_each_from_base_to_hand(tmp_path, arm):
    toml = USER_TOML.replace('"left_shoulder", "left_elbow"', arm)
    listed = [name.strip().strip('"') for name in arm.split(",")]
    assert load_error(tmp_path, RobotDescriptionError, toml) == (
        f"hands[0].arm_joints = {listed}: expected each joint once, base to hand: "
        "['left_shoulder', 'left_elbow']"
    )


@pytest.mark.parametrize(
    ("velocity", "elbow_type", "expected"),
    [
        ("0", "revolute", "joint 'left_shoulder': velocity limit = '0': expected a number > 0"),
        ("-1", "revolute", "joint 'left_shoulder': velocity limit = '-1': expected a number > 0"),
        ("2", "floating", "joint 'left_elbow' has type 'floating': expected a revolute, "),
        ("2", "planar", "joint 'left_elbow' has type 'planar': expected a revolute, "),
    ],
)
def test_joints_without_usable_limits_are_named(tmp_path, velocity, elbow_type, expected):
    message = load_error(tmp_path, RobotDescriptionError, urdf=user_urdf(velocity, elbow_type))
    assert message.startswith(f"URDF tiny.urdf: {expected}")


def test_missing_and_malformed_urdf(tmp_path):
    toml = USER_TOML.replace('urdf = "tiny.urdf"', 'urdf = "none.urdf"')
    assert load_error(tmp_path, RobotDescriptionError, toml) == (
        f"urdf = 'none.urdf': expected an existing file (no file at {tmp_path / 'none.urdf'})"
    )
    message = load_error(tmp_path, RobotDescriptionError, urdf=user_urdf()[:-20])
    assert message.startswith(f"malformed URDF {tmp_path / 'tiny.urdf'}: no element found")
    broken = user_urdf().replace('<child link="left_fore"/>', '<child link="nowhere"/>')
    message = load_error(tmp_path, RobotDescriptionError, urdf=broken)
    assert message.endswith(
        "Pinocchio cannot load it: Failed to build tree: child link [nowhere] of joint "
        "[left_elbow] not found"
    )


def test_malformed_toml(tmp_path):
    message = load_error(tmp_path, RobotDescriptionError, USER_TOML + "\nname = \n")
    assert message.startswith("malformed TOML: ")


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            'name = "tiny"',
            'name = "tiny"\ncolour = "red"',
            "unknown key 'colour' in the top level; expected one of: hands, "
            "independent_mimic_joints, name, neutral, package_dirs, reference_posture, srdf, "
            "urdf, work_plane",
        ),
        (
            "frame_offset = [0.3, 0.0, 0.0]\narm",
            "frame_offset = [0.3, 0.0, 0.0]\nheading = 1\narm",
            "unknown key 'heading' in hands[0]; expected one of: arm_joints, finger_model, "
            "finger_plane_x, finger_plane_y, fingers, frame, frame_offset, frame_parent, "
            "heading_axis, name",
        ),
        (
            'arm_joints = ["left_shoulder", "left_elbow"]',
            'arm_joints = "left_shoulder"',
            "hands[0].arm_joints = 'left_shoulder': expected a non-empty list of non-empty strings",
        ),
        (
            "heading_axis = [1.0, 0.0, 0.0]",
            "heading_axis = [1.0, 0.0]",
            "hands[0].heading_axis = [1.0, 0.0]: expected a list of 3 numbers",
        ),
        (
            "d_min = 0.03",
            'd_min = "3 cm"',
            "hands[0].fingers[0].sector.d_min = '3 cm': expected a number",
        ),
        (
            "d_min = 0.03",
            "d_min = 0.06",
            "hands[0].fingers[0].sector: d_min = 0.06, d_max = 0.05: expected 0 <= d_min < d_max",
        ),
        (
            "finger_plane_y = [0.0, 1.0, 0.0]",
            "finger_plane_y = [1.0, 1.0, 0.0]",
            "hands[0]: hand left: finger_plane_x and finger_plane_y must be orthogonal "
            "(their dot product is 0.707)",
        ),
        (
            'tip_offset = [0.04, 0.0, 0.0]\njoints = ["left',
            'joints = ["left',
            "hands[0].fingers[0]: finger index: tip_parent = 'left_finger', tip_offset = None: "
            "expected both or neither",
        ),
        (
            '[[hands]]\nname = "left"\nframe =',
            "[[hands]]\nframe =",
            "missing key 'name' in hands[0]",
        ),
        (
            "left_elbow = 0.5",
            "left_elbow = 2.5",
            "neutral.left_elbow = 2.5: outside the joint limits [-2, 2]",
        ),
        ("left_elbow = 0.5", "left_elbow = true", "neutral.left_elbow = True: expected a number"),
        (
            'urdf = "tiny.urdf"',
            'urdf = "tiny.urdf"\nreference_posture = "home"',
            "reference_posture = 'home': expected an srdf key beside it",
        ),
        (
            "heading_axis = [1.0, 0.0, 0.0]",
            "heading_axis = [0.0, 0.0, 1.0]",
            "hands[0].heading_axis = [0.0, 0.0, 1.0]: at the neutral configuration it is (nearly) "
            "normal to the work plane (projected length 0): expected an axis along the plane",
        ),
        (
            'tip_parent = "left_finger"',
            'tip_frame = "left_finger"\ntip_parent = "left_finger"',
            "hands[0].fingers[0].tip_frame = 'left_finger': the model already has a frame of that "
            "name; expected a new name",
        ),
        (
            'frame_parent = "left_fore"',
            'finger_model = "3d"\nframe_parent = "left_fore"',
            "missing key 'direction' in hands[0].fingers[0] (needed by finger_model '3d')",
        ),
    ],
)
def test_bad_descriptions_name_the_key_value_and_expectation(tmp_path, old, new, expected):
    assert old in USER_TOML
    error = FrameNotFound if "no such" in expected else RobotDescriptionError
    assert load_error(tmp_path, error, USER_TOML.replace(old, new, 1)) == expected


def test_neutral_fingertip_outside_its_sector_is_refused(tmp_path):
    toml = USER_TOML.replace("d_max = 0.05 }", "d_max = 0.035 }", 1)
    assert load_error(tmp_path, RobotDescriptionError, toml) == (
        "hands[0].fingers[0].sector: the neutral fingertip 'left_index_tip' is at rho = 0.0400 m, "
        "angle = 0.00 deg, outside d_min = 0.03, d_max = 0.035, half_angle_deg = 30: expected "
        "the neutral fingertip inside its sector"
    )


def test_unknown_neutral_joint_lists_the_joints(tmp_path):
    toml = USER_TOML.replace("left_elbow = 0.5", "left_knee = 0.5")
    message = load_error(tmp_path, FrameNotFound, toml)
    assert message.startswith(
        "neutral key = 'left_knee': no such joint in the model (did you mean 'left_elbow'?); "
        "its movable joints"
    )


def test_alex_hands_reach_the_enclose_goals_around_the_plane_origin(alex):
    plane = alex.description.work_plane
    for radius in (0.05, 0.1, 0.15):
        for hand, x, theta in zip(alex.hands, (radius, -radius), (-math.pi, 0.0), strict=True):
            target = plane_target(hand, plane, x, 0.0, theta)
            assert reachable(alex, hand, target, [alex.q_neutral]) is not None
