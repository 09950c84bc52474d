"""Random closed-loop runs of a robot: does anything ever break? (issue 6).

Usage: ``python benchmarks/random_runs.py [--runs N] [--ticks T] [--solver S] [--robot R]
[--json PATH]``.

``--robot`` is ``dualnav-bimanual`` (the default; scenario ``grasp``) or
``alex_psyonic_hands`` (scenario ``alex-enclose``; its fingertips are 3-D agents in cones,
EQUATIONS.md §D.4, and get random 3-D goals about their cones).

Each run (default 1000 runs of 2000 ticks) starts the ``grasp`` controller from a random
feasible configuration (the neutral one perturbed, or arm joints drawn uniformly inside
their limits; a start the controller refuses, e.g. a fingertip outside its sector, is
drawn again and counted as ``rejected starts``) with random goals: hand goals in the work
plane, a quarter of them far out of reach so that the arms push into their joint limits,
leader/follower or two static goals; fingertip goals about each sector, many outside it
(the finger must stop inside). Counted over all ticks: joint-limit violations beyond
1e-9, negative finger margins, NaN or infinite values, exceptions out of
``Controller.step`` (none should happen), QP ticks solved ``relaxed`` or answered
``zero``, and ticks where a law could not be evaluated and held its agent.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from dualnav import Controller, load_robot, load_robot_scenario
from dualnav.control.planar_scenario import Follow
from dualnav.control.robot_scenario import FingerGoal, HandGoal
from dualnav.errors import DualnavError

JOINT_TOLERANCE = 1e-9
#: The built-in scenario each robot's runs start from (laws, gains, QP settings).
SCENARIOS = {"dualnav-bimanual": "grasp", "alex_psyonic_hands": "alex-enclose"}
MIRROR = Follow("left", ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)), (0.0, 0.0, -math.pi))


@dataclass
class Totals:
    """Counts over every run."""

    runs: int = 0
    ticks: int = 0
    joint_violations: int = 0
    worst_joint_margin: float = math.inf
    negative_finger_margins: int = 0
    worst_finger_margin: float = math.inf
    nan_ticks: int = 0
    exceptions: int = 0
    rejected_starts: int = 0
    held_ticks: int = 0
    statuses: Counter = field(default_factory=Counter)
    failures: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["statuses"] = dict(self.statuses)
        out["failures"] = self.failures[:20]
        return out


def random_start(robot: Any, rng: np.random.Generator) -> np.ndarray:
    """Neutral perturbed (arms 0.3 rad, fingers 0.1 rad), or arms uniform in their limits."""
    model = robot.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    q = robot.q_neutral.copy()
    arms = np.zeros(model.nq, dtype=bool)
    for hand in robot.description.hands:
        for name in hand.arm_joints:
            arms[model.joints[model.getJointId(name)].idx_q] = True
    if rng.random() < 0.3:
        # uniform in the limits; within pi of the neutral for a continuous (unbounded) joint
        bounded = (np.abs(lower) < 1e10) & (np.abs(upper) < 1e10)
        low = np.where(bounded, lower, q - np.pi)
        high = np.where(bounded, upper, q + np.pi)
        q[arms] = rng.uniform(low[arms], high[arms])
    else:
        q[arms] += rng.normal(0.0, 0.3, size=int(arms.sum()))
    q[~arms] += rng.normal(0.0, 0.1, size=int((~arms).sum()))
    return np.clip(q, lower, upper)


def random_goals(robot: Any, rng: np.random.Generator) -> tuple[dict, dict]:
    """Hand goals (``[arms]``) and fingertip goals (``[fingers]``) of one run."""

    def hand_goal() -> tuple[float, float, float]:
        reach = 1.5 if rng.random() < 0.25 else 0.3  # far: the arm ends at its limits
        return (
            rng.uniform(-reach, reach),
            rng.uniform(-reach, reach + 0.1),
            rng.uniform(-math.pi, math.pi),
        )

    left, right = hand_goal(), hand_goal()
    while math.dist(left[:2], right[:2]) < 0.05:
        right = hand_goal()
    hands = {"left": HandGoal(goal=left)}
    hands["right"] = HandGoal(follow=MIRROR) if rng.random() < 0.5 else HandGoal(goal=right)
    fingers: dict[str, dict[str, FingerGoal]] = {}
    for hand in robot.description.hands:
        fingers[hand.name] = {}
        for finger in hand.fingers:
            s = finger.sector
            rho = rng.uniform(0.5 * s.d_min, 1.5 * s.d_max)
            if hand.finger_model == "3d":  # up to twice the cone's half angle off its axis
                off_axis = math.radians(rng.uniform(0.0, 2.0) * s.half_angle_deg)
                goal = rho * _tilted(_cone_axis(hand, finger), off_axis, rng)
                fingers[hand.name][finger.name] = FingerGoal(tuple(goal.tolist()))
                continue
            angle = math.radians(s.center_deg + rng.uniform(-2.0, 2.0) * s.half_angle_deg)
            fingers[hand.name][finger.name] = FingerGoal(
                (rho * math.cos(angle), rho * math.sin(angle))
            )
    return hands, fingers


def _cone_axis(hand: Any, finger: Any) -> np.ndarray:
    """A 3-D finger's nominal direction (as the controller takes it), unit, ``(3,)``."""
    direction = finger.direction
    if direction is None:
        c = math.radians(finger.sector.center_deg)
        direction = math.cos(c) * hand.finger_plane_x + math.sin(c) * hand.finger_plane_y
    direction = np.asarray(direction, float)
    return direction / np.linalg.norm(direction)


def _tilted(axis: np.ndarray, angle: float, rng: np.random.Generator) -> np.ndarray:
    """``axis`` turned by ``angle`` [rad] about a random axis normal to it."""
    normal = np.cross(axis, rng.normal(size=3))
    normal /= np.linalg.norm(normal)
    return math.cos(angle) * axis + math.sin(angle) * np.cross(normal, axis)


def one_run(robot: Any, base: Any, rng: np.random.Generator, ticks: int, totals: Totals) -> None:
    """One random run folded into ``totals``."""
    model = robot.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    hands, fingers = random_goals(robot, rng)
    scenario = replace(base, hands=hands, fingers=fingers)
    controller = None
    for _ in range(50):
        try:
            controller = Controller(robot, scenario, q0=random_start(robot, rng))
            break
        except DualnavError:  # an infeasible start is refused with a message: draw again
            totals.rejected_starts += 1
    if controller is None:
        totals.failures.append("no feasible start in 50 draws")
        return
    totals.runs += 1
    q = controller.q0
    for n in range(ticks):
        try:
            tick = controller.step(q)
        except Exception as error:  # noqa: BLE001 - counted: the loop must never raise
            totals.exceptions += 1
            totals.failures.append(f"run {totals.runs} tick {n}: {type(error).__name__}: {error}")
            return
        totals.ticks += 1
        totals.statuses[tick.status] += 1
        totals.held_ticks += "holding it" in tick.reason
        values = (
            tick.q_next,
            tick.velocity,
            tick.hand_states,
            tick.finger_positions,
            tick.finger_margins,
            tick.hand_controls,
            tick.finger_controls,
        )
        if not all(np.all(np.isfinite(v)) for v in values):
            totals.nan_ticks += 1
            totals.failures.append(f"run {totals.runs} tick {n}: a NaN or infinite value")
            return
        q = tick.q_next
        joint = min(float(np.min(q - lower)), float(np.min(upper - q)))
        totals.worst_joint_margin = min(totals.worst_joint_margin, joint)
        totals.joint_violations += joint < -JOINT_TOLERANCE
        finger = float(np.min(tick.finger_margins))
        totals.worst_finger_margin = min(totals.worst_finger_margin, finger)
        totals.negative_finger_margins += finger < 0.0


def random_runs(
    runs: int = 1000,
    ticks: int = 2000,
    solver: str | None = None,
    seed: int = 0,
    progress: bool = False,
    robot_name: str = "dualnav-bimanual",
) -> Totals:
    """``runs`` random runs of ``ticks`` ticks each; returns the counts."""
    robot = load_robot(robot_name)
    base = load_robot_scenario(SCENARIOS[robot_name])
    if solver is not None:
        base = replace(base, solver=solver)
    totals = Totals()
    start = time.perf_counter()
    for r in range(runs):
        one_run(robot, base, np.random.default_rng([seed, r]), ticks, totals)
        if progress and (r + 1) % max(1, runs // 20) == 0:
            print(f"  {r + 1}/{runs} runs, {time.perf_counter() - start:.0f} s", flush=True)
    totals.wall_s = time.perf_counter() - start
    return totals


def format_summary(totals: Totals) -> str:
    """The counts as a two-column table."""
    rows = [
        ("runs", totals.runs),
        ("ticks", totals.ticks),
        ("joint-limit violations > 1e-9 [ticks]", totals.joint_violations),
        ("worst joint-limit margin [rad]", f"{totals.worst_joint_margin:.3g}"),
        ("negative finger margins [ticks]", totals.negative_finger_margins),
        ("worst finger margin [m or rad]", f"{totals.worst_finger_margin:.3g}"),
        ("NaN / infinite [ticks]", totals.nan_ticks),
        ("exceptions out of step()", totals.exceptions),
        ("QP relaxed [ticks]", totals.statuses.get("relaxed", 0)),
        ("QP zero [ticks]", totals.statuses.get("zero", 0)),
        ("law held its agent [ticks]", totals.held_ticks),
        ("rejected starts (drawn again)", totals.rejected_starts),
        ("wall time [s]", f"{totals.wall_s:.1f}"),
        ("ticks per second", f"{totals.ticks / totals.wall_s:.0f}" if totals.wall_s else "-"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"failure: {f}" for f in totals.failures[:10]]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--solver", help="QP backend (default: the scenario's, daqp)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robot", choices=sorted(SCENARIOS), default="dualnav-bimanual")
    parser.add_argument("--json", help="write the counts to this file")
    args = parser.parse_args()
    print(
        f"# random runs of {args.robot}: {args.runs} x {args.ticks} ticks, "
        f"solver {args.solver or 'daqp'}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"
    )
    totals = random_runs(
        args.runs, args.ticks, args.solver, args.seed, progress=True, robot_name=args.robot
    )
    print(format_summary(totals))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(totals.as_dict(), f, indent=2)


if __name__ == "__main__":
    main()
