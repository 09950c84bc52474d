"""Soak test: one Controller for many ticks, goals changing every few seconds (issue 6).

Usage: ``python benchmarks/soak.py [--ticks N] [--period S] [--samples K] [--json PATH]``.

Runs the ``grasp`` robot scenario in closed loop (the next measured ``q`` is the
integrated command) for ``--ticks`` ticks (default 100 000, 200 s of robot time at
dt = 2 ms). Every ``--period`` seconds of robot time the leader hand gets a new goal (the
follower keeps its mirror formation) and every fingertip a new goal, some of them outside
its sector; the goals are changed in the controller's law objects
(``controller.hand_nav``, ``controller.finger_laws``), so the same Controller, tasks and
QP run the whole time. Memory is sampled ``--samples`` times: Python allocations
(``tracemalloc``, unless ``--no-tracemalloc``) and the resident set size (``VmRSS`` of
``/proc/self/status``). The table gives, per interval, the memory, the worst joint-limit
margin and finger margins, and the QP status counts; the summary gives the growth in %
from the first sample (after the warm-up interval) to the last, and ticks per second.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import time
import tracemalloc
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from dualnav import Controller, load_robot, load_robot_scenario
from dualnav.control.agents import build_hand_navigation
from dualnav.control.robot_scenario import HandGoal
from dualnav.navigation import FingerNavigation


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (``VmRSS``; 0 where /proc is missing)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def set_hand_goal(controller: Controller, leader_goal: np.ndarray) -> None:
    """Give the first hand a new static goal; hands that follow keep their formation."""
    scenario = controller.scenario
    first = controller.hand_names[0]
    spec = scenario.hands.get(first)
    if spec is None or spec.follow is None:  # a follower keeps following
        hands = {**scenario.hands, first: HandGoal(goal=tuple(map(float, leader_goal)))}
        scenario = replace(scenario, hands=hands)
    controller.hand_nav = build_hand_navigation(
        scenario, controller.hand_names, controller.hand_states0
    )[1]


def random_finger_goals(
    controller: Controller, rng: np.random.Generator, outside: float
) -> list[np.ndarray]:
    """A goal for every fingertip about its sector, outside it with odds ``outside``.

    Returns one ``(n, 2)`` array per entry of ``controller.finger_laws``.
    """
    all_goals = []
    for law, _ in controller.finger_laws:
        goals = []
        for sector in law.sectors:
            if rng.random() < outside:  # beyond a bound: the finger must stop inside
                rho = rng.uniform(0.7 * sector.d_min, 1.3 * sector.d_max)
                angle = sector.center + rng.uniform(-2.0, 2.0) * sector.half_angle
            else:
                rho = rng.uniform(sector.d_min, sector.d_max)
                angle = sector.center + rng.uniform(-1.0, 1.0) * sector.half_angle
            goals.append([rho * math.cos(angle), rho * math.sin(angle)])
        all_goals.append(np.array(goals))
    return all_goals


def set_finger_goals(controller: Controller, goals: list[np.ndarray]) -> None:
    """Replace each hand's finger law by one with the same sectors and the new goals."""
    controller.finger_laws = [
        (FingerNavigation(law.params, law.sectors, g, names=law.names), idx)
        for (law, idx), g in zip(controller.finger_laws, goals, strict=True)
    ]


def random_leader_goal(rng: np.random.Generator) -> np.ndarray:
    """A goal for the first hand in the region the enclose scenarios use (work plane)."""
    return np.array(
        [rng.uniform(0.06, 0.25), rng.uniform(-0.10, 0.20), -math.pi + rng.uniform(-0.5, 0.5)]
    )


@dataclass
class Interval:
    """What one sampling interval measured."""

    tick: int
    rss_mb: float
    traced_mb: float
    joint_margin: float
    finger_margin: np.ndarray  # (3,): d_max, d_min, angle
    statuses: Counter = field(default_factory=Counter)
    objects: int = 0  # live objects tracked by the garbage collector, after a collection


@dataclass
class SoakResult:
    """The intervals and the summary of a soak run."""

    ticks: int
    wall_s: float
    intervals: list[Interval]
    statuses: Counter
    goal_changes: int
    nan_ticks: int

    @property
    def ticks_per_s(self) -> float:
        return self.ticks / self.wall_s if self.wall_s > 0 else math.inf

    def growth_percent(self, key: str) -> float:
        """Growth of ``rss_mb``, ``traced_mb`` or ``objects``, first sample to last [%]."""
        first, last = getattr(self.intervals[0], key), getattr(self.intervals[-1], key)
        return 100.0 * (last - first) / first if first > 0 else 0.0

    def worst_joint_margin(self) -> float:
        return min(i.joint_margin for i in self.intervals)

    def worst_finger_margin(self) -> np.ndarray:
        return np.min([i.finger_margin for i in self.intervals], axis=0)

    def as_dict(self) -> dict[str, Any]:
        return {
            "ticks": self.ticks,
            "wall_s": self.wall_s,
            "ticks_per_s": self.ticks_per_s,
            "goal_changes": self.goal_changes,
            "nan_ticks": self.nan_ticks,
            "statuses": dict(self.statuses),
            "rss_growth_percent": self.growth_percent("rss_mb"),
            "traced_growth_percent": self.growth_percent("traced_mb"),
            "objects_growth_percent": self.growth_percent("objects"),
            "worst_joint_margin": self.worst_joint_margin(),
            "worst_finger_margin": dict(
                zip(("d_max", "d_min", "angle"), self.worst_finger_margin().tolist(), strict=True)
            ),
            "intervals": [
                {
                    "tick": i.tick,
                    "rss_mb": i.rss_mb,
                    "traced_mb": i.traced_mb,
                    "objects": i.objects,
                    "joint_margin": i.joint_margin,
                    "finger_margin": i.finger_margin.tolist(),
                    "statuses": dict(i.statuses),
                }
                for i in self.intervals
            ],
        }


def run_soak(
    ticks: int = 100_000,
    period_s: float = 3.0,
    samples: int = 20,
    seed: int = 0,
    solver: str | None = None,
    trace: bool = True,
    outside: float = 0.3,
    cycle: int = 0,
) -> SoakResult:
    """Run the soak and return its figures (see the module docstring).

    ``cycle > 0`` draws that many goal sets once and applies them in turn (a periodic
    input, for drift checks); 0 draws a new set at every change.
    """
    from dataclasses import replace

    robot = load_robot("dualnav-bimanual")
    scenario = load_robot_scenario("grasp")
    if solver is not None:
        scenario = replace(scenario, solver=solver)
    controller = Controller(robot, scenario)
    model = robot.model
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    rng = np.random.default_rng(seed)
    period = max(1, round(period_s / scenario.dt))
    interval_ticks = max(1, ticks // max(samples, 1))
    goal_sets = [
        (random_leader_goal(rng), random_finger_goals(controller, rng, outside))
        for _ in range(cycle)
    ]
    q = controller.q0
    statuses: Counter = Counter()
    intervals: list[Interval] = []
    current = Interval(0, 0.0, 0.0, math.inf, np.full(3, math.inf))
    goal_changes = nan_ticks = 0
    gc.collect()
    if trace:
        tracemalloc.start()
    start = time.perf_counter()
    try:
        for n in range(1, ticks + 1):
            if n % period == 0:
                if goal_sets:
                    hand_goal, finger_goals = goal_sets[goal_changes % len(goal_sets)]
                else:
                    hand_goal = random_leader_goal(rng)
                    finger_goals = random_finger_goals(controller, rng, outside)
                set_hand_goal(controller, hand_goal)
                set_finger_goals(controller, finger_goals)
                goal_changes += 1
            tick = controller.step(q)
            q = tick.q_next
            if not (
                np.all(np.isfinite(q))
                and np.all(np.isfinite(tick.velocity))
                and np.all(np.isfinite(tick.finger_margins))
            ):
                nan_ticks += 1
                q = tick.q  # never feed a NaN back
            current.statuses[tick.status] += 1
            margin = min(float(np.min(q - lower)), float(np.min(upper - q)))
            current.joint_margin = min(current.joint_margin, margin)
            np.minimum(
                current.finger_margin, tick.finger_margins.min(axis=0), out=current.finger_margin
            )
            if n % interval_ticks == 0 or n == ticks:
                current.tick = n
                current.rss_mb = rss_bytes() / 2**20
                current.traced_mb = tracemalloc.get_traced_memory()[0] / 2**20 if trace else 0.0
                gc.collect()
                current.objects = len(gc.get_objects())
                statuses.update(current.statuses)
                intervals.append(current)
                current = Interval(0, 0.0, 0.0, math.inf, np.full(3, math.inf))
    finally:
        wall = time.perf_counter() - start
        if trace:
            tracemalloc.stop()
    return SoakResult(ticks, wall, intervals, statuses, goal_changes, nan_ticks)


def format_table(result: SoakResult) -> str:
    """The per-interval table and the summary lines."""
    lines = [
        f"{'tick':>8}{'RSS [MB]':>10}{'traced [MB]':>13}{'objects':>9}{'joint margin':>14}"
        f"{'finger margins d_max/d_min/angle':>36}  statuses"
    ]
    for i in result.intervals:
        margins = "/".join(f"{m:.3g}" for m in i.finger_margin)
        status = ", ".join(f"{k} {v}" for k, v in sorted(i.statuses.items()))
        lines.append(
            f"{i.tick:>8d}{i.rss_mb:>10.1f}{i.traced_mb:>13.3f}{i.objects:>9d}"
            f"{i.joint_margin:>14.3g}"
            f"{margins:>36}  {status}"
        )
    worst = "/".join(f"{m:.3g}" for m in result.worst_finger_margin())
    lines += [
        f"ticks {result.ticks} in {result.wall_s:.1f} s: {result.ticks_per_s:.0f} ticks/s; "
        f"{result.goal_changes} goal changes; NaN ticks {result.nan_ticks}",
        f"memory growth from the first sample to the last: RSS "
        f"{result.growth_percent('rss_mb'):+.2f} %, traced "
        f"{result.growth_percent('traced_mb'):+.2f} %, objects "
        f"{result.growth_percent('objects'):+.2f} %",
        f"worst joint-limit margin {result.worst_joint_margin():.3g}; worst finger margins "
        f"{worst}; QP statuses {dict(result.statuses)}",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--ticks", type=int, default=100_000)
    parser.add_argument("--period", type=float, default=3.0, help="goal period [s of robot time]")
    parser.add_argument("--samples", type=int, default=20, help="memory samples")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--cycle",
        type=int,
        default=0,
        help="repeat this many goal sets in turn (0: new goals every period)",
    )
    parser.add_argument("--solver", help="QP backend (default: the scenario's)")
    parser.add_argument("--no-tracemalloc", action="store_true", help="RSS only (faster)")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()
    print(
        f"# soak: grasp, {args.ticks} ticks, goals every {args.period:g} s, {os.cpu_count()} "
        f"cores, load {os.getloadavg()[0]:.2f}, tracemalloc {not args.no_tracemalloc}"
    )
    result = run_soak(
        args.ticks,
        args.period,
        args.samples,
        args.seed,
        args.solver,
        not args.no_tracemalloc,
        cycle=args.cycle,
    )
    print(format_table(result))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result.as_dict(), f, indent=2)


if __name__ == "__main__":
    main()
