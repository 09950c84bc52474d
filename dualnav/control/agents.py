r"""The robot's agents and their laws, built from a scenario and a robot description (§D).

A dual-arm robot has two kinds of agents (EQUATIONS.md §D.1): each hand is a planar
unicycle driven by the §A law (or §C, the dynamic one), each fingertip a holonomic agent
in its hand's frame driven by law (12) in a planar sector (§B) or by its 3-D form in a cone
(§D.4). The functions here check the scenario's names against the robot, build the laws
with the goals and formations the scenario gives, and the fingertips' allowed sets as
kinematic constraints for the QP. :class:`~dualnav.control.controller.Controller` calls
them once, at set-up; the tick only evaluates what they built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dualnav.control.planar_checks import final_goals, warn_follower_goal_in_obstacles
from dualnav.control.robot_scenario import RobotScenario
from dualnav.errors import ConstraintViolation, ScenarioError
from dualnav.kinematics import FingertipCone, FingertipSector
from dualnav.navigation import (
    ConeSector,
    DynamicNavigation,
    FingerNavigation,
    FingerNavigation3D,
    NonholonomicNavigation,
    Sector,
)
from dualnav.navigation.formation import Formation

#: Goal radius [m] of a hand the scenario does not drive, under the dynamic law (§C).
IDLE_HAND_RADIUS = 0.05


@dataclass(frozen=True)
class FingerAgent:
    """One fingertip agent: its hand, finger name, frame and allowed set."""

    hand: str
    name: str
    tip_frame: str
    sector: Sector | ConeSector
    goal: np.ndarray
    commanded: bool  # whether the scenario gave it a goal (else it holds its start)

    @property
    def label(self) -> str:
        """``hand.finger``: the agent's name in outputs."""
        return f"{self.hand}.{self.name}"


def law_params(law: str | None, table: dict[str, Any]) -> Any:
    """The parameter dataclass of ``law`` (``None``: the nonholonomic one) from its table."""
    from dualnav.control.planar_scenario import _make_params

    return _make_params(law or "nonholonomic", table)


def check_hand_names(robot_name: str, hand_names: list[str], scenario: RobotScenario) -> None:
    """Every hand the scenario's ``[arms]`` names exists; else ScenarioError listing them."""
    for name in scenario.hands:
        if name not in hand_names:
            raise ScenarioError(
                f"arms.{name}: robot {robot_name} has no hand {name!r}; "
                "its hands are: " + ", ".join(hand_names)
            )


def build_hand_navigation(
    scenario: RobotScenario, hand_names: list[str], start_states: np.ndarray
) -> tuple[str, Any]:
    """``(law, navigation)`` of the hands: §C's :class:`DynamicNavigation` or §A's.

    A hand the scenario does not name keeps its start pose ``start_states[i]`` as its goal;
    a follower gets a :class:`~dualnav.navigation.formation.Formation` on its leader.
    """
    params = law_params(scenario.hand_law, scenario.hand_params)
    if scenario.hand_law == "dynamic":
        goals = np.array(
            [
                scenario.hands[n].goal if n in scenario.hands else start_states[i]
                for i, n in enumerate(hand_names)
            ],
            dtype=float,
        )
        radii = np.array(
            [
                scenario.hands[n].radius if n in scenario.hands else IDLE_HAND_RADIUS
                for n in hand_names
            ]
        )
        return "dynamic", DynamicNavigation(params, goals, radii, names=hand_names)
    index = {n: i for i, n in enumerate(hand_names)}
    goals_list: list[Any] = []
    formations: list[Any] = []
    for i, name in enumerate(hand_names):
        spec = scenario.hands.get(name)
        if spec is not None and spec.follow is not None:
            goals_list.append(None)
            formations.append(
                Formation(
                    index[spec.follow.agent],
                    np.array(spec.follow.matrix, float),
                    np.array(spec.follow.offset, float),
                )
            )
        else:
            goal = spec.goal if spec is not None else start_states[i]
            goals_list.append(np.array(goal, dtype=float))
            formations.append(None)
    navigation = NonholonomicNavigation(
        params, goals_list, formations, scenario.obstacles, names=hand_names
    )
    follows = [spec.follow if (spec := scenario.hands.get(n)) else None for n in hand_names]
    if scenario.obstacles and any(follows):
        # the planar scenarios' rule: a follower's goal in an obstacle is warned
        for name, follow, goal in zip(
            hand_names, follows, final_goals(hand_names, goals_list, follows), strict=True
        ):
            if follow is not None and goal is not None:
                warn_follower_goal_in_obstacles(
                    f"arms.{name}", goal, scenario.obstacles, stacklevel=4
                )
    return "nonholonomic", navigation


def check_finger_names(robot_name: str, hands: list[Any], scenario: RobotScenario) -> None:
    """Every hand and finger the scenario's ``[fingers]`` names exists; else ScenarioError."""
    hand_names = [h.name for h in hands]
    for hand_name, fingers in scenario.fingers.items():
        hand = next((h for h in hands if h.name == hand_name), None)
        if hand is None:
            raise ScenarioError(
                f"fingers.{hand_name}: robot {robot_name} has no hand "
                f"{hand_name!r}; its hands are: " + ", ".join(hand_names)
            )
        names = [f.name for f in hand.fingers]
        for finger_name in fingers:
            if finger_name not in names:
                raise ScenarioError(
                    f"fingers.{hand_name}.{finger_name}: hand {hand_name!r} "
                    "has no such finger; its fingers are: " + ", ".join(names)
                )


def build_finger_agents(
    hands: list[Any], scenario: RobotScenario, finger_params: Any
) -> tuple[list[FingerAgent], list[FingertipSector | FingertipCone]]:
    """Every fingertip of every hand, in order, with its allowed set as a QP constraint.

    A finger's sector is the scenario's if it gives one, else the robot description's;
    3-D hands get cones about the finger's direction (§D.4), planar hands sectors in the
    finger plane (§B). Returns the agents and the matching
    :class:`~dualnav.kinematics.FingertipSector` / :class:`~dualnav.kinematics.FingertipCone`.
    """
    agents: list[FingerAgent] = []
    tips: list[FingertipSector | FingertipCone] = []
    for hand in hands:
        three_d = hand.finger_model == "3d"
        specs = scenario.fingers.get(hand.name, {})
        for finger in hand.fingers:
            spec = specs.get(finger.name)
            s = spec.sector if spec is not None and spec.sector is not None else finger.sector
            sector: Sector | ConeSector
            if three_d:
                direction = finger.direction
                if direction is None:
                    c = math.radians(s.center_deg)
                    direction = (
                        math.cos(c) * hand.finger_plane_x + math.sin(c) * hand.finger_plane_y
                    )
                sector = ConeSector(
                    np.asarray(direction, float), math.radians(s.half_angle_deg), s.d_min, s.d_max
                )
                tips.append(
                    FingertipCone(
                        hand.frame,
                        finger.tip_frame,
                        sector.direction,
                        sector.half_angle,
                        s.d_min,
                        s.d_max,
                    )
                )
            else:
                sector = Sector.from_degrees(s.center_deg, s.half_angle_deg, s.d_min, s.d_max)
                tips.append(
                    FingertipSector(
                        hand.frame,
                        finger.tip_frame,
                        hand.finger_plane_x,
                        hand.finger_plane_y,
                        sector.center,
                        sector.half_angle,
                        s.d_min,
                        s.d_max,
                        finger_params.angle,
                    )
                )
            goal = None if spec is None else np.asarray(spec.goal, float)
            agents.append(
                FingerAgent(
                    hand.name,
                    finger.name,
                    finger.tip_frame,
                    sector,
                    goal if goal is not None else np.zeros(3 if three_d else 2),
                    spec is not None,
                )
            )
    return agents, tips


def build_finger_laws(
    hands: list[Any],
    agents: list[FingerAgent],
    finger_params: Any,
    positions: np.ndarray,
    unreachable: frozenset[str] | set[str] = frozenset(),
) -> list[tuple[Any, list[int]]]:
    """One law (12) per hand with fingers, and the indices of its agents in ``agents``.

    Fingers without a goal hold their start position ``positions[i]`` (relative to the
    hand, ``(F, 3)``). Each law is evaluated once at the start: a fingertip outside its
    allowed set is a ScenarioError naming it and the violated constraint (and, for the
    labels in ``unreachable``, that no posture of its joints reaches the set).
    """
    laws: list[tuple[Any, list[int]]] = []
    start = 0
    for hand in hands:
        count = len(hand.fingers)
        idx = list(range(start, start + count))
        start += count
        if not idx:
            continue
        three_d = hand.finger_model == "3d"
        dim = 3 if three_d else 2
        goals = []
        for i in idx:
            agent = agents[i]
            if agent.commanded:
                if agent.goal.shape != (dim,):
                    raise ScenarioError(
                        f"fingers.{agent.label}.goal = {agent.goal.tolist()}: expected {dim} "
                        f"numbers ({'3-D' if three_d else 'planar'} fingers of hand "
                        f"{hand.name})"
                    )
                goals.append(agent.goal)
            else:
                goals.append(positions[i, :dim].copy())
        sectors: list[Any] = [agents[i].sector for i in idx]
        names = [agents[i].label for i in idx]
        law_class = FingerNavigation3D if three_d else FingerNavigation
        law = law_class(finger_params, sectors, np.array(goals), names=names)
        laws.append((law, idx))
        local = positions[idx, :dim]
        for j, i in enumerate(idx):
            try:
                law.evaluate(j, local)
            except ConstraintViolation as exc:
                if "spacing" in exc.factor:
                    hint = (
                        "; the fingertips start closer than the spacing of §B.6 (a start "
                        "pre-shaping places each finger in its own set only): set their "
                        "joints apart in [initial] or lower the spacing"
                    )
                elif agents[i].label in unreachable:
                    hint = "; no posture of the finger's joints within their limits reaches the set"
                else:
                    hint = ""
                raise ScenarioError(
                    f"fingers: fingertip {agents[i].label} starts outside its allowed set: "
                    f"{exc}{hint}"
                ) from exc
    return laws
