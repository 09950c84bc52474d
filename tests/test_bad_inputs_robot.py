"""Bad robot inputs: one clear line each (issue 6).

Three channels, beside the 39 planar files of ``test_cli_planar.py``:

* robot scenario files through ``dualnav run``: exit status 2, one line on standard
  error naming the key, the value and what was expected, no traceback;
* robot descriptions (a user TOML beside its URDF, named by a scenario) through
  ``dualnav run``: the same;
* the Python API: a named dualnav exception whose one-line message names the value.

Legal inputs that look bad (a finger goal outside its sector) must run.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from dualnav.cli import main
from dualnav.errors import (
    ConstraintViolation,
    DualnavError,
    InvalidParameter,
    ScenarioError,
)

# The built-in `grasp` and `dynamic-hands`, written out (so that tuning the built-ins does
# not change these cases), lasting 0.01 s.
GRASP = """name = "grasp-copy"
robot = "dualnav-bimanual"
duration = 0.01
dt = 0.002
solver = "daqp"

[arms]
law = "nonholonomic"
params = { k = 80.0, Ku = 2.0, Komega = 20.0, Kz = 20.0, Kc = 0.1 }  # others: §E defaults
max_speed = 0.5
max_turn_rate = 2.0
left = { goal = [0.1, 0.0, -3.141592653589793] }
right = { follow = { agent = "left" } }  # default: the mirror formation of §A.9

[fingers]
params = { k = 2.0, K = 0.01, angle = "abs" }
max_speed = 0.2
left.index = { goal = [0.057436, -0.008072] }
left.middle = { goal = [0.049187, 0.030735] }
left.thumb = { goal = [0.049187, -0.030735] }
right.index = { goal = [0.057436, 0.008072] }
right.middle = { goal = [0.049187, -0.030735] }
right.thumb = { goal = [0.049187, 0.030735] }
"""
DYNAMIC = """name = "dynamic-copy"
robot = "dualnav-bimanual"
duration = 0.01
dt = 0.002

[arms]
law = "dynamic"
params = { k = 90.0, Kv = 300.0, workspace_radius = 0.6 }
left = { goal = [0.1, 0.0, -3.141592653589793], radius = 0.04 }
right = { goal = [-0.1, 0.0, 0.0], radius = 0.04 }
"""
LEFT_GOAL = "goal = [0.1, 0.0, -3.141592653589793]"
INDEX = "left.index = { goal = [0.057436, -0.008072] }"


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line(code: int, err: str, expected: list[str]) -> str:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("dualnav: error: ")
    for part in expected:
        assert part in line, (part, line)
    return line


# --------------------------------------------------------------------------------------
# Robot scenario files (SCENARIOS.md §2) through `dualnav run`

BAD_SCENARIOS = [
    ("toml-syntax", GRASP + "\n[arms\n", ["TOML syntax error", "line"]),
    (
        "unknown-top-key",
        _replace(GRASP, 'solver = "daqp"', 'solver = "daqp"\nspeed = 3'),
        ["speed", "unknown key", "expected one of", "solver"],
    ),
    (
        "unknown-robot",
        _replace(GRASP, '"dualnav-bimanual"', '"dualnav-bimanul"'),
        [
            "dualnav-bimanul' (did you mean 'dualnav-bimanual'?)",
            "not a bundled robot",
            "dualnav-bimanual, alex_psyonic_hands",
        ],
    ),
    (
        "missing-robot-file",
        _replace(GRASP, '"dualnav-bimanual"', '"my_robot.toml"'),
        ["my_robot.toml", "no description file at"],
    ),
    (
        "unknown-solver",
        _replace(GRASP, 'solver = "daqp"', 'solver = "cvxopt9"'),
        ["solver = 'cvxopt9'", "not an installed QP solver", "daqp"],
    ),
    (
        "unknown-hand",
        _replace(GRASP, "[fingers]", "middle = { goal = [0.0, 0.0, 0.0] }\n\n[fingers]"),
        ["arms.middle", "no hand 'middle'", "its hands are: left, right"],
    ),
    (
        "unknown-finger-hand",
        _replace(GRASP, "left.index = {", "centre.index = {"),
        ["fingers.centre", "no hand 'centre'", "left, right"],
    ),
    (
        "unknown-finger",
        _replace(GRASP, "left.index = {", "left.pinky = {"),
        ["fingers.left.pinky", "no such finger", "index, middle, thumb"],
    ),
    (
        "finger-goal-4-numbers",
        _replace(GRASP, INDEX, "left.index = { goal = [0.05, 0.0, 0.0, 0.0] }"),
        [
            "fingers.left.index.goal = [0.05, 0.0, 0.0, 0.0]",
            "expected 2 numbers (a planar finger) or 3 (a 3-D finger) [m], got 4",
        ],
    ),
    (
        "finger-goal-3d-on-planar",
        _replace(GRASP, INDEX, "left.index = { goal = [0.05, 0.0, 0.01] }"),
        ["fingers.left.index.goal = [0.05, 0.0, 0.01]", "expected 2 numbers", "planar"],
    ),
    (
        "finger-goal-nan",
        _replace(GRASP, INDEX, "left.index = { goal = [nan, 0.0] }"),
        ["fingers.left.index.goal[0] = nan", "finite"],
    ),
    (
        "finger-without-goal",
        _replace(GRASP, INDEX, "left.index = { }"),
        ["fingers.left.index.goal is missing"],
    ),
    (
        "finger-unknown-key",
        _replace(GRASP, INDEX, "left.index = { goal = [0.06, 0.0], speed = 1 }"),
        ["fingers.left.index.speed", "unknown key", "goal, sector"],
    ),
    ("dt-negative", _replace(GRASP, "dt = 0.002", "dt = -0.002"), ["dt = -0.002", "> 0 [s]"]),
    (
        "dt-above-duration",
        _replace(GRASP, "dt = 0.002", "dt = 1.0"),
        ["dt = 1.0", "duration = 0.01"],
    ),
    ("duration-missing", _replace(GRASP, "duration = 0.01", ""), ["duration is missing"]),
    (
        "hand-goal-nan",
        _replace(GRASP, LEFT_GOAL, "goal = [nan, 0.0, -3.141592653589793]"),
        ["arms.left.goal[0] = nan", "finite"],
    ),
    (
        "hand-goal-short",
        _replace(GRASP, LEFT_GOAL, "goal = [0.1, 0.0]"),
        ["arms.left.goal = [0.1, 0.0]", "expected 3 numbers, got 2"],
    ),
    (
        "hand-goal-and-follow",
        _replace(GRASP, "right = { follow", "right = { goal = [0, 0, 0], follow"),
        ["arms.right", "exactly one of 'goal' or 'follow'"],
    ),
    (
        "hand-follows-itself",
        _replace(GRASP, 'agent = "left"', 'agent = "right"'),
        ["arms.right.follow.agent = 'right'", "cannot follow itself"],
    ),
    (
        "hand-follows-missing",
        _replace(GRASP, 'agent = "left"', 'agent = "lefty"'),
        ["arms.right.follow.agent = 'lefty'", "no such hand", "'left'"],
    ),
    (
        "every-hand-follows",
        _replace(GRASP, f"left = {{ {LEFT_GOAL} }}", 'left = { follow = { agent = "right" } }'),
        ["every hand follows another", "at least one with a goal"],
    ),
    (
        "hand-not-a-table",
        _replace(GRASP, f"left = {{ {LEFT_GOAL} }}", "left = 3"),
        ["arms.left = 3", "expected a table"],
    ),
    (
        "arms-unknown-law",
        _replace(GRASP, 'law = "nonholonomic"', 'law = "holonomic"'),
        ["arms.law = 'holonomic'", "'nonholonomic', 'dynamic'"],
    ),
    (
        "arms-unknown-param",
        _replace(GRASP, "Kc = 0.1", "Kcc = 0.1"),
        ["arms.params.Kcc", "unknown parameter", "Kc"],
    ),
    (
        "arms-max-speed-negative",
        _replace(GRASP, "max_speed = 0.5", "max_speed = -0.5"),
        ["arms.max_speed = -0.5", "> 0 [m/s]"],
    ),
    (
        "finger-k-not-above-one",
        _replace(GRASP, "k = 2.0, K = 0.01", "k = 0.5, K = 0.01"),
        ["fingers.params.k = 0.5", "> 1"],
    ),
    (
        "finger-sector-dmin-above-dmax",
        _replace(
            GRASP,
            INDEX,
            "left.index = { goal = [0.06, 0.0], sector = "
            "{ center_deg = 0.0, half_angle_deg = 15.0, d_min = 0.08, "
            "d_max = 0.07 } }",
        ),
        ["fingers.left.index.sector.d_min = 0.08", "d_min < d_max = 0.07"],
    ),
    (
        "finger-sector-excludes-start",
        _replace(
            GRASP,
            INDEX,
            "left.index = { goal = [0.0, 0.06], sector = "
            "{ center_deg = 90.0, half_angle_deg = 15.0, d_min = 0.05, "
            "d_max = 0.07 } }",
        ),
        [
            "fingertip left.index starts outside its allowed set",
            "finger left.index: angle",
            "expected |theta| < half_angle = 15 deg",
            "no posture of the finger's joints within their limits reaches the set",
        ],
    ),
    (
        "start-in-obstacle",
        GRASP + "\n[[obstacles]]\ncenter = [0.25, 0.22]\nradius = 0.05\n",
        [
            "start pose of hand 'left'",
            "outside the allowed set",
            "obstacle 0 (center (0.25, 0.22)",
            "radius 0.05",
        ],
    ),
    (
        "goal-inside-obstacle",
        GRASP + "\n[[obstacles]]\ncenter = [0.1, 0.0]\nradius = 0.03\n",
        ["arms.left.goal = [0.1, 0.0, -3.141592653589793]", "inside obstacles[0]", "radius 0.03"],
    ),
    (
        "obstacle-radius-zero",
        GRASP + "\n[[obstacles]]\ncenter = [0.5, 0.5]\nradius = 0.0\n",
        ["obstacles[0].radius = 0.0", "> 0"],
    ),
    (
        "obstacles-with-dynamic",
        DYNAMIC + "\n[[obstacles]]\ncenter = [0.5, 0.5]\nradius = 0.05\n",
        ["obstacles", "'nonholonomic' hand law only"],
    ),
    (
        "initial-joint-outside-limits",
        GRASP + "\n[initial]\njoints = { left_elbow = 0.5 }\n",
        ["initial.joints.left_elbow = 0.5", "outside the joint limits [-2.8, 0]"],
    ),
    (
        "initial-unknown-joint",
        GRASP + "\n[initial]\njoints = { left_knee = 0.5 }\n",
        ["initial.joints.left_knee", "no such joint", "left_shoulder_pitch"],
    ),
    (
        "initial-misspelt-joint",
        GRASP + "\n[initial]\njoints = { left_elbw = 0.5 }\n",
        ["initial.joints.left_elbw: no such joint (did you mean 'left_elbow'"],
    ),
    (
        "initial-absurd-joint",
        GRASP + "\n[initial]\njoints = { left_elbow = 2e6 }\n",
        ["initial.joints.left_elbow = 2000000.0: expected a number <= 1e+06 [rad or m]"],
    ),
    (
        "arms-misspelt-key",
        _replace(GRASP, "max_speed = 0.5", "max_sped = 0.5"),
        ["arms.max_sped = 0.5: unknown key (did you mean 'max_speed'?)", "or a hand's name"],
    ),
    (
        "initial-not-a-number",
        GRASP + '\n[initial]\njoints = { left_elbow = "bent" }\n',
        ["initial.joints.left_elbow = 'bent'", "expected a number"],
    ),
    (
        "qp-unknown-key",
        GRASP + "\n[qp]\nweight = 1\n",
        ["qp.weight = 1: unknown key", "barrier_alpha"],
    ),
    (
        "qp-barrier-alpha-above-one",
        GRASP + "\n[qp]\nbarrier_alpha = 2.0\n",
        ["qp.barrier_alpha = 2.0", "<= 1"],
    ),
    (
        "work-plane-zero-axis",
        GRASP + "\n[work_plane]\nx_axis = [0.0, 0.0, 0.0]\n",
        ["work_plane.x_axis = [0.0, 0.0, 0.0]", "non-zero vector"],
    ),
    (
        "work-plane-not-orthogonal",
        GRASP + "\n[work_plane]\nx_axis = [0.0, 1.0, 0.0]\ny_axis = [0.0, 1.0, 0.1]\n",
        ["work_plane.y_axis = [0.0, 1.0, 0.1]", "orthogonal to x_axis = [0.0, 1.0, 0.0]"],
    ),
    (
        "work-plane-normal-to-heading",
        GRASP + "\n[work_plane]\nx_axis = [0.0, 1.0, 0.0]\ny_axis = [0.0, 0.0, 1.0]\n",
        [
            "work_plane: hand 'left' (frame 'left_hand'): its heading axis [1.0, 0.0, 0.0]",
            "(nearly) normal to the work plane",
            "(projected length ",
            "choose work-plane axes along the heading",
        ],
    ),
]


@pytest.mark.parametrize(
    "text, expected", [(t, e) for _, t, e in BAD_SCENARIOS], ids=[i for i, _, _ in BAD_SCENARIOS]
)
def test_a_bad_robot_scenario_exits_2_with_one_line(text, expected, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, _, err = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert_one_line(code, err, expected)
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_exact_message_for_an_unknown_finger(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_replace(GRASP, "left.index = {", "left.pinky = {"))
    _, _, err = run_cli(["run", str(path), "--no-plot"], capsys)
    assert err == (
        "dualnav: error: fingers.left.pinky: hand 'left' has no such finger; its "
        "fingers are: index, middle, thumb\n"
    )


@functools.cache
def _bimanual():
    from dualnav.robot_models import load_robot

    return load_robot("dualnav-bimanual")


def _joint_on_d_min_boundary() -> float:
    """``left_index_joint2`` putting the index fingertip on its d_min circle (to the ulp)."""
    from dualnav.kinematics import Configuration

    robot = _bimanual()
    model = robot.model
    hand = robot.description.hands[0]
    finger = hand.fingers[0]
    index = model.joints[model.getJointId("left_index_joint2")].idx_q
    q = robot.q_neutral.copy()
    configuration = Configuration(model, q=q)

    def rho_minus_dmin(value: float) -> float:
        q[index] = value
        configuration.update(q)
        hand_pose = configuration.get_frame_position(hand.frame)
        rotation = configuration.data.oMf[model.getFrameId(hand.frame)].rotation
        r = rotation.T @ (configuration.get_frame_position(finger.tip_frame) - hand_pose)
        return math.hypot(r @ hand.finger_plane_x, r @ hand.finger_plane_y) - finger.sector.d_min

    lo, hi = 1.25, 1.9  # inside at neutral (1.25), inside d_min at 1.9
    assert rho_minus_dmin(lo) > 0 > rho_minus_dmin(hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rho_minus_dmin(mid) > 0 else (lo, mid)
    return hi  # the first value at or past the boundary


def test_a_fingertip_starting_on_its_sector_boundary_is_refused(tmp_path, capsys):
    value = _joint_on_d_min_boundary()
    path = tmp_path / "bad.toml"
    path.write_text(GRASP + f"\n[initial]\njoints = {{ left_index_joint2 = {value!r} }}\n")
    code, _, err = run_cli(["run", str(path), "--no-plot"], capsys)
    assert_one_line(
        code,
        err,
        [
            "fingertip left.index starts outside its allowed set",
            "finger left.index: d_min",
            "expected > d_min = 0.056 m",
        ],
    )


def test_a_finger_goal_outside_its_sector_is_legal_and_stops_inside(tmp_path, capsys):
    text = GRASP.replace("duration = 0.01", "duration = 1.0")
    text = _replace(text, INDEX, "left.index = { goal = [-0.5, 0.3] }")  # behind the hand
    path = tmp_path / "legal.toml"
    path.write_text(text)
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0, err
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["status"] == "completed" and not metrics["constraint_violation"]
    margins = metrics["agents"]["left.index"]["min_margin"]
    assert min(margins.values()) > 0.0, margins
    assert metrics["min_joint_limit_margin"] >= 0.0


# --------------------------------------------------------------------------------------
# Robot descriptions: a tiny user robot (two 2-joint planar arms, one finger each) named
# by a scenario, so that every description error reaches the user through `dualnav run`.

URDF_HEAD = '<?xml version="1.0"?>\n<robot name="tiny">\n  <link name="base"/>\n{arms}</robot>\n'
URDF_ARM = """  <link name="{s}_upper"/><link name="{s}_fore"/><link name="{s}_finger"/>
  <joint name="{s}_shoulder" type="revolute">
    <parent link="base"/><child link="{s}_upper"/><origin xyz="0 {y} 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="{velocity}" effort="5"/>
  </joint>
  <joint name="{s}_elbow" type="{elbow}">
    <parent link="{s}_upper"/><child link="{s}_fore"/><origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>{elbow_limit}
  </joint>
  <joint name="{s}_finger_joint" type="revolute">
    <parent link="{s}_fore"/><child link="{s}_finger"/><origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="{f_lower}" upper="0.5" velocity="2" effort="1"/>
  </joint>
"""
ELBOW_LIMIT = '<limit lower="-2" upper="2" velocity="2" effort="5"/>'


def tiny_urdf(
    velocity: str = "2",
    elbow: str = "revolute",
    elbow_limit: str = ELBOW_LIMIT,
    f_lower: str = "-0.5",
) -> str:
    arms = "".join(
        URDF_ARM.format(
            s=s, y=y, velocity=velocity, elbow=elbow, elbow_limit=elbow_limit, f_lower=f_lower
        )
        for s, y in (("left", 0.2), ("right", -0.2))
    )
    return URDF_HEAD.format(arms=arms)


TINY_HAND = """
[[hands]]
name = "{s}"
frame = "{s}_palm"
frame_parent = "{s}_fore"
frame_offset = [0.3, 0.0, 0.0]
arm_joints = ["{s}_shoulder", "{s}_elbow"]
heading_axis = [1.0, 0.0, 0.0]
finger_plane_x = [1.0, 0.0, 0.0]
finger_plane_y = [0.0, 1.0, 0.0]

[[hands.fingers]]
name = "index"
tip_parent = "{s}_finger"
tip_offset = [0.04, 0.0, 0.0]
joints = ["{s}_finger_joint"]
sector = {{ center_deg = 0.0, half_angle_deg = 30.0, d_min = 0.03, d_max = 0.05 }}
"""
TINY_TOML = (
    'name = "tiny"\nurdf = "tiny.urdf"\n'
    + TINY_HAND.format(s="left")
    + TINY_HAND.format(s="right")
    + "\n[neutral]\nleft_elbow = 0.5\nright_elbow = -0.5\n\n[work_plane]\n"
    "origin = [0.4, 0.0, 0.0]\n"
)
TINY_SCENARIO = """name = "tiny-run"
robot = "tiny.toml"
duration = 0.02
dt = 0.01
"""

BAD_DESCRIPTIONS = [
    # (id, description TOML, URDF, substrings of the message)
    (
        "missing-urdf",
        _replace(TINY_TOML, 'urdf = "tiny.urdf"', 'urdf = "none.urdf"'),
        tiny_urdf(),
        ["tiny.toml: urdf = 'none.urdf'", "expected an existing file", "none.urdf)"],
    ),
    (
        "malformed-urdf",
        TINY_TOML,
        tiny_urdf()[:-20],
        ["malformed URDF", "tiny.urdf", "no element found"],
    ),
    (
        "missing-frame",
        _replace(TINY_TOML, 'frame_parent = "left_fore"', 'frame_parent = "left_forearm"'),
        tiny_urdf(),
        [
            "hands[0].frame_parent = 'left_forearm'",
            "no such frame in the model (did you mean 'left_fore' or",
            # links first, then the joints' frames
            "its frames are: base, left_upper, left_fore, left_finger, right_upper",
        ],
    ),
    (
        "fingertip-not-below-hand",
        _replace(TINY_TOML, 'tip_parent = "left_finger"', 'tip_parent = "right_finger"'),
        tiny_urdf(),
        [
            "hands[0].fingers[0].tip_frame = 'left_index_tip'",
            "not below the hand frame 'left_palm'",
        ],
    ),
    (
        "unknown-arm-joint",
        _replace(TINY_TOML, '"left_shoulder", "left_elbow"', '"left_shoulder", "elbow"'),
        tiny_urdf(),
        ["hands[0].arm_joints[1] = 'elbow'", "no such joint", "left_shoulder, left_elbow"],
    ),
    (
        "fixed-joint-as-arm-joint",
        _replace(
            TINY_TOML, '"left_shoulder", "left_elbow"', '"left_shoulder", "left_elbow", "fix"'
        ),
        tiny_urdf().replace(
            "</robot>",
            '  <link name="extra"/><joint name="fix" type="fixed"><parent link="left_fore"/>'
            '<child link="extra"/></joint>\n</robot>',
        ),
        ["hands[0].arm_joints[2] = 'fix' is a fixed joint in the URDF", "expected a movable"],
    ),
    (
        "misspelt-arm-joint",
        _replace(TINY_TOML, '"left_shoulder", "left_elbow"', '"left_shoulder", "left_elbw"'),
        tiny_urdf(),
        ["arm_joints[1] = 'left_elbw': no such joint", "(did you mean 'left_elbow'"],
    ),
    (
        "one-tip-frame-for-two-fingers",
        TINY_TOML.replace(
            'tip_parent = "right_finger"',
            'tip_frame = "left_index_tip"\ntip_parent = "right_finger"',
        ),
        tiny_urdf(),
        [
            "hands[1].fingers[0].tip_frame = 'left_index_tip' is also hands[0].fingers[0]'s",
            "expected one fingertip frame per finger",
        ],
    ),
    (
        "one-frame-for-two-hands",
        _replace(
            TINY_TOML,
            'frame = "right_palm"\nframe_parent = "right_fore"\nframe_offset = [0.3, 0.0, 0.0]',
            'frame = "left_palm"',
        ),
        tiny_urdf(),
        ["hands[1].frame = 'left_palm'", "hands[0]'s frame: expected one frame per hand"],
    ),
    (
        "xacro-file",
        TINY_TOML,
        tiny_urdf().replace(
            '<robot name="tiny">',
            '<robot name="tiny" xmlns:xacro="http://www.ros.org/wiki/xacro">'
            '<xacro:property name="L" value="0.3"/>',
        ),
        ["'<xacro:property>' is xacro, not URDF", "expand it first (xacro tiny.urdf >"],
    ),
    (
        "xacro-expression",
        TINY_TOML,
        tiny_urdf().replace('<origin xyz="0.3 0 0"', '<origin xyz="${L} 0 0"', 1),
        ["'${L} 0 0' is xacro, not URDF"],
    ),
    (
        "urdf-origin-absurd",
        TINY_TOML,
        tiny_urdf().replace('<origin xyz="0.3 0 0"', '<origin xyz="0.3 0 1e300"', 1),
        ["joint 'left_elbow': origin xyz = '0.3 0 1e300'", "magnitude <= 1e+12"],
    ),
    (
        "xacro-other-namespace-spelling",
        TINY_TOML,
        tiny_urdf().replace(
            '<robot name="tiny">',
            '<robot name="tiny" xmlns:xacro="http://wiki.ros.org/xacro">'
            '<xacro:include filename="hand.xacro"/>',
        ),
        ["'<xacro:include>' is xacro, not URDF"],
    ),
    (
        "neutral-absurd",
        _replace(TINY_TOML, "left_elbow = 0.5", "left_elbow = 1e11"),
        tiny_urdf(),
        ["neutral.left_elbow = 100000000000.0: expected a joint value of magnitude <= 1e+06"],
    ),
    (
        "continuous-joint-missing-mesh",
        TINY_TOML,
        tiny_urdf(elbow="continuous", elbow_limit='<limit velocity="2" effort="5"/>').replace(
            '<link name="left_upper"/>',
            '<link name="left_upper"><visual><geometry><mesh filename="meshes/none.stl"/>'
            "</geometry></visual></link>",
        ),
        ["mesh 'meshes/none.stl': no file at "],
    ),
    (
        "continuous-joint-without-velocity",
        TINY_TOML,
        tiny_urdf(elbow="continuous", elbow_limit='<limit effort="5"/>'),
        ["joint 'left_elbow': velocity limit = None", "expected a number > 0"],
    ),
    (
        "joint-without-limit",
        TINY_TOML,
        tiny_urdf(elbow_limit=""),
        ["joint 'left_elbow' has no <limit>", "expected lower, upper, velocity"],
    ),
    (
        "zero-velocity-limit",
        TINY_TOML,
        tiny_urdf(velocity="0"),
        ["joint 'left_shoulder': velocity limit = '0'", "expected a number > 0"],
    ),
    (
        "limits-reversed",
        TINY_TOML,
        tiny_urdf(f_lower="0.7"),
        ["joint 'left_finger_joint': position limits lower = 0.7, upper = 0.5", "lower < upper"],
    ),
    (
        "heading-axis-zero",
        _replace(TINY_TOML, "heading_axis = [1.0, 0.0, 0.0]", "heading_axis = [0.0, 0.0, 0.0]"),
        tiny_urdf(),
        ["hands[0]", "heading_axis = [0.0, 0.0, 0.0]", "expected a non-zero vector"],
    ),
    (
        "heading-axis-normal-to-plane",
        _replace(TINY_TOML, "heading_axis = [1.0, 0.0, 0.0]", "heading_axis = [0.0, 0.0, 1.0]"),
        tiny_urdf(),
        ["hands[0].heading_axis = [0.0, 0.0, 1.0]", "normal to the work plane"],
    ),
    (
        "plane-axes-not-orthogonal",
        _replace(
            TINY_TOML,
            "origin = [0.4, 0.0, 0.0]",
            "origin = [0.4, 0.0, 0.0]\nx_axis = [1.0, 0.0, 0.0]\ny_axis = [1.0, 1.0, 0.0]",
        ),
        tiny_urdf(),
        ["work_plane: x_axis = [1.0, 0.0, 0.0] and y_axis = [1.0, 1.0, 0.0] must be orthogonal"],
    ),
    (
        "finger-plane-not-orthogonal",
        _replace(TINY_TOML, "finger_plane_y = [0.0, 1.0, 0.0]", "finger_plane_y = [1.0, 1.0, 0.0]"),
        tiny_urdf(),
        ["hand left: finger_plane_x and finger_plane_y must be orthogonal"],
    ),
    (
        "neutral-outside-limits",
        _replace(TINY_TOML, "left_elbow = 0.5", "left_elbow = 2.5"),
        tiny_urdf(),
        ["neutral.left_elbow = 2.5", "outside the joint limits [-2, 2]"],
    ),
    (
        "neutral-fingertip-outside-sector",
        TINY_TOML.replace("d_max = 0.05 }", "d_max = 0.035 }", 1),
        tiny_urdf(),
        ["neutral fingertip 'left_index_tip' is at rho = 0.0400 m", "d_max = 0.035"],
    ),
    (
        "unknown-description-key",
        _replace(TINY_TOML, 'name = "tiny"', 'name = "tiny"\ncolour = 1'),
        tiny_urdf(),
        ["unknown key 'colour' in the top level", "hands, independent_mimic_joints, name"],
    ),
    (
        "description-toml-syntax",
        TINY_TOML + "\nname = \n",
        tiny_urdf(),
        ["tiny.toml: malformed TOML"],
    ),
]


def write_tiny(folder: Path, toml: str = TINY_TOML, urdf: str | None = None) -> Path:
    (folder / "tiny.toml").write_text(toml)
    (folder / "tiny.urdf").write_text(tiny_urdf() if urdf is None else urdf)
    path = folder / "scenario.toml"
    path.write_text(TINY_SCENARIO)
    return path


def test_a_continuous_joint_is_an_unbounded_revolute_one(tmp_path, capsys):
    from dualnav.robot_models import load_robot

    # continuous elbows (a velocity limit, no position limits), one with a relative mesh
    facets = [((0, 0, 0), (1, 0, 0), (0, 1, 0)), ((0, 0, 0), (0, 1, 0), (0, 0, 1))]
    mesh = (
        "solid part\n"
        + "".join(
            "facet normal 0 0 0\nouter loop\n"
            + "".join(f"vertex {0.01 * x} {0.01 * y} {0.01 * z}\n" for x, y, z in facet)
            + "endloop\nendfacet\n"
            for facet in facets
        )
        + "endsolid part\n"
    )
    urdf = tiny_urdf(elbow="continuous", elbow_limit='<limit velocity="2" effort="5"/>')
    urdf = urdf.replace(
        '<link name="left_upper"/>',
        '<link name="left_upper"><visual><geometry><mesh filename="meshes/box.stl"/>'
        "</geometry></visual></link>",
    )
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "box.stl").write_text(mesh)
    path = write_tiny(tmp_path, urdf=urdf)
    robot = load_robot(tmp_path / "tiny.toml")
    model = robot.model
    elbow = model.joints[model.getJointId("left_elbow")]
    assert (elbow.nq, elbow.nv) == (1, 1)  # one angle, not Pinocchio's (cos, sin)
    assert (
        model.lowerPositionLimit[elbow.idx_q]
        < -1e300
        < 1e300
        < model.upperPositionLimit[elbow.idx_q]
    )
    assert model.velocityLimit[elbow.idx_v] == 2.0
    meshes = [g.meshPath for g in robot.visual_model.geometryObjects]
    assert meshes == [str((tmp_path / "meshes" / "box.stl").resolve())]
    # the elbows turn beyond the +-2 rad of the revolute elbows of tiny_urdf(), at most at
    # their velocity limit, and the run is clean
    path.write_text(
        TINY_SCENARIO.replace("duration = 0.02", "duration = 2.0").replace(
            "dt = 0.01", "dt = 0.002"
        )
        + "\n[arms]\nleft = { goal = [0.2, 0.45, 2.0] }\n"
        + "right = { goal = [0.2, -0.45, -2.0] }\n"
    )
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0, err
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["qp_failures"] == 0 and metrics["min_joint_limit_margin"] >= 0.0
    rows = np.genfromtxt(tmp_path / "o" / "trajectory.csv", delimiter=",", names=True)
    assert rows["left_elbow"].max() > 2.5 and rows["right_elbow"].min() < -2.5
    speed = np.abs(np.diff(rows["left_elbow"])) / 0.002
    assert speed.max() <= 2.0 + 1e-9


def test_a_hand_the_arm_can_only_turn_by_moving_it_is_reported(tmp_path, capsys):
    # tiny_urdf's palm sits at the end of a 2-link planar arm: turning it moves it sideways
    path = write_tiny(tmp_path)
    path.write_text(
        TINY_SCENARIO.replace("duration = 0.02", "duration = 1.0").replace(
            "dt = 0.01", "dt = 0.002"
        )
        + "\n[arms]\nleft = { goal = [0.1, 0.35, 2.5] }\nright = { goal = [0.1, -0.35, -2.5] }\n"
    )
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["message"].startswith("hand left (")
    assert "moved sideways (normal to its heading)" in metrics["message"]
    assert err == f"dualnav: warning: {metrics['message']}\n"


def test_the_tiny_user_robot_runs(tmp_path, capsys):
    path = write_tiny(tmp_path)
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0, err


@pytest.mark.parametrize(
    "toml, urdf, expected",
    [(t, u, e) for _, t, u, e in BAD_DESCRIPTIONS],
    ids=[i for i, _, _, _ in BAD_DESCRIPTIONS],
)
def test_a_bad_robot_description_exits_2_with_one_line(toml, urdf, expected, tmp_path, capsys):
    path = write_tiny(tmp_path, toml, urdf)
    code, _, err = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert_one_line(code, err, expected)


# --------------------------------------------------------------------------------------
# Suspicious but legal descriptions: they load and run, with one warning line each.
SUSPICIOUS_DESCRIPTIONS = [
    # (id, description TOML, URDF, substrings of the warning)
    (
        "mimic-joint",
        TINY_TOML,
        tiny_urdf().replace(
            '<axis xyz="0 0 1"/><limit lower="-0.5"',
            '<axis xyz="0 0 1"/><mimic joint="left_elbow"/><limit lower="-0.5"',
            1,
        ),
        ["mimic joints left_finger_joint (mimics left_elbow)", "independent_mimic_joints = true"],
    ),
    (
        "finger-plane-the-finger-cannot-move-in",
        TINY_TOML.replace(
            "finger_plane_y = [0.0, 1.0, 0.0]", "finger_plane_y = [0.0, 0.0, 1.0]", 1
        ),
        tiny_urdf(),
        ["hands[0].fingers[0] (left.index)", "0.0% in the finger plane", "barely move"],
    ),
]


@pytest.mark.parametrize(
    "toml, urdf, expected",
    [(t, u, e) for _, t, u, e in SUSPICIOUS_DESCRIPTIONS],
    ids=[i for i, _, _, _ in SUSPICIOUS_DESCRIPTIONS],
)
def test_a_suspicious_description_runs_with_one_warning(toml, urdf, expected, tmp_path, capsys):
    path = write_tiny(tmp_path, toml, urdf)
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dualnav: warning: "), err
    for part in expected:
        assert part in lines[0], (part, lines[0])


def test_acknowledged_mimic_joints_load_silently(tmp_path, capsys):
    toml, urdf = SUSPICIOUS_DESCRIPTIONS[0][1:3]
    toml = toml.replace('urdf = "tiny.urdf"', 'urdf = "tiny.urdf"\nindependent_mimic_joints = true')
    path = write_tiny(tmp_path, toml, urdf)
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert (code, err) == (0, "")


def test_a_finger_joint_left_out_of_its_list_draws_a_warning(tmp_path):
    from dualnav.errors import DualnavWarning
    from dualnav.robot_models import load_robot

    urdf = tiny_urdf().replace(
        "</robot>",
        '  <link name="left_tip2"/><joint name="left_finger2" type="revolute">'
        '<parent link="left_finger"/><child link="left_tip2"/><origin xyz="0.02 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-0.5" upper="0.5" velocity="2" effort="1"/>'
        "</joint>\n</robot>",
    )
    toml = TINY_TOML.replace('tip_parent = "left_finger"', 'tip_parent = "left_tip2"', 1)
    toml = toml.replace("tip_offset = [0.04, 0.0, 0.0]", "tip_offset = [0.02, 0.0, 0.0]", 1)
    write_tiny(tmp_path, toml, urdf)
    with pytest.warns(DualnavWarning, match=r"leaves out the joints \['left_finger2'\]"):
        load_robot(tmp_path / "tiny.toml")


def test_a_scenario_work_plane_nearly_normal_to_a_heading_is_refused(tmp_path, capsys):
    # the left hand's heading at the start is at 0.5 rad in the x-y plane (left_elbow = 0.5);
    # a plane whose normal is that heading tilted by asin(0.05) leaves it a projection 0.05
    heading = np.array([math.cos(0.5), math.sin(0.5), 0.0])
    normal = math.sqrt(1 - 0.05**2) * heading + 0.05 * np.array([0.0, 0.0, 1.0])
    x_axis = np.array([-math.sin(0.5), math.cos(0.5), 0.0])
    y_axis = np.cross(normal, x_axis)
    path = write_tiny(tmp_path)
    path.write_text(
        TINY_SCENARIO + f"\n[work_plane]\norigin = [0.4, 0.0, 0.0]\nx_axis = {x_axis.tolist()}\n"
        f"y_axis = {y_axis.tolist()}\n"
    )
    code, _, err = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert_one_line(
        code,
        err,
        [
            "work_plane: hand 'left' (frame 'left_palm')",
            "(nearly) normal to the work plane",
            "expected >= 0.1",
        ],
    )


# --------------------------------------------------------------------------------------
# The Python API: a named dualnav exception, one line naming the value


@functools.cache
def _grasp_controller():
    from dualnav import Controller, load_robot_scenario

    return Controller(_bimanual(), load_robot_scenario("grasp"))


def _changed(dt=None, damping=None):
    """A new grasp controller with its dt or its QP damping changed after construction."""
    from dataclasses import replace

    controller = _grasp_controller.__wrapped__()
    if dt is not None:
        controller.dt = dt
    if damping is not None:
        qp = {**controller.scenario.qp, "damping": damping}
        controller.scenario = replace(controller.scenario, qp=qp)
    return controller


def _q_with(index: int, value: float) -> np.ndarray:
    q = _grasp_controller().q0.copy()
    q[index] = value
    return q


def _nonholonomic():
    from dualnav.navigation import (
        CircleObstacle,
        Formation,
        NonholonomicNavigation,
        NonholonomicParams,
    )

    return NonholonomicNavigation(
        NonholonomicParams(),
        [np.array([0.1, 0.0, 0.0]), None],
        [None, Formation.mirror_y_axis(0)],
        [CircleObstacle(np.array([0.5, 0.5]), 0.1)],
        names=["leader", "follower"],
    )


def _fingers():
    from dualnav.navigation import FingerNavigation, FingerParams, Sector

    sector = Sector.from_degrees(0.0, 30.0, 0.01, 0.02)
    return FingerNavigation(
        FingerParams(k=2.0, K=1e-3),
        [sector, sector],
        [[0.015, 0.0], [0.015, 0.001]],
        names=["index", "thumb"],
    )


def _fingers3d():
    from dualnav.navigation import ConeSector, FingerNavigation3D, FingerParams

    return FingerNavigation3D(
        FingerParams(),
        [ConeSector(np.array([1.0, 0.0, 0.0]), 0.5, 0.01, 0.02)],
        [[0.015, 0.0, 0.0]],
        names=["index"],
    )


def _dynamic():
    from dualnav.navigation import DynamicNavigation, DynamicParams

    return DynamicNavigation(
        DynamicParams(), [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]], [0.01, 0.01], names=["a", "b"]
    )


def _nav_function(goal_term, factors):
    from dualnav.navigation import navigation_function

    return navigation_function(
        goal_term,
        np.zeros(2),
        factors,
        [np.zeros(2)] * len(factors),
        2.0,
        ["goal cell", "wall"][: len(factors)],
    )


def _params(kind, **kwargs):
    from dualnav import navigation

    return getattr(navigation, kind)(**kwargs)


def _controller_with_q0(q0):
    from dualnav import Controller, load_robot_scenario

    return Controller(_bimanual(), load_robot_scenario("grasp"), q0=q0)


def _load(name):
    from dualnav import load_robot_scenario

    return load_robot_scenario(name)


NH_POSES = np.array([[0.3, 0.3, 0.0], [-0.3, 0.3, 0.0]])
FINGER_POS = np.array([[0.015, 0.0], [0.015, 0.002]])
DYN_POS = np.array([[0.1, 0.0], [0.3, 0.0]])

API_CASES = [
    # (id, call, exception, substrings of the message)
    (
        "step-q-wrong-shape",
        lambda: _grasp_controller().step(np.zeros(5)),
        InvalidParameter,
        ["q has shape (5,)", "expected (26,)"],
    ),
    (
        "step-q-absurd",
        lambda: _grasp_controller().step(np.full(26, 1e300)),
        InvalidParameter,
        ["q contains values of magnitude > 1e+09 at indices [0, 1,", "joint positions"],
    ),
    (
        "step-q-complex",
        lambda: _grasp_controller().step(np.zeros(26) + 1j),
        InvalidParameter,
        ["of dtype complex128: expected 26 real numbers"],
    ),
    (
        "simulate-robot-robot-not-a-robot",
        lambda: _simulate_robot()(_robot_scenario("grasp"), 3),
        InvalidParameter,
        ["simulate_robot: robot = 3: expected None (the scenario's), a Robot"],
    ),
    (
        "simulate-robot-on-tick-not-callable",
        lambda: _simulate_robot()(_robot_scenario("grasp"), on_tick=3),
        InvalidParameter,
        ["simulate_robot: on_tick = 3: expected None or a function"],
    ),
    (
        "simulate-planar-progress-not-callable",
        lambda: _simulate_planar()("s0-fig1", progress=3),
        InvalidParameter,
        ["simulate_planar: progress = 3: expected None or a function"],
    ),
    (
        "step-q-column",
        lambda: _grasp_controller().step(np.zeros((26, 1))),
        InvalidParameter,
        ["q has shape (26, 1)", "expected (26,)"],
    ),
    (
        "step-dt-zero",
        lambda: _changed(dt=0.0).step(_grasp_controller().q0),
        InvalidParameter,
        ["dt = 0.0", "finite control period > 0"],
    ),
    (
        "step-dt-str",
        lambda: _changed(dt="x").step(_grasp_controller().q0),
        InvalidParameter,
        ["dt = 'x'", "finite control period > 0"],
    ),
    (
        "step-damping-str",
        lambda: _changed(damping="x").step(_grasp_controller().q0),
        InvalidParameter,
        ["damping = 'x'", "expected a finite value >= 0"],
    ),
    (
        "step-q-nan",
        lambda: _grasp_controller().step(_q_with(3, np.nan)),
        InvalidParameter,
        ["q contains NaN", "indices [3]"],
    ),
    (
        "step-q-inf",
        lambda: _grasp_controller().step(_q_with(20, np.inf)),
        InvalidParameter,
        ["infinite", "indices [20]"],
    ),
    (
        "step-q-strings",
        lambda: _grasp_controller().step(["a"] * 26),
        InvalidParameter,
        ["q", "'a'"],
    ),
    (
        "controller-q0-strings",
        lambda: _controller_with_q0(["a"] * 26),
        InvalidParameter,
        ["q", "'a'"],
    ),
    (
        "controller-q0-wrong-shape",
        lambda: _controller_with_q0(np.zeros(3)),
        InvalidParameter,
        ["q has shape (3,)", "expected (26,)"],
    ),
    (
        "scenario-unknown-name",
        lambda: _load("no-such-scenario"),
        ScenarioError,
        ["no-such-scenario", "no such file"],
    ),
    (
        "nh-poses-wrong-shape",
        lambda: _nonholonomic().evaluate(0, np.zeros((2, 2))),
        InvalidParameter,
        ["poses have shape (2, 2)", "expected (2, 3)"],
    ),
    (
        "nh-pose-nan",
        lambda: _nonholonomic().control(0, [[np.nan, 0.3, 0.0], [-0.3, 0.3, 0.0]]),
        InvalidParameter,
        ["pose of agent 'leader' = [nan, 0.3, 0.0]", "3 finite numbers"],
    ),
    (
        "nh-pose-overflows",
        lambda: _nonholonomic().evaluate(0, [[1e200, 0.0, 0.0], [-0.3, 0.3, 0.0]]),
        InvalidParameter,
        ["goal term gamma = inf", "1e+200"],
    ),
    (
        "nh-agent-index",
        lambda: _nonholonomic().evaluate(2, NH_POSES),
        InvalidParameter,
        ["agent index = 2", "0..1"],
    ),
    (
        "nh-goal-nan",
        lambda: _params(
            "NonholonomicNavigation",
            params=_params("NonholonomicParams"),
            goals=[np.array([np.nan, 0.0, 0.0])],
            formations=[None],
        ),
        InvalidParameter,
        ["goal = [nan, 0.0, 0.0]", "3 finite numbers"],
    ),
    (
        "nh-formation-cycle",
        lambda: _params(
            "NonholonomicNavigation",
            params=_params("NonholonomicParams"),
            goals=[None, None],
            formations=[
                _params("Formation", leader=1, matrix=np.eye(3), offset=np.zeros(3)),
                _params("Formation", leader=0, matrix=np.eye(3), offset=np.zeros(3)),
            ],
        ),
        InvalidParameter,
        ["formations form a cycle 'agent 0' -> 'agent 1' -> 'agent 0'"],
    ),
    (
        "nh-params-k",
        lambda: _params("NonholonomicParams", k=1.0),
        InvalidParameter,
        ["NonholonomicParams.k = 1.0", "> 1"],
    ),
    (
        "formation-matrix-shape",
        lambda: _params("Formation", leader=0, matrix=np.eye(2), offset=np.zeros(3)),
        InvalidParameter,
        ["formation matrix = [[1.0, 0.0], [0.0, 1.0]]", "shape (3, 3)"],
    ),
    (
        "obstacle-center-nan",
        lambda: _params("CircleObstacle", center=np.array([np.nan, 0.0]), radius=0.1),
        InvalidParameter,
        ["obstacle center = [nan, 0.0]", "2 finite numbers"],
    ),
    (
        "finger-positions-wrong-shape",
        lambda: _fingers().evaluate(0, np.zeros((3, 2))),
        InvalidParameter,
        ["positions have shape (3, 2)", "expected (2, 2)"],
    ),
    (
        "finger-position-nan",
        lambda: _fingers().control(0, [[np.nan, 0.0], [0.015, 0.002]]),
        InvalidParameter,
        ["position of finger index = [nan, 0.0]", "finite"],
    ),
    (
        "finger-goals-nan",
        lambda: _params(
            "FingerNavigation",
            params=_params("FingerParams"),
            sectors=[_params("Sector", center=0.0, half_angle=0.5, d_min=0.01, d_max=0.02)],
            goals=[[np.nan, 0.0]],
        ),
        InvalidParameter,
        ["goals[0] = [nan, 0.0]", "2 finite values"],
    ),
    (
        "finger-goals-wrong-shape",
        lambda: _params(
            "FingerNavigation",
            params=_params("FingerParams"),
            sectors=[_params("Sector", center=0.0, half_angle=0.5, d_min=0.01, d_max=0.02)],
            goals=[[0.015, 0.0, 0.0]],
        ),
        InvalidParameter,
        ["goals have shape (1, 3)", "expected (1, 2)"],
    ),
    (
        "finger-margins-nan",
        lambda: _fingers().margins(0, [np.nan, 0.0]),
        InvalidParameter,
        ["position [nan, 0.0]", "2 finite numbers"],
    ),
    (
        "sector-half-angle",
        lambda: _params("Sector", center=0.0, half_angle=3.5, d_min=0.01, d_max=0.02),
        InvalidParameter,
        ["sector half_angle = 3.5 rad", "(0, pi)"],
    ),
    (
        "finger-params-angle",
        lambda: _params("FingerParams", angle="both"),
        InvalidParameter,
        ["finger parameter angle = 'both'", "'abs', 'signed'"],
    ),
    (
        "finger3d-position-nan",
        lambda: _fingers3d().evaluate(0, [[np.nan, 0.0, 0.0]]),
        InvalidParameter,
        ["position of finger index = [nan, 0.0, 0.0]"],
    ),
    (
        "finger3d-wrong-shape",
        lambda: _fingers3d().evaluate(0, [[0.015, 0.0]]),
        InvalidParameter,
        ["positions have shape (1, 2)", "expected (1, 3)"],
    ),
    (
        "cone-direction-zero",
        lambda: _params(
            "ConeSector", direction=np.zeros(3), half_angle=0.5, d_min=0.01, d_max=0.02
        ),
        InvalidParameter,
        ["cone direction = [0.0, 0.0, 0.0]", "non-zero vector"],
    ),
    (
        "dynamic-wrong-shape",
        lambda: _dynamic().evaluate(0, np.zeros((3, 2))),
        InvalidParameter,
        ["states shape (3, 2)", "expected (2, 2)"],
    ),
    (
        "dynamic-position-nan",
        lambda: _dynamic().evaluate(0, [[0.1, 0.0], [np.nan, 0.0]]),
        InvalidParameter,
        ["position of agent b = [nan, 0.0]", "2 finite numbers"],
    ),
    (
        "dynamic-control-nan",
        lambda: _dynamic().control(0, [[0.1, 0.0, np.nan, 0.0], [0.3, 0.0, 0.0, 0.0]], 0.0),
        InvalidParameter,
        ["theta = nan", "finite"],
    ),
    (
        "dynamic-goals-nan",
        lambda: _params(
            "DynamicNavigation",
            params=_params("DynamicParams"),
            goals=[[np.nan, 0.0, 0.0]],
            radii=[0.01],
        ),
        InvalidParameter,
        ["goals = [[nan, 0.0, 0.0]]", "finite"],
    ),
    (
        "dynamic-index-not-int",
        lambda: _dynamic().evaluate(0.5, DYN_POS),
        InvalidParameter,
        ["agent index 0.5", "expected an int"],
    ),
    (
        "nav-function-goal-nan",
        lambda: _nav_function(np.nan, [1.0]),
        InvalidParameter,
        ["goal term N = nan", ">= 0"],
    ),
    # wrong types and values at the API's entry points (not only in files)
    (
        "simulate-planar-negative-duration",
        lambda: _simulate_planar()(_planar("s0-fig1"), duration=-1.0),
        InvalidParameter,
        ["simulate_planar: duration = -1.0", "finite number > 0 [s]"],
    ),
    (
        "simulate-planar-nan-duration",
        lambda: _simulate_planar()(_planar("s0-fig1"), duration=math.nan),
        InvalidParameter,
        ["duration = nan"],
    ),
    (
        "simulate-planar-string-duration",
        lambda: _simulate_planar()(_planar("s0-fig1"), duration="1"),
        InvalidParameter,
        ["duration = '1'"],
    ),
    (
        "simulate-planar-none",
        lambda: _simulate_planar()(None),
        InvalidParameter,
        ["scenario is a NoneType", "expected a PlanarScenario"],
    ),
    (
        "load-planar-scenario-number",
        lambda: _planar(123),
        InvalidParameter,
        ["source = 123", "expected a file path or built-in name"],
    ),
    (
        "load-planar-scenario-bytes",
        lambda: _planar("x", b"name = 'x'"),
        InvalidParameter,
        ["text of type bytes"],
    ),
    (
        "load-robot-scenario-number",
        lambda: _robot_scenario(123),
        InvalidParameter,
        ["load_robot_scenario(source, text=None): source = 123"],
    ),
    (
        "load-robot-none",
        lambda: _load_robot(None),
        DualnavError,
        ["robot = None", "expected a bundled robot name"],
    ),
    (
        "controller-arguments-swapped",
        lambda: _controller()(_robot_scenario("grasp"), _bimanual()),
        InvalidParameter,
        ["got a RobotScenario and a Robot", "in that order"],
    ),
    (
        "controller-planar-scenario",
        lambda: _controller()(_bimanual(), _planar("s0-fig1")),
        InvalidParameter,
        ["got a Robot and a PlanarScenario"],
    ),
    (
        "simulate-robot-nan-duration",
        lambda: _simulate_robot()(_robot_scenario("grasp"), duration=math.nan),
        InvalidParameter,
        ["simulate_robot: duration = nan"],
    ),
    (
        "simulate-robot-negative-duration",
        lambda: _simulate_robot()(_robot_scenario("grasp"), duration=-1),
        InvalidParameter,
        ["simulate_robot: duration = -1"],
    ),
]


def _load_robot(name):
    from dualnav.robot_models import load_robot

    return load_robot(name)


def _simulate_planar():
    from dualnav.control import simulate_planar

    return simulate_planar


def _planar(source, text=None):
    from dualnav.control import load_planar_scenario

    return load_planar_scenario(source, text)


def _robot_scenario(source):
    from dualnav.control.robot_scenario import load_robot_scenario

    return load_robot_scenario(source)


def _controller():
    from dualnav.control.controller import Controller

    return Controller


def _simulate_robot():
    from dualnav.control.robot_run import simulate_robot

    return simulate_robot


VIOLATIONS = [
    # (id, call, factor named, substrings of the message): states outside the allowed set
    (
        "nh-inside-obstacle",
        lambda: _nonholonomic().evaluate(0, [[0.5, 0.5, 0.0], [-0.3, 0.3, 0.0]]),
        "obstacle 0 (center (0.5, 0.5), radius 0.1) for agent 'leader'",
        ["value is -0.01"],
    ),
    (
        "nh-agents-collide",
        lambda: _nonholonomic().control(1, [[0.3, 0.3, 0.0], [0.3, 0.3, 1.0]]),
        "agent pair 'follower'-'leader'",
        ["value is 0"],
    ),
    (
        "finger-beyond-d-max",
        lambda: _fingers().evaluate(0, [[0.03, 0.0], [0.015, 0.002]]),
        "finger index: d_max",
        ["rho = 0.03 m", "expected < d_max = 0.02 m"],
    ),
    (
        "finger-outside-angle",
        lambda: _fingers().evaluate(1, [[0.015, 0.0], [0.0, 0.015]]),
        "finger thumb: angle",
        ["theta = 90 deg", "half_angle = 30 deg"],
    ),
    (
        "finger-at-the-hand",
        lambda: _fingers().control(0, [[0.0, 0.0], [0.015, 0.002]]),
        "finger index: d_min",
        ["rho = 0 m", "expected > d_min = 0.01 m"],
    ),
    (
        "finger3d-outside-cone",
        lambda: _fingers3d().evaluate(0, [[0.0, 0.015, 0.0]]),
        "finger index: angle",
        ["cone angle = 90 deg"],
    ),
    (
        "dynamic-collision",
        lambda: _dynamic().evaluate(0, [[0.1, 0.0], [0.11, 0.0]]),
        "collision a-b",
        ["centre distance 0.01 m"],
    ),
    (
        "dynamic-outside-workspace",
        lambda: _dynamic().evaluate(0, [[1.1, 0.0], [0.3, 0.0]]),
        "workspace boundary (a)",
        ["|q| = 1.1 m"],
    ),
    ("nav-function-factor-zero", lambda: _nav_function(1.0, [1.0, 0.0]), "wall", ["value is 0"]),
    ("nav-function-factor-nan", lambda: _nav_function(1.0, [1.0, np.nan]), "wall", ["nan"]),
]


@pytest.mark.parametrize(
    "call, error, expected",
    [(c, e, x) for _, c, e, x in API_CASES],
    ids=[i for i, _, _, _ in API_CASES],
)
def test_a_bad_api_call_raises_a_named_error_naming_the_value(call, error, expected):
    with pytest.raises(DualnavError) as info:
        call()
    assert isinstance(info.value, error), repr(info.value)
    message = str(info.value)
    assert "\n" not in message
    for part in expected:
        assert part in message, (part, message)


@pytest.mark.parametrize(
    "call, factor, expected",
    [(c, f, x) for _, c, f, x in VIOLATIONS],
    ids=[i for i, _, _, _ in VIOLATIONS],
)
def test_a_state_outside_the_allowed_set_raises_constraint_violation_naming_the_factor(
    call, factor, expected
):
    with pytest.raises(ConstraintViolation) as info:
        call()
    assert info.value.factor == factor
    assert not info.value.value > 0.0  # <= 0, or NaN
    message = str(info.value)
    assert message.startswith(f"{factor} is violated") and "\n" not in message
    for part in expected:
        assert part in message, (part, message)


def test_the_api_takes_numpy_scalars_and_paths_where_it_takes_numbers_and_names(tmp_path):
    from dualnav.control import simulate_planar
    from dualnav.control.builtin import builtin_text
    from dualnav.control.robot_run import simulate_robot

    for duration in (np.float32(0.02), np.int64(1), 0.02):
        assert simulate_planar("s0-fig1", duration=duration).status == "completed"
    path = tmp_path / "grasp.toml"
    path.write_text(builtin_text("robot", "grasp"))
    run = simulate_robot(path, duration=np.float64(0.01))
    assert run.status == "completed" and len(run.ticks) == 6


def test_a_robot_follower_whose_final_goal_is_in_an_obstacle_is_warned(tmp_path, capsys):
    # grasp's right hand mirrors the left: its final goal is (-0.1, 0), inside this obstacle
    path = tmp_path / "follow.toml"
    path.write_text(GRASP + "\n[[obstacles]]\ncenter = [-0.1, 0.0]\nradius = 0.03\n")
    code, _, err = run_cli(
        ["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0, err
    assert err.startswith(
        "dualnav: warning: arms.right: its goal once its leader is at its own, [-0.1, 0.0, "
    )
    assert "lies inside obstacles[0] (center [-0.1, 0.0], radius 0.03) by 0.03 m" in err
