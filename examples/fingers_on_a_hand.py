"""Fingertips of one hand driven by the finger law (12), held inside their sectors by the QP.

The goals lie outside the allowed sectors on purpose: each fingertip stops strictly inside.

    python examples/fingers_on_a_hand.py --steps 300 --headless
"""

from __future__ import annotations

import argparse

from dualnav import Controller, load_robot
from dualnav.control.robot_scenario import load_robot_scenario

SCENARIO = """
name = "fingers-example"
robot = "dualnav-bimanual"
duration = 4.0
dt = 0.002

[fingers]
params = { k = 2.0, K = 0.01 }
left.index = { goal = [0.09, 0.0] }      # beyond d_max = 0.076 m
left.middle = { goal = [0.03, 0.06] }    # beyond the sector's angle (rho 0.067 > d_min)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--headless", action="store_true", help="(no viewer is used)")
    args = parser.parse_args()
    controller = Controller(load_robot("dualnav-bimanual"), load_robot_scenario("x", SCENARIO))
    q = controller.q0
    worst = float("inf")
    for _ in range(args.steps):
        tick = controller.step(q)
        q = tick.q_next
        worst = min(worst, float(tick.finger_margins.min()))
    for finger, position, margins in zip(
        controller.fingers, tick.finger_positions, tick.finger_margins, strict=False
    ):
        print(
            f"{finger.label:13s} at {position.round(4).tolist()} m, margins "
            f"d_max {margins[0]:.4f} m, d_min {margins[1]:.4f} m, angle {margins[2]:.3f} rad"
        )
    print(f"smallest margin over the run: {worst:.5f} (never negative)")


if __name__ == "__main__":
    main()
