"""A whole robot scenario: the controller in closed loop, logged (``dualnav run``).

The simulated robot is perfect (the next measured ``q`` is the integrated command), so the
run shows what the controller does, not a plant model. Outputs (SCENARIOS.md §2):
``trajectory.csv`` (t, joint positions by joint name, agent states), ``metrics.json``,
``plot.png`` and, with ``html``, ``animation.html``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.control.controller import Controller, Tick
from dualnav.control.planar_outputs import output_dir, run_label, write_metrics
from dualnav.control.robot_scenario import (
    MAX_TICKS,
    RobotScenario,
    load_robot_scenario,
    robot_reference,
)
from dualnav.control.schema import check_run_arguments, sample_count
from dualnav.errors import InvalidParameter
from dualnav.navigation.core import wrap_angle

ProgressCallback = Callable[[float, float], None]


@dataclass
class RobotRun:
    """The logged ticks of a robot run and how it ended."""

    scenario: RobotScenario
    controller: Controller
    times: np.ndarray
    ticks: list[Tick]
    status: str
    message: str
    wall_time_s: float


def load_robot_for(scenario: RobotScenario) -> Any:
    """The robot a scenario names: bundled name or a description path (relative to the file)."""
    from dualnav.robot_models import load_robot

    return load_robot(robot_reference(scenario.robot, scenario.base_dir))


def simulate_robot(
    scenario: RobotScenario,
    robot: Any = None,
    progress: ProgressCallback | None = None,
    duration: float | None = None,
    on_tick: Callable[[Controller, Tick], None] | None = None,
) -> RobotRun:
    """Run the controller for the scenario's duration; Ctrl-C stops with what was gathered.

    ``on_tick(controller, tick)`` is called after every tick (e.g. a live viewer's
    :meth:`~dualnav.viz.meshcat_viewer.LiveViewer.follow`, which throttles itself).
    """
    if isinstance(scenario, (str, os.PathLike)):  # a scenario file or built-in name
        scenario = load_robot_scenario(os.fspath(scenario))
    if not isinstance(scenario, RobotScenario):
        raise InvalidParameter(
            f"simulate_robot(scenario, robot=None): scenario is a {type(scenario).__name__}, "
            "expected a RobotScenario (from load_robot_scenario); note the order: "
            "Controller(robot, scenario) but simulate_robot(scenario, robot)"
        )
    from dualnav.robot_models import Robot, load_robot

    if robot is None:
        robot = load_robot_for(scenario)
    elif isinstance(robot, (str, os.PathLike)):  # a bundled name or a description file
        robot = load_robot(os.fspath(robot))
    elif not isinstance(robot, Robot):
        raise InvalidParameter(
            f"simulate_robot: robot = {robot!r}: expected None (the scenario's), a Robot "
            "(from load_robot), a bundled robot name or a description file"
        )
    duration = check_run_arguments(
        "simulate_robot",
        duration,
        scenario.duration,
        scenario.dt,
        MAX_TICKS,
        "ticks",
        progress=progress,
        on_tick=on_tick,
    )
    controller = Controller(robot, scenario)
    n_ticks = sample_count(duration, scenario.dt)
    ticks: list[Tick] = []
    q = controller.q0
    status, message = "completed", ""
    start = time.perf_counter()
    last = start
    try:
        for n in range(n_ticks + 1):
            tick = controller.step(q)
            ticks.append(tick)
            q = tick.q_next
            if on_tick is not None:
                on_tick(controller, tick)
            now = time.perf_counter()
            if progress is not None and now - last > 0.5:
                last = now
                progress(n * scenario.dt, duration)
    except KeyboardInterrupt:
        if not ticks:  # nothing to report: the caller sees the interruption itself
            raise
        status, message = "interrupted", "interrupted (Ctrl-C or SIGTERM)"
    times = scenario.dt * np.arange(len(ticks))
    return RobotRun(
        scenario, controller, times, ticks, status, message, time.perf_counter() - start
    )


#: A hand whose path is sideways (normal to its heading) over more than this fraction is
#: reported: the arm does not move it as the unicycle the hand laws assume (§D.1).
SIDEWAYS_FRACTION = 0.1
#: Paths shorter than this [m] are not judged.
SIDEWAYS_MIN_PATH = 1e-3


def sideways_fractions(hand_states: np.ndarray) -> np.ndarray:
    """Each hand's sideways path over its path, from the poses ``(T, H, 3)`` of the ticks.

    Between two ticks the displacement is split along and across the mean heading; a
    unicycle only moves along it. ``NaN`` for a hand whose path is below
    :data:`SIDEWAYS_MIN_PATH`.
    """
    if hand_states.shape[0] < 2:
        return np.full(hand_states.shape[1], np.nan)
    step = np.diff(hand_states[:, :, :2], axis=0)
    theta = hand_states[:, :, 2]
    turn = np.angle(np.exp(1j * np.diff(theta, axis=0)))  # wrapped
    mid = theta[:-1] + 0.5 * turn
    across = np.abs(-step[..., 0] * np.sin(mid) + step[..., 1] * np.cos(mid)).sum(axis=0)
    path = np.linalg.norm(step, axis=2).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(path >= SIDEWAYS_MIN_PATH, across / path, np.nan)


def _sideways_note(names: list[str], hand_states: np.ndarray) -> str:
    """The message for the hands that moved sideways (:data:`SIDEWAYS_FRACTION`), or ``""``."""
    if not hand_states.size:
        return ""
    fractions = sideways_fractions(hand_states)
    moved = [
        f"{name} ({fraction:.0%})"
        for name, fraction in zip(names, fractions.tolist(), strict=True)
        if fraction > SIDEWAYS_FRACTION
    ]
    if not moved:
        return ""
    return (
        f"hand {', '.join(moved)} moved sideways (normal to its heading) over that share of "
        "its path: the arm does not move it as a unicycle (it turns the hand only by moving "
        "it, e.g. with no joint about the work plane's normal near the hand), so the hand "
        "law's assumptions (§D.1) do not hold there"
    )


def trajectory_columns(run: RobotRun) -> list[str]:
    """``t``, joint positions by joint name, then hands and fingertips by agent name."""
    ctrl = run.controller
    model = ctrl.robot.model
    columns = ["t"]
    for j in range(1, model.njoints):
        joint = model.joints[j]
        name = model.names[j]
        columns += [name] if joint.nq == 1 else [f"{name}[{k}]" for k in range(joint.nq)]
    for name in ctrl.hand_names:
        columns += [f"{name}.x", f"{name}.y", f"{name}.theta"]
        if ctrl.hand_law == "dynamic":
            columns.append(f"{name}.v")
        columns += [f"{name}.phi", f"{name}.u", f"{name}.omega"]
    three_d = any(h.finger_model == "3d" for h in ctrl.hands)
    axes = ("x", "y", "z") if three_d else ("x", "y")
    for finger in ctrl.fingers:
        columns += [f"{finger.label}.{a}" for a in axes] + [f"{finger.label}.phi"]
        columns += [f"{finger.label}.u{a}" for a in axes]
    return columns


def _row(run: RobotRun, t: float, tick: Tick) -> list[float]:
    ctrl = run.controller
    row = [t, *tick.q.tolist()]
    for i in range(len(ctrl.hand_names)):
        row += tick.hand_states[i].tolist()
        if ctrl.hand_law == "dynamic":
            row.append(float(tick.hand_speeds[i]))
        row += [float(tick.hand_phi[i]), *tick.hand_controls[i].tolist()]
    for i in range(len(ctrl.fingers)):
        row += tick.finger_positions[i].tolist() + [float(tick.finger_phi[i])]
        row += tick.finger_controls[i].tolist()
    return row


def write_trajectory(path: Path, run: RobotRun) -> None:
    """``trajectory.csv`` with full-precision floats."""
    lines = [",".join(trajectory_columns(run))]
    lines += [
        ",".join(map(repr, _row(run, float(t), tick)))
        for t, tick in zip(run.times, run.ticks, strict=False)
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _none_if_inf(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def robot_metrics(run: RobotRun) -> dict[str, Any]:
    """``metrics.json`` of a robot run (SCENARIOS.md §2)."""
    ctrl = run.controller
    model = ctrl.robot.model
    ticks = run.ticks
    # the trajectory.csv rows (the measured q of each tick), so the figure can be re-derived
    qs = np.array([t.q for t in ticks]) if ticks else np.zeros((0, model.nq))
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    bounded = np.isfinite(lower) & np.isfinite(upper) & (upper < 1e10)
    joint_margin = (
        float(np.min(np.minimum(qs[:, bounded] - lower[bounded], upper[bounded] - qs[:, bounded])))
        if qs.size
        else math.nan
    )
    hand_states = np.array([t.hand_states for t in ticks])
    final = ticks[-1]
    agents: dict[str, Any] = {}
    separation = min((t.hand_separation for t in ticks), default=math.inf)
    obstacles = ctrl.scenario.obstacles
    collision = False
    # §C hands are disks (SCENARIOS.md §1: centre distance minus both radii); §A ones points
    radii = getattr(ctrl.hand_nav, "radii", None)
    radii = np.zeros(len(ctrl.hand_names)) if radii is None else np.asarray(radii, float)
    for i, name in enumerate(ctrl.hand_names):
        xy = hand_states[:, i, :2]
        goal = final.hand_goals[i]
        others = [
            float(np.min(np.linalg.norm(xy - hand_states[:, j, :2], axis=1))) - radii[i] - radii[j]
            for j in range(len(ctrl.hand_names))
            if j != i
        ]
        collision = collision or any(d <= 0 for d in others)
        clearance = (
            min(float(np.min(np.linalg.norm(xy - o.center, axis=1))) - o.radius for o in obstacles)
            if obstacles
            else math.inf
        )
        collision = collision or clearance <= 0
        agents[name] = {
            "final_position_error": float(np.linalg.norm(final.hand_states[i, :2] - goal[:2])),
            "final_heading_error": wrap_angle(float(final.hand_states[i, 2] - goal[2])),
            "min_distance_to_agents": _none_if_inf(min(others, default=math.inf)),
            "min_obstacle_clearance": _none_if_inf(clearance),
            "min_margin": None,
            "path_length": float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))),
        }
    margins_all = np.array([t.finger_margins for t in ticks]).reshape(len(ticks), -1, 3)
    finger_min: dict[str, float | None] = {"d_max": None, "d_min": None, "angle": None}
    for i, finger in enumerate(ctrl.fingers):
        pos = np.array([t.finger_positions[i] for t in ticks])
        m = margins_all[:, i, :].min(axis=0)
        law, idx = next((law, idx) for law, idx in ctrl.finger_laws if i in idx)
        goal = law.goals[idx.index(i)]
        others = [
            np.min(np.linalg.norm(pos - np.array([t.finger_positions[j] for t in ticks]), axis=1))
            for j in idx
            if j != i
        ]
        agents[finger.label] = {
            "final_position_error": float(np.linalg.norm(final.finger_positions[i] - goal)),
            "final_heading_error": None,
            "min_distance_to_agents": _none_if_inf(min(others, default=math.inf)),
            "min_obstacle_clearance": None,
            "min_margin": {"d_max": float(m[0]), "d_min": float(m[1]), "angle": float(m[2])},
            "path_length": float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))),
        }
    if ctrl.fingers:
        overall = margins_all.reshape(-1, 3).min(axis=0)
        finger_min = {
            "d_max": float(overall[0]),
            "d_min": float(overall[1]),
            "angle": float(overall[2]),
        }
    elapsed = np.array([t.elapsed_s for t in ticks]) * 1e6
    failures = sum(t.status != "optimal" for t in ticks)
    violation = any(v is not None and v < 0 for v in finger_min.values()) or joint_margin < -1e-9
    # A law that cannot be evaluated (a factor of its navigation function <= 0) held its
    # agent: a hand in an obstacle or another hand is a collision, a fingertip outside its
    # allowed set (a factor the QP rows could not keep after a tracking error) a violation.
    held = [k for k, t in enumerate(ticks) if t.held]
    message = run.message
    if held:
        labels = {label for k in held for label in ticks[k].held}
        collision = collision or bool(labels & set(ctrl.hand_names))
        violation = violation or bool(labels - set(ctrl.hand_names))
        k = held[0]
        note = (
            f"a law could not be evaluated at {len(held)} ticks (its agent held), first at "
            f"t = {run.times[k]:.6g} s: {ticks[k].reason}"
        )
        message = f"{message}; {note}" if message else note
    note = _sideways_note(ctrl.hand_names, hand_states)
    if note:
        message = f"{message}; {note}" if message else note
    zero = [k for k, t in enumerate(ticks) if t.status == "zero"]
    if zero:
        k = zero[0]
        note = (
            f"the QP had no solution at {len(zero)} of {len(ticks)} ticks (the robot held "
            f"still), first at t = {run.times[k]:.6g} s: {ticks[k].reason}"
        )
        message = f"{message}; {note}" if message else note
    return {
        "scenario": ctrl.scenario.name,
        "robot": ctrl.robot.name,
        "law": ctrl.hand_law,
        "solver": ctrl.scenario.solver,
        "duration": ctrl.scenario.duration,
        "simulated_time": float(run.times[-1]) if len(run.times) else 0.0,
        "wall_time_s": round(run.wall_time_s, 3),
        "status": run.status,
        "complete": run.status == "completed",
        "message": message,
        "collision": bool(collision),
        "constraint_violation": bool(violation),
        "ticks": len(ticks),
        "qp_failures": int(failures),
        "qp_relaxed": int(sum(t.status == "relaxed" for t in ticks)),
        "qp_zero": int(sum(t.status == "zero" for t in ticks)),
        "min_joint_limit_margin": joint_margin,
        "min_finger_margin": finger_min,
        "min_hand_separation": _none_if_inf(separation),
        "tick_time_us": {
            "median": float(np.median(elapsed)) if elapsed.size else None,
            "p99": float(np.percentile(elapsed, 99)) if elapsed.size else None,
        },
        "agents": agents,
    }


def run_robot_scenario(
    source: str,
    text: str,
    out_dir: Path | None = None,
    html: bool = False,
    viewer: bool = False,
    progress: ProgressCallback | None = None,
    plot: bool = True,
    timing: bool = True,
) -> tuple[dict[str, Any], Path]:
    """Load, run and write a robot scenario's outputs; returns the metrics and the folder.

    ``timing=False`` writes the wall-clock fields (``wall_time_s``, ``tick_time_us``) as
    null, so that two runs of the same file give byte-identical outputs.
    """
    scenario = load_robot_scenario(source, text)
    robot = load_robot_for(scenario)
    live = None
    with output_dir(out_dir, run_label(str(source), scenario.name)) as out:
        if viewer:
            from dualnav.viz.meshcat_viewer import LiveViewer

            live = LiveViewer(robot)
            print(f"meshcat viewer: {live.url}")
        run = simulate_robot(
            scenario, robot, progress=progress, on_tick=live.follow if live is not None else None
        )
    metrics = robot_metrics(run)
    if not timing:
        metrics["wall_time_s"] = None
        metrics["tick_time_us"] = {"median": None, "p99": None}
    write_trajectory(out / "trajectory.csv", run)
    write_metrics(out / "metrics.json", metrics)
    if plot:
        from dualnav.viz.robot_plot import plot_robot_run

        plot_robot_run(run, out / "plot.png")
    if html:
        from dualnav.viz.meshcat_viewer import record_animation

        record_animation(run, out / "animation.html")
    if live is not None:  # shown while it ran; now once more at the robot's own pace
        live.draw_scene(run)  # with the hands' paths
        live.play(run)
    return metrics, out
