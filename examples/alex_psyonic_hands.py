"""The enclose scenario on example-robot-data's alex_psyonic_hands (3-D fingers, §D.4).

python examples/alex_psyonic_hands.py --html out/alex.html   # records a meshcat page
python examples/alex_psyonic_hands.py --steps 100 --headless
"""

from __future__ import annotations

import argparse

import numpy as np

from dualnav import Controller, load_robot, load_robot_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--headless", action="store_true", help="never open a viewer")
    parser.add_argument("--html", help="write a recorded animation to this file")
    args = parser.parse_args()
    robot = load_robot("alex_psyonic_hands")
    scenario = load_robot_scenario("alex-enclose")
    controller = Controller(robot, scenario)
    q = controller.q0
    ticks = []
    for _ in range(args.steps):
        tick = controller.step(q)
        ticks.append(tick)
        q = tick.q_next
    errors = np.linalg.norm(tick.hand_states[:, :2] - tick.hand_goals[:, :2], axis=1)
    print(
        f"{robot.name}: {robot.model.nv} DoF, {len(controller.fingers)} fingertips; after "
        f"{args.steps} ticks hand errors {np.round(errors, 4).tolist()} m, "
        f"smallest finger margin {min(t.finger_margins.min() for t in ticks):.4f}"
    )
    if args.html:
        from dualnav.control.robot_run import RobotRun
        from dualnav.viz.meshcat_viewer import record_animation

        run = RobotRun(
            scenario, controller, scenario.dt * np.arange(len(ticks)), ticks, "completed", "", 0.0
        )
        record_animation(run, args.html)
        print(f"animation: {args.html}")


if __name__ == "__main__":
    main()
