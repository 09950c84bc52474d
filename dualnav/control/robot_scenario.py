"""Robot scenario files (SCENARIOS.md §2): the laws driving a URDF robot through the QP.

.. code-block:: toml

    name = "enclose"
    robot = "dualnav-bimanual"   # bundled name, example-robot-data robot with a description,
                                 # or a path to a robot description TOML (relative to this file)
    duration = 8.0               # [s]
    dt = 0.002                   # control period [s]
    solver = "daqp"              # any installed qpsolvers backend (default: see README)

    [arms]                       # optional: without it the hands hold their pose
    law = "nonholonomic"         # EQUATIONS.md §A, or "dynamic" (§C)
    params = { k = 80.0, Kc = 0.1 }          # the planar law's [params] keys
    max_speed = 0.5              # [m/s] saturation of each hand's u (the sign is kept)
    max_turn_rate = 2.0          # [rad/s] saturation of each hand's omega
    left = { goal = [0.1, 0.0, -3.141592653589793] }   # work-plane [x, y, theta]
    right.follow.agent = "left"
    right.follow.matrix = [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
    right.follow.offset = [0, 0, -3.141592653589793]
    # dynamic: left = { goal = [x, y, theta], radius = 0.05 }

    [fingers]                    # optional: fingers not named hold their position
    params = { k = 2.0, K = 1.0 }            # k K angle spacing
    max_speed = 0.2              # [m/s] saturation of each fingertip velocity
    left.index = { goal = [0.06, 0.01] }     # hand frame, finger plane [m] (3-D hands: [x, y, z])
    left.thumb.goal = [0.06, -0.05]
    left.thumb.sector = { center_deg = -40.0, half_angle_deg = 15.0, d_min = 0.056, d_max = 0.076 }

    [[obstacles]]                # circles in the work plane, in the hands' G (§A.5)
    center = [0.0, 0.0]
    radius = 0.05

    [work_plane]                 # optional: overrides the robot's default (world frame)
    origin = [0.55, 0.0, 1.0]
    x_axis = [0.0, 1.0, 0.0]
    y_axis = [-1.0, 0.0, 0.0]

    [initial]                    # optional: start configuration = neutral + these joints
    joints = { left_elbow = -1.4 }

    [qp]                         # optional QP settings (defaults in RobotScenario.qp)
    posture_weight = 1e-6
    damping = 1e-6
    barrier_alpha = 0.5
    hand_separation = 0.0        # d_sep [m]; 0: off
    plane_gain = 10.0            # [1/s] gain holding height and tilt

A sector in a scenario overrides the description's default sector of that finger.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.control.planar_scenario import (
    Follow,
    SectorSpec,
    _parse_follow,
    _parse_obstacle,
    _parse_params,
    _parse_sector,
)
from dualnav.control.schema import Table, describe, parse_toml, read_text_file
from dualnav.errors import (
    MAX_START_JOINT,
    InvalidParameter,
    ScenarioError,
    format_names,
    suggest,
)
from dualnav.navigation.obstacles import CircleObstacle

HAND_LAWS = ("nonholonomic", "dynamic")
#: The keys of ``[arms]`` that are not hand names.
ARMS_KEYS = ("law", "params", "max_speed", "max_turn_rate")
#: Most control ticks of a robot run (``duration / dt``).
MAX_TICKS = 1e7
QP_DEFAULTS: dict[str, float] = {
    "posture_weight": 1e-6,
    "damping": 1e-6,
    "barrier_alpha": 0.5,
    "hand_separation": 0.0,
    "plane_gain": 10.0,
    "finger_weight": 1.0,
    "hand_weight": 1.0,
}
DEFAULT_SOLVER = "daqp"


@dataclass(frozen=True)
class HandGoal:
    """A hand's goal: a work-plane pose ``(x, y, theta)`` or a formation to follow."""

    goal: tuple[float, float, float] | None = None
    follow: Follow | None = None
    radius: float = 0.05


@dataclass(frozen=True)
class FingerGoal:
    """A fingertip's goal in its hand frame, and an optional sector overriding the default."""

    goal: tuple[float, ...]
    sector: SectorSpec | None = None


@dataclass(frozen=True)
class RobotScenario:
    """A validated robot scenario (SCENARIOS.md §2); robot names are checked when built."""

    name: str
    robot: str
    duration: float
    dt: float
    solver: str
    hand_law: str | None
    hand_params: dict[str, Any]
    hands: dict[str, HandGoal]
    finger_params: dict[str, Any]
    fingers: dict[str, dict[str, FingerGoal]]
    hand_max_speed: float = 0.5
    hand_max_turn_rate: float = 2.0
    finger_max_speed: float = 0.2
    obstacles: tuple[CircleObstacle, ...] = ()
    work_plane: dict[str, list[float]] | None = None
    initial_joints: dict[str, float] = field(default_factory=dict)
    qp: dict[str, float] = field(default_factory=lambda: dict(QP_DEFAULTS))
    source: str = ""
    base_dir: Path = Path(".")


def robot_reference(robot: str, base: Path) -> str:
    """A bundled robot's name as it is; a description path, relative to ``base``, absolute.

    Raises:
        ScenarioError: neither a bundled name nor an existing file (the message says where
            it looked).
    """
    from dualnav.robot_models import list_robots

    if robot in list_robots():
        return robot
    path = Path(robot).expanduser()
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        bundled = list_robots()
        raise ScenarioError(
            f"robot = {robot!r}{suggest(robot, bundled, count=1)}: not a bundled robot "
            f"({', '.join(bundled)}) and no description file at {path.resolve()}"
        )
    return str(path.resolve())


def load_robot_scenario(source: str | Path, text: str | None = None) -> RobotScenario:
    """Read and validate a robot scenario: a file, a built-in name, or ``text`` if given.

    A ``robot`` that is a path is taken relative to the scenario file (``source``, when it
    is one; else the working folder) and stored absolute; one that is neither a bundled
    name nor an existing file is a ScenarioError here, not later when the robot loads.
    """
    if not isinstance(source, (str, os.PathLike)) or not isinstance(text, (str, type(None))):
        raise InvalidParameter(
            f"load_robot_scenario(source, text=None): source = {describe(source, toml=False)}, "
            f"text of type {type(text).__name__}: expected a file path or built-in name, and "
            "None or the TOML text as a str"
        )
    base = Path(source).parent if Path(source).is_file() else Path(".")
    if text is None and not Path(source).is_file():
        from dualnav.control.builtin import builtin_names, builtin_text

        if str(source) in builtin_names("robot"):
            text = builtin_text("robot", str(source))
    if text is None:
        path = Path(source)
        text = read_text_file(path)
        base = path.parent
    root = Table(parse_toml(text, str(source)), "")
    name = root.string("name", "robot-scenario")
    robot = robot_reference(root.string("robot", "dualnav-bimanual"), base)
    duration = root.number("duration", exclusive_minimum=0.0, unit="s")
    dt = root.number("dt", exclusive_minimum=0.0, unit="s")
    if dt > duration:
        raise ScenarioError(f"dt = {dt!r}: expected a value <= duration = {duration!r} [s]")
    if duration / dt > MAX_TICKS:
        raise ScenarioError(
            f"dt = {dt!r}: duration / dt = {duration / dt:.3g} ticks; at most {MAX_TICKS:g}"
        )
    solver = root.string("solver", DEFAULT_SOLVER)
    _check_solver(solver)
    arms = root.table("arms", {})
    max_speed = arms.number("max_speed", 0.5, exclusive_minimum=0.0, unit="m/s")
    max_turn = arms.number("max_turn_rate", 2.0, exclusive_minimum=0.0, unit="rad/s")
    hand_law, hand_params, hands = _parse_arms(arms)
    fingers_table = root.table("fingers", {})
    finger_speed = fingers_table.number("max_speed", 0.2, exclusive_minimum=0.0, unit="m/s")
    finger_params, fingers = _parse_fingers(fingers_table)
    obstacles = tuple(_parse_obstacle(t) for t in root.array_of_tables("obstacles"))
    if obstacles and hand_law == "dynamic":
        raise ScenarioError(
            "obstacles: circular obstacles are supported by the 'nonholonomic' "
            "hand law only, not by 'dynamic'"
        )
    _check_goals_outside_obstacles(hands, obstacles)
    work_plane = None
    if root.has("work_plane"):
        table = root.table("work_plane")
        work_plane = {k: table.vector(k, 3) for k in ("origin", "x_axis", "y_axis") if table.has(k)}
        table.finish(("origin", "x_axis", "y_axis"))
        _check_plane_axes(work_plane)
    initial: dict[str, float] = {}
    if root.has("initial"):
        table = root.table("initial")
        joints = table.table("joints", {})
        initial = {
            k: joints.number(k, minimum=-MAX_START_JOINT, maximum=MAX_START_JOINT, unit="rad or m")
            for k in joints.data
        }
        table.finish(("joints",))
    qp = dict(QP_DEFAULTS)
    if root.has("qp"):
        table = root.table("qp")
        for key in table.data:
            if key not in QP_DEFAULTS:
                raise ScenarioError(
                    f"qp.{key} = {describe(table.data[key])}: unknown key"
                    f"{suggest(key, sorted(QP_DEFAULTS))}; expected one of "
                    + ", ".join(sorted(QP_DEFAULTS))
                )
            if key == "barrier_alpha":
                qp[key] = table.number(key, exclusive_minimum=0.0, maximum=1.0)
            elif key in ("hand_separation", "posture_weight", "damping"):
                qp[key] = table.number(key, minimum=0.0)
            else:
                qp[key] = table.number(key, exclusive_minimum=0.0)
    root.finish(
        (
            "name",
            "robot",
            "duration",
            "dt",
            "solver",
            "arms",
            "fingers",
            "obstacles",
            "work_plane",
            "initial",
            "qp",
        )
    )
    return RobotScenario(
        name=name,
        robot=robot,
        duration=duration,
        dt=dt,
        solver=solver,
        hand_law=hand_law,
        hand_params=hand_params,
        hands=hands,
        hand_max_speed=max_speed,
        hand_max_turn_rate=max_turn,
        finger_max_speed=finger_speed,
        finger_params=finger_params,
        fingers=fingers,
        obstacles=obstacles,
        work_plane=work_plane,
        initial_joints=initial,
        qp=qp,
        source=text,
        base_dir=base,
    )


def _check_goals_outside_obstacles(
    hands: dict[str, HandGoal], obstacles: tuple[CircleObstacle, ...]
) -> None:
    """A static hand goal strictly inside an obstacle can never be reached (as for §1 files)."""
    for name, hand in hands.items():
        if hand.goal is None:
            continue
        xy = np.array(hand.goal[:2])
        for j, obstacle in enumerate(obstacles):
            depth = -obstacle.clearance(xy)
            if depth > 1e-12:  # on the boundary is the papers' own case (§A.8)
                raise ScenarioError(
                    f"arms.{name}.goal = {list(hand.goal)!r} lies inside obstacles[{j}] (center "
                    f"{obstacle.center.tolist()}, radius {obstacle.radius:g}) by {depth:.3g} m: "
                    "expected a goal outside every obstacle"
                )


def _check_plane_axes(work_plane: dict[str, list[float]]) -> None:
    """The given work-plane axes are non-zero and, if both are given, orthogonal (§D.1)."""
    units = {}
    for key in ("x_axis", "y_axis"):
        if key in work_plane:
            axis = np.array(work_plane[key])
            norm = float(np.linalg.norm(axis))
            if norm < 1e-9:
                raise ScenarioError(
                    f"work_plane.{key} = {work_plane[key]!r}: expected a non-zero vector"
                )
            units[key] = axis / norm
    if len(units) == 2:
        dot = float(units["x_axis"] @ units["y_axis"])
        if abs(dot) > 1e-6:
            raise ScenarioError(
                f"work_plane.y_axis = {work_plane['y_axis']!r}: expected an axis "
                f"orthogonal to x_axis = {work_plane['x_axis']!r} (the dot product "
                f"of the unit vectors is {dot:.3g})"
            )


def _check_solver(solver: str) -> None:
    import qpsolvers

    installed = list(qpsolvers.available_solvers)
    if solver not in installed:
        raise ScenarioError(
            f"solver = {solver!r}: not an installed QP solver; installed: " + ", ".join(installed)
        )


def _parse_arms(table: Table) -> tuple[str | None, dict[str, Any], dict[str, HandGoal]]:
    if not table.data:
        return None, {}, {}
    law = table.string("law", "nonholonomic", choices=HAND_LAWS)
    params, _ = _parse_params(law, table.table("params", {}))
    hands: dict[str, HandGoal] = {}
    for key in table.data:
        if key in ARMS_KEYS:
            continue
        if not isinstance(table.data[key], Mapping):
            value = describe(table.data[key])
            hint = suggest(key, ARMS_KEYS, count=1)
            if hint:  # a typo of a key, not a hand's table
                raise ScenarioError(
                    f"arms.{key} = {value}: unknown key{hint}; expected "
                    f"one of {', '.join(ARMS_KEYS)}, or a hand's name with a table"
                )
            raise ScenarioError(
                f"arms.{key} = {value}: expected a table for hand {key!r} "
                "({ goal = [x, y, theta] } or { follow = ... }), or one of the keys "
                f"{', '.join(ARMS_KEYS)}"
            )
        hand = table.table(key)
        if law == "nonholonomic":
            hand.finish(("goal", "follow"))
            if hand.has("goal") == hand.has("follow"):
                raise ScenarioError(f"{hand.path}: expected exactly one of 'goal' or 'follow'")
            if hand.has("goal"):
                x, y, th = hand.vector("goal", 3)
                hands[key] = HandGoal(goal=(x, y, th))
            else:
                hands[key] = HandGoal(follow=_parse_follow(hand.table("follow")))
        else:
            hand.finish(("goal", "radius"))
            x, y, th = hand.vector("goal", 3)
            radius = hand.number("radius", 0.05, exclusive_minimum=0.0, unit="m")
            hands[key] = HandGoal(goal=(x, y, th), radius=radius)
    for key, hand_goal in hands.items():
        if hand_goal.follow is not None:
            target = hand_goal.follow.agent
            if target == key:
                raise ScenarioError(
                    f"arms.{key}.follow.agent = {target!r}: a hand cannot follow itself"
                )
            if target not in hands:
                raise ScenarioError(
                    f"arms.{key}.follow.agent = {target!r}: no such hand in [arms]; "
                    "expected one of " + ", ".join(repr(h) for h in hands if h != key)
                )
    if hands and all(h.follow is not None for h in hands.values()):
        raise ScenarioError("arms: every hand follows another; expected at least one with a goal")
    return law, params, hands


def _parse_fingers(table: Table) -> tuple[dict[str, Any], dict[str, dict[str, FingerGoal]]]:
    if not table.data:
        return {}, {}
    params, _ = _parse_params("fingers", table.table("params", {}))
    fingers: dict[str, dict[str, FingerGoal]] = {}
    for hand_name in table.data:
        if hand_name in ("params", "max_speed"):
            continue
        hand = table.table(hand_name)
        fingers[hand_name] = {}
        for finger_name in hand.data:
            finger = hand.table(finger_name)
            finger.finish(("goal", "sector"))
            goal_raw = finger.raw("goal")
            if isinstance(goal_raw, list) and len(goal_raw) not in (2, 3):
                # the robot, and so the finger model, is not known here
                raise ScenarioError(
                    f"{finger.key_path('goal')} = {describe(goal_raw)}: expected 2 numbers "
                    f"(a planar finger) or 3 (a 3-D finger) [m], got {len(goal_raw)}"
                )
            length = len(goal_raw) if isinstance(goal_raw, list) else 2
            goal = tuple(finger.vector("goal", length, unit="m"))
            sector = _parse_sector(finger.table("sector")) if finger.has("sector") else None
            fingers[hand_name][finger_name] = FingerGoal(goal, sector)
    return params, fingers


def initial_configuration(robot: Any, scenario: RobotScenario) -> np.ndarray:
    """The start configuration: the robot's neutral one with ``[initial] joints`` applied."""
    q = np.array(robot.q_neutral, dtype=float)
    model = robot.model
    for name, value in scenario.initial_joints.items():
        if not model.existJointName(name):
            names = list(model.names)[1:]
            raise ScenarioError(
                f"initial.joints.{name}: no such joint{suggest(name, names)}; joints: "
                + format_names(names)
            )
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1:
            raise ScenarioError(f"initial.joints.{name}: only 1-DoF joints can be set")
        lo = model.lowerPositionLimit[joint.idx_q]
        hi = model.upperPositionLimit[joint.idx_q]
        if not lo <= value <= hi:
            raise ScenarioError(
                f"initial.joints.{name} = {value!r}: outside the joint limits [{lo:.6g}, {hi:.6g}]"
            )
        q[joint.idx_q] = value
    return q
