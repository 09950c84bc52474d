"""Enclose an object with both hands of the bundled robot, driven from the Python API.

python examples/enclose_api.py            # runs 10 s of control, prints the errors
python examples/enclose_api.py --viewer   # the same in a live meshcat window
python examples/enclose_api.py --steps 200 --headless   # bounded (what the tests run)
"""

from __future__ import annotations

import argparse

import numpy as np

from dualnav import Controller, load_robot, load_robot_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=5000, help="control ticks (2 ms each)")
    parser.add_argument("--viewer", action="store_true", help="show a live meshcat window")
    parser.add_argument("--headless", action="store_true", help="never open a viewer")
    args = parser.parse_args()

    robot = load_robot("dualnav-bimanual")
    scenario = load_robot_scenario("enclose")
    controller = Controller(robot, scenario)
    viewer = None
    if args.viewer and not args.headless:
        from dualnav.viz.meshcat_viewer import LiveViewer

        viewer = LiveViewer(robot)
        print(f"meshcat: {viewer.url}")
    q = controller.q0
    for n in range(args.steps):
        tick = controller.step(q)  # measured q in, joint velocity out
        q = tick.q_next  # a real robot would be sent tick.velocity
        if viewer is not None and n % 15 == 0:
            viewer.display(q)
    errors = np.linalg.norm(tick.hand_states[:, :2] - tick.hand_goals[:, :2], axis=1)
    print(
        f"after {args.steps} ticks: hand position errors {np.round(errors, 4).tolist()} m, "
        f"QP status {tick.status}, smallest finger margin {tick.finger_margins.min():.4f}"
    )


if __name__ == "__main__":
    main()
