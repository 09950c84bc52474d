"""Load your own robot: a URDF plus a description TOML naming hands, fingertips and axes.

This example writes a small two-arm URDF (planar 3-joint arms with a 2-joint finger each)
and its description to a temporary folder, loads it with dualnav and runs a few ticks.

    python examples/user_urdf.py --steps 100 --headless
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from dualnav import Controller, load_robot
from dualnav.control.robot_scenario import load_robot_scenario


def link(name: str) -> str:
    return (
        f'<link name="{name}"><visual><geometry><sphere radius="0.02"/></geometry></visual>'
        '<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" '
        'ixz="0" iyz="0"/></inertial></link>'
    )


def joint(
    name: str,
    parent: str,
    child: str,
    xyz: str,
    axis: str = "0 0 1",
    lower: float = -2.5,
    upper: float = 2.5,
) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
        f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
        f'<limit lower="{lower}" upper="{upper}" velocity="2.0" effort="10"/></joint>'
    )


def arm(side: str, y: float) -> str:
    parts = [link(f"{side}_l{i}") for i in range(1, 4)] + [
        link(f"{side}_hand"),
        link(f"{side}_f1"),
        link(f"{side}_f2"),
        link(f"{side}_tip"),
    ]
    parts += [
        joint(f"{side}_j1", "torso", f"{side}_l1", f"0 {y} 0"),
        joint(f"{side}_j2", f"{side}_l1", f"{side}_l2", "0.3 0 0"),
        joint(f"{side}_j3", f"{side}_l2", f"{side}_l3", "0.3 0 0"),
        f'<joint name="{side}_palm" type="fixed"><parent link="{side}_l3"/>'
        f'<child link="{side}_hand"/><origin xyz="0.1 0 0"/></joint>',
        joint(f"{side}_fj1", f"{side}_hand", f"{side}_f1", "0.01 0 0", lower=-0.6, upper=0.6),
        joint(f"{side}_fj2", f"{side}_f1", f"{side}_f2", "0.03 0 0", lower=0.0, upper=1.5),
        f'<joint name="{side}_tipj" type="fixed"><parent link="{side}_f2"/>'
        f'<child link="{side}_tip"/><origin xyz="0.03 0 0"/></joint>',
    ]
    return "".join(parts)


URDF = (
    f'<robot name="two_planar_arms">{link("torso")}{arm("left", 0.2)}{arm("right", -0.2)}</robot>'
)

HAND = """
[[hands]]
name = "{side}"
frame = "{side}_hand"
arm_joints = ["{side}_j1", "{side}_j2", "{side}_j3"]
heading_axis = [1.0, 0.0, 0.0]
finger_plane_x = [1.0, 0.0, 0.0]
finger_plane_y = [0.0, 1.0, 0.0]

[[hands.fingers]]
name = "finger"
tip_frame = "{side}_tip"
joints = ["{side}_fj1", "{side}_fj2"]
sector = {{ center_deg = {centre}, half_angle_deg = 30.0, d_min = 0.045, d_max = 0.071 }}
"""

DESCRIPTION = (
    'name = "two-planar-arms"\nurdf = "robot.urdf"\n'
    + HAND.format(side="left", centre=20.0)
    + HAND.format(side="right", centre=20.0)
    + "\n[neutral]\nleft_j1 = 0.6\nleft_j2 = -0.6\nleft_j3 = -0.3\n"
    "right_j1 = -0.6\nright_j2 = 0.6\nright_j3 = 0.3\n"
    "left_fj2 = 0.7\nright_fj2 = -0.0\nright_fj1 = 0.5\n"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--headless", action="store_true", help="(no viewer is used)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        Path(folder, "robot.urdf").write_text(URDF)
        description = Path(folder, "robot.toml")
        description.write_text(DESCRIPTION)
        robot = load_robot(description)
        print(robot)
        scenario = load_robot_scenario(
            "x", f'duration = 2.0\ndt = 0.002\nrobot = "{description}"\n'
        )
        controller = Controller(robot, scenario)
        q = controller.q0
        for _ in range(args.steps):
            tick = controller.step(q)
            q = tick.q_next
        print(f"hands at {tick.hand_states.round(3).tolist()}, status {tick.status}")


if __name__ == "__main__":
    main()
