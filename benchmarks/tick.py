"""Wall time of one closed-loop control tick on the bundled robots, against pink (issue 5).

Usage: ``python benchmarks/tick.py [--ticks N] [--warmup N] [--json PATH] [--quick]``.

For each bundled robot, a scenario with every agent active (both hands driven by the
nonholonomic law, every fingertip given a goal inside its sector or cone) runs in closed
loop (the next measured ``q`` is the tick's ``q_next``) and each ``Controller.step`` is
timed: median, p99 and min over ``--ticks`` ticks after ``--warmup`` ticks, for every
installed QP solver. In the same run:

* pink's ``solve_ik`` on the same frames (a ``FrameTask`` per hand, position and
  orientation, and per fingertip, position only; a posture task), the same joint limits
  (``ConfigurationLimit`` and ``VelocityLimit``), for each solver pink can use; the timed
  part is ``configuration.update(q)``, ``solve_ik`` and ``integrate``; targets move along
  a small circle, set outside the timed part;
* the stages of our tick timed separately on the same loop, with the controller's own
  methods: the hands (measure, law, twist targets), the fingertips (measure, law (12),
  targets), build the QP, solve it, integrate (with the safety step), and "one call": what
  the tick runs instead of the first four (``control.tick_kernel``: the hands and the
  fingertips commanded, the QP built and the solver's first pass, in one compiled call);
* the default solver again with the garbage collector disabled in its timed loop;
* the slope of the median tick against the number of fingertip agents (alex with 1 to 5
  fingers per hand), and of the minima and of the sum of the stages' medians (steadier:
  each loop follows its own trajectory, and the solver's work varies with it).

All runs of one robot are interleaved (20 turns each), so that the load of other
processes falls on all of them alike. The process is pinned to one core and OpenBLAS to one
thread; the GC is enabled unless said otherwise. Accuracy per solver: the worst joint-limit
margin and the worst finger constraint margin over the run (the bar: >= -1e-9 and >= 0).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, before numpy loads OpenBLAS

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import qpsolvers  # noqa: E402

from dualnav.control.controller import Controller  # noqa: E402
from dualnav.control.robot_scenario import load_robot_scenario  # noqa: E402
from dualnav.kinematics import prepare_ik, prepared_ik, safe_step  # noqa: E402
from dualnav.kinematics.safety import checked_limits  # noqa: E402
from dualnav.robot_models import load_robot  # noqa: E402
from dualnav.robot_models.loader import BUNDLED  # noqa: E402

DEFAULT_SOLVER = "daqp"
ROBOTS = ("alex_psyonic_hands", "dualnav-bimanual")
# the arms of the built-in scenario "enclose": the left hand to a goal, the right one mirrors it
ARMS = "\n".join(
    [
        "[arms]",
        'law = "nonholonomic"',
        "params = { k = 80.0, h = 1.0, lambda = 0.01, Ku = 1.0, Komega = 10.0, Kz = 5.0, Kc = 0.1,"
        " eps_nh = 1e-5 }",
        "left = { goal = [0.1, 0.0, -3.141592653589793] }",
        'right = { follow = { agent = "left", matrix = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]],'
        " offset = [0, 0, -3.141592653589793] } }",
        "",
    ]
)


# ----------------------------------------------------------------------------- scenarios
def _tilted(direction: np.ndarray, angle: float) -> np.ndarray:
    """``direction`` turned by ``angle`` [rad] about an axis normal to it."""
    n = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    axis = np.cross(n, helper)
    axis /= np.linalg.norm(axis)
    return math.cos(angle) * n + math.sin(angle) * np.cross(axis, n)


def finger_goals(robot: Any) -> list[str]:
    """A goal inside every fingertip's set: mid radius, 40 % of the half angle off centre."""
    lines = []
    for hand in robot.description.hands:
        for finger in hand.fingers:
            s = finger.sector
            radius = 0.5 * (s.d_min + s.d_max)
            offset = math.radians(0.4 * s.half_angle_deg)
            if hand.finger_model == "3d":
                goal = radius * _tilted(np.asarray(finger.direction, float), offset)
                angle = math.acos(
                    goal
                    @ finger.direction
                    / (np.linalg.norm(goal) * np.linalg.norm(finger.direction))
                )
            else:
                bearing = math.radians(s.center_deg) + offset
                goal = radius * np.array([math.cos(bearing), math.sin(bearing)])
                angle = offset
            inside = s.d_min < np.linalg.norm(goal) < s.d_max and angle < math.radians(
                s.half_angle_deg
            )
            if not inside:
                raise RuntimeError(f"goal of {hand.name}.{finger.name} is outside its set")
            numbers = ", ".join(f"{v:.6f}" for v in goal)
            lines.append(f"{hand.name}.{finger.name} = {{ goal = [{numbers}] }}")
    return lines


def scenario_text(robot: Any, robot_name: str, solver: str) -> str:
    """A scenario with both hands and every fingertip driven (all agents active)."""
    head = [
        f'name = "bench-{solver}"',
        f'robot = "{robot_name}"',
        "duration = 100.0",
        "dt = 0.002",
        f'solver = "{solver}"',
    ]
    return "\n".join(head + [ARMS, "[fingers]", *finger_goals(robot)]) + "\n"


def alex_with_fingers(per_hand: int, folder: Path) -> Path:
    """alex's description with only its first ``per_hand`` fingers on each hand."""
    text = BUNDLED["alex_psyonic_hands"].read_text(encoding="utf-8")
    hands = re.split(r"(?m)^\[\[hands\]\]\n", text)
    kept = [hands[0]]
    for hand in hands[1:]:
        body, _, tail = hand.partition("\n[neutral]")
        parts = re.split(r"(?m)^(?=\[\[hands\.fingers\]\])", body)
        kept.append("".join(parts[: 1 + per_hand]) + (("\n[neutral]" + tail) if tail else ""))
    path = folder / f"alex_{per_hand}.toml"
    path.write_text("[[hands]]\n".join(kept), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- timing
def summary(times_s: list[float]) -> dict[str, float]:
    us = 1e6 * np.asarray(times_s)
    return {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "min_us": float(np.min(us)),
    }


class DualnavLoop:
    """``Controller.step`` in closed loop, timed, with the accuracy figures of the run."""

    def __init__(self, robot: Any, name: str, solver: str, gc_disabled: bool = False) -> None:
        text = scenario_text(robot, name, solver)
        self.controller = Controller(robot, load_robot_scenario(name, text))
        self.q = self.controller.q0
        self.gc_disabled = gc_disabled
        lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        bounded = (np.abs(lower) < 1e30) & (np.abs(upper) < 1e30)
        self._lower, self._upper = lower[bounded], upper[bounded]
        self._bounded = bounded
        self.times: list[float] = []
        self.worst_joint = self.worst_finger = math.inf
        self.statuses: dict[str, int] = {}

    def run(self, ticks: int, timed: bool = True) -> None:
        controller, clock = self.controller, time.perf_counter
        if self.gc_disabled:
            gc.disable()
        try:
            for _ in range(ticks):
                start = clock()
                tick = controller.step(self.q)
                elapsed = clock() - start
                self.q = tick.q_next
                if timed:
                    self._record(tick, elapsed)
        finally:
            gc.enable()

    def _record(self, tick: Any, elapsed: float) -> None:
        self.times.append(elapsed)
        self.statuses[tick.status] = self.statuses.get(tick.status, 0) + 1
        q = self.q[self._bounded]
        self.worst_joint = min(
            self.worst_joint, float(np.min(q - self._lower)), float(np.min(self._upper - q))
        )
        if tick.finger_margins.size:
            self.worst_finger = min(self.worst_finger, float(np.min(tick.finger_margins)))

    def result(self) -> dict[str, Any]:
        controller = self.controller
        return {
            **summary(self.times),
            "worst_joint_margin": self.worst_joint,
            "worst_finger_margin": self.worst_finger,
            "statuses": self.statuses,
            "agents": len(controller.hands) + len(controller.fingers),
        }


class StageLoop:
    """The stages of a tick timed one by one, along the controller's own closed loop."""

    STAGES = ("hands", "fingers", "build QP", "solve", "integrate", "one call")

    def __init__(self, robot: Any, name: str) -> None:
        text = scenario_text(robot, name, DEFAULT_SOLVER)
        self.controller = controller = Controller(robot, load_robot_scenario(name, text))
        self.problem, self.backend = prepare_ik(
            controller.configuration, controller.tasks, controller.limits, DEFAULT_SOLVER
        )
        self.q = controller.q0
        # the limits solve_ik's safety step checks: the others are exact inside the bounds
        self.checked_limits = checked_limits(controller.limits)
        self.times: dict[str, list[float]] = {key: [] for key in self.STAGES}

    def run(self, ticks: int, timed: bool = True) -> None:
        controller, problem, backend = self.controller, self.problem, self.backend
        config, dt, clock = controller.configuration, controller.dt, time.perf_counter
        damping = controller.scenario.qp["damping"]
        tasks, limits = controller.tasks, controller.limits
        for _ in range(ticks):
            tick = controller.step(self.q)  # the closed loop's own tick
            t0 = clock()
            config.update(self.q)  # the tick's stages again, each timed, same methods
            reasons: list[str] = []
            controller.command_hands(config, reasons)
            t1 = clock()
            controller.command_fingers(config, reasons)
            t2 = clock()
            problem.assemble(config, dt, damping)
            t3 = clock()
            x, _ = backend.solve(
                problem.P,
                problem.c,
                problem.G,
                problem.h,
                problem.lb,
                problem.ub,
                problem.structure,
            )
            t4 = clock()
            velocity = tick.velocity if x is None else np.clip(x, problem.lb, problem.ub)
            safe_step(config, velocity, dt, self.checked_limits)
            t5 = clock()
            # what the tick runs instead of the first four: one compiled call (tick_kernel)
            controller._commands_and_qp(config, prepared_ik(config, tasks, limits))
            t6 = clock()
            if timed:
                for key, a, b in zip(
                    self.STAGES, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6), strict=True
                ):
                    self.times[key].append(b - a)
            self.q = tick.q_next

    def result(self) -> dict[str, dict[str, float]]:
        return {key: summary(values) for key, values in self.times.items()}


class PinkLoop:
    """pink's differential IK on the same frames and joint limits, in closed loop."""

    def __init__(self, robot: Any, solver: str) -> None:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        self.pink, self.solver = pink, solver
        model = robot.model
        self.q = np.array(robot.q_neutral)
        self.configuration = pink.Configuration(model, model.createData(), self.q)
        hands = [hand.frame for hand in robot.description.hands]
        tips = [f.tip_frame for hand in robot.description.hands for f in hand.fingers]
        self.frame_tasks = [FrameTask(f, position_cost=1.0, orientation_cost=1.0) for f in hands]
        self.frame_tasks += [FrameTask(f, position_cost=1.0, orientation_cost=0.0) for f in tips]
        self.starts = [
            self.configuration.get_transform_frame_to_world(t.frame).copy()
            for t in self.frame_tasks
        ]
        posture = PostureTask(cost=1e-3)
        posture.set_target(self.q)
        self.tasks = [*self.frame_tasks, posture]
        self.limits = [ConfigurationLimit(model), VelocityLimit(model)]
        self.n, self.times = 0, []

    def run(self, ticks: int, timed: bool = True) -> None:
        pink, configuration, dt = self.pink, self.configuration, 0.002
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # qpsolvers' sparse-conversion warnings (osqp)
            for _ in range(ticks):
                self.n += 1
                shift = 0.02 * np.array([math.cos(self.n * dt), math.sin(self.n * dt), 0.0])
                for task, start in zip(self.frame_tasks, self.starts, strict=True):
                    task.set_target(pin.SE3(start.rotation, start.translation + shift))
                begin = time.perf_counter()
                configuration.update(self.q)
                velocity = pink.solve_ik(
                    configuration,
                    self.tasks,
                    dt,
                    solver=self.solver,
                    limits=self.limits,
                    damping=1e-6,
                    safety_break=False,
                )
                self.q = configuration.integrate(velocity, dt)
                if timed:
                    self.times.append(time.perf_counter() - begin)

    def result(self) -> dict[str, Any]:
        return {**summary(self.times), "solver": self.solver}


def interleave(loops: list[Any], ticks: int, warmup: int, rounds: int = 20) -> None:
    """Warm every loop up, then time them in turns of ``ticks / rounds`` ticks each.

    Turns spread the load of other processes over all loops alike, so that their ratios
    hold even when the absolute figures move.
    """
    for loop in loops:
        loop.run(warmup, timed=False)
    gc.collect()
    share = max(ticks // rounds, 1)
    for _ in range(rounds):
        for loop in loops:
            loop.run(share)


def pink_available() -> bool:
    try:
        import pink  # noqa: F401
    except ImportError:
        return False
    return True


def slope(ticks: int, warmup: int) -> dict[str, Any]:
    """Median tick (and stage) of alex against its number of fingertip agents, fitted slopes."""
    counts = [2 * per_hand for per_hand in range(1, 6)]
    with tempfile.TemporaryDirectory() as folder:
        paths = [alex_with_fingers(count // 2, Path(folder)) for count in counts]
        robots = [load_robot(path) for path in paths]
        loops = [DualnavLoop(r, str(p), DEFAULT_SOLVER) for r, p in zip(robots, paths, strict=True)]
        stages = [StageLoop(r, str(p)) for r, p in zip(robots, paths, strict=True)]
        interleave([*loops, *stages], ticks, warmup)
    ticks_us = [loop.result()["median_us"] for loop in loops]
    minima_us = [loop.result()["min_us"] for loop in loops]
    stage_us = [{k: v["median_us"] for k, v in loop.result().items()} for loop in stages]
    fits = {"tick": float(np.polyfit(counts, ticks_us, 1)[0])}
    for key in StageLoop.STAGES:
        fits[key] = float(np.polyfit(counts, [s[key] for s in stage_us], 1)[0])
    # Each closed loop follows its own trajectory (the QP's active set, hence the solver's
    # work, differs with the number of fingers), so the medians of whole ticks scatter by
    # tens of us; the minima and the sum of the stages' medians are steadier estimates.
    stage_sums = [sum(v for k, v in s.items() if k != "one call") for s in stage_us]
    return {
        "fingertips": counts,
        "median_us": ticks_us,
        "min_us": minima_us,
        "stage_median_us": stage_us,
        "us_per_fingertip": fits["tick"],
        "min_us_per_fingertip": float(np.polyfit(counts, minima_us, 1)[0]),
        "stage_sum_us_per_fingertip": float(np.polyfit(counts, stage_sums, 1)[0]),
        "stage_us_per_fingertip": fits,
    }


# ----------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000, help="timed ticks per run")
    parser.add_argument("--warmup", type=int, default=300, help="untimed ticks first")
    parser.add_argument("--json", help="write the figures to this file")
    parser.add_argument("--quick", action="store_true", help="skip the slope and GC runs")
    args = parser.parse_args()
    core = max(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    solvers = sorted(qpsolvers.available_solvers)
    pink_solvers = [s for s in ("daqp", "proxqp", "osqp", "quadprog", "clarabel") if s in solvers]
    if not pink_available():
        pink_solvers = []
    print(
        f"# {os.cpu_count()} cores, pinned to core {core}, load {os.getloadavg()[0]:.2f} "
        f"(1 min), OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, GC enabled; "
        f"{args.ticks} timed ticks after {args.warmup}, all runs of a robot interleaved in "
        "20 turns; times in us"
    )
    results: dict[str, Any] = {"robots": {}, "load": os.getloadavg()[0]}
    header = (
        f"{'robot':<20}{'solver':<8}{'median':>8}{'p99':>8}{'min':>8}   "
        f"{'pink':>6}{'p99':>8}{'min':>8}{'ratio':>7}  {'joint m.':>9}{'finger m.':>10}"
    )
    print(header)
    for name in ROBOTS:
        robot = load_robot(name)
        ours = {solver: DualnavLoop(robot, name, solver) for solver in solvers}
        theirs = {solver: PinkLoop(robot, solver) for solver in pink_solvers}
        stages = StageLoop(robot, name)
        gc_off = None if args.quick else DualnavLoop(robot, name, DEFAULT_SOLVER, True)
        loops = [*ours.values(), *theirs.values(), stages] + ([gc_off] if gc_off else [])
        interleave(loops, args.ticks, args.warmup)
        per_solver: dict[str, Any] = {}
        for solver, loop in ours.items():
            mine = loop.result()
            other = theirs[solver].result() if solver in theirs else None
            ratio = mine["median_us"] / other["median_us"] if other else math.nan
            per_solver[solver] = {"dualnav": mine, "pink": other, "ratio_median": ratio}
            pink_cols = (
                f"{other['median_us']:>6.0f}{other['p99_us']:>8.0f}{other['min_us']:>8.0f}"
                if other
                else f"{'-':>6}{'-':>8}{'-':>8}"
            )
            print(
                f"{name:<20}{solver:<8}{mine['median_us']:>8.0f}{mine['p99_us']:>8.0f}"
                f"{mine['min_us']:>8.0f}   {pink_cols}{ratio:>7.2f}  "
                f"{mine['worst_joint_margin']:>9.2g}{mine['worst_finger_margin']:>10.2g}"
            )
        pinks = [v["pink"] for v in per_solver.values() if v["pink"]]
        fastest = min(pinks, key=lambda p: p["median_us"]) if pinks else None
        default = per_solver[DEFAULT_SOLVER]["dualnav"]
        entry: dict[str, Any] = {
            "dualnav": {k: default[k] for k in ("median_us", "p99_us", "min_us")},
            "pink": fastest,
            "ratio_median": default["median_us"] / fastest["median_us"] if fastest else None,
            # steadier when the machine's speed moves during the run (medians move with it)
            "ratio_min": default["min_us"] / fastest["min_us"] if fastest else None,
            "solver": DEFAULT_SOLVER,
            "agents": default["agents"],
            "nv": robot.model.nv,
            "solvers": per_solver,
            "stages": stages.result(),
        }
        if gc_off is not None:
            entry["gc_disabled"] = gc_off.result()
        results["robots"][name] = entry
        if fastest:
            print(
                f"{name:<20}{'':<8}default {DEFAULT_SOLVER} vs pink's fastest "
                f"({fastest['solver']}): ratio {entry['ratio_median']:.2f} (of the minima "
                f"{entry['ratio_min']:.2f})"
            )
    print(
        "\n# stages of the tick one by one, default solver (median / p99 / min, us); the tick "
        'runs the first four as "one call" (hands to the solver\'s first pass)'
    )
    for name, entry in results["robots"].items():
        parts = "  ".join(
            f"{k} {v['median_us']:.0f}/{v['p99_us']:.0f}/{v['min_us']:.0f}"
            for k, v in entry["stages"].items()
        )
        total = sum(v["median_us"] for k, v in entry["stages"].items() if k != "one call")
        print(
            f"{name:<20}{parts}  (sum of medians {total:.0f}; full tick "
            f"{entry['dualnav']['median_us']:.0f})"
        )
        if "gc_disabled" in entry:
            off = entry["gc_disabled"]
            print(
                f"{'':<20}gc disabled: median {off['median_us']:.0f}, p99 "
                f"{off['p99_us']:.0f}, min {off['min_us']:.0f}"
            )
    if not args.quick:
        results["slope"] = slope(args.ticks // 2, args.warmup)
        s = results["slope"]
        pairs = ", ".join(
            f"{int(n)}: {m:.0f}" for n, m in zip(s["fingertips"], s["median_us"], strict=True)
        )
        print(
            f"\n# alex, median tick by number of fingertip agents: {pairs}; slope "
            f"{s['us_per_fingertip']:.1f} us per fingertip (of the minima "
            f"{s['min_us_per_fingertip']:.1f}, of the sum of the stages' medians "
            f"{s['stage_sum_us_per_fingertip']:.1f})"
        )
        per_stage = ", ".join(
            f"{k} {v:.1f}" for k, v in s["stage_us_per_fingertip"].items() if k != "tick"
        )
        print(f"#   slope per stage [us per fingertip]: {per_stage}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
