"""Run every built-in robot scenario and print the README's metrics table (markdown).

Usage: ``python benchmarks/scenario_table.py [--json PATH] [NAME ...]``.
"""

from __future__ import annotations

import argparse
import json

from dualnav.control.builtin import builtin_names, builtin_text
from dualnav.control.robot_run import robot_metrics, simulate_robot
from dualnav.control.robot_scenario import load_robot_scenario


def _fmt(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", help="write all metrics to this file")
    parser.add_argument("names", nargs="*")
    args = parser.parse_args()
    names = args.names or builtin_names("robot")
    print(
        "| scenario | robot, law | ticks | QP not optimal | min joint margin [rad] "
        "| min finger margin d_max / d_min [m] / angle [rad] | hands: final error [m] / "
        "heading [rad] | fingertips: max final error [m] | median tick [µs] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    everything = {}
    for name in names:
        scenario = load_robot_scenario(name, builtin_text("robot", name))
        metrics = robot_metrics(simulate_robot(scenario))
        everything[name] = metrics
        hands = [a for k, a in metrics["agents"].items() if "." not in k]
        fingers = [a for k, a in metrics["agents"].items() if "." in k]
        fm = metrics["min_finger_margin"]
        hand_text = ", ".join(
            f"{_fmt(a['final_position_error'], 2)} / {_fmt(a['final_heading_error'], 2)}"
            for a in hands
        )
        finger_err = max((a["final_position_error"] for a in fingers), default=None)
        print(
            f"| `{name}` | {metrics['robot']}, {metrics['law']} | {metrics['ticks']} | "
            f"{metrics['qp_failures']} | {_fmt(metrics['min_joint_limit_margin'], 3)} | "
            f"{_fmt(fm['d_max'], 2)} / {_fmt(fm['d_min'], 2)} / {_fmt(fm['angle'], 2)} | "
            f"{hand_text} | {_fmt(finger_err, 2)} | {metrics['tick_time_us']['median']:.0f} |",
            flush=True,
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(everything, f, indent=2)


if __name__ == "__main__":
    main()
