"""The consistency checks of a planar scenario (SCENARIOS.md §1), after its fields are read.

Names are unique, ``follow`` chains end at an agent with a goal, goals lie outside the
obstacles and inside the workspace (refused) or can all be reached (warned), and every
agent's law can be evaluated at its start (EQUATIONS.md §0: no factor ``<= 0``).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from dualnav.control.flat_start import warn_flat_fingers
from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter, ScenarioError

if TYPE_CHECKING:  # the scenario module calls these checks
    from dualnav.control.planar_scenario import PlanarAgent, PlanarScenario

__all__ = ["check_follow", "check_goals", "check_names", "check_start", "final_goals"]


def check_names(agents: tuple[PlanarAgent, ...]) -> None:
    """Agent names are unique."""
    seen: set[str] = set()
    for i, agent in enumerate(agents):
        if agent.name in seen:
            raise ScenarioError(f"agents[{i}].name = {agent.name!r}: duplicate agent name")
        seen.add(agent.name)


def check_follow(agents: tuple[PlanarAgent, ...]) -> None:
    """Each ``follow`` names another agent, and no chain of followers is a cycle."""
    names = [a.name for a in agents]
    leader_of = {}
    for i, agent in enumerate(agents):
        if agent.follow is None:
            continue
        target = agent.follow.agent
        if target == agent.name:
            raise ScenarioError(
                f"agents[{i}].follow.agent = {target!r}: an agent cannot follow itself"
            )
        if target not in names:
            raise ScenarioError(
                f"agents[{i}].follow.agent = {target!r}: no such agent; expected one of "
                + ", ".join(repr(n) for n in names if n != agent.name)
            )
        leader_of[agent.name] = target
    for start in leader_of:
        chain = [start]
        while chain[-1] in leader_of:
            nxt = leader_of[chain[-1]]
            if nxt in chain:
                raise ScenarioError(
                    "follow: the agents "
                    + " -> ".join(chain + [nxt])
                    + " follow each other in a cycle; expected at least one agent with a goal"
                )
            chain.append(nxt)


def final_goals(scenario: PlanarScenario) -> list[np.ndarray | None]:
    """Each agent's goal once its leaders stand at theirs (a follower's ``M g + o``, §A.3).

    ``None`` for agents without a goal (fingers without one).
    """
    by_name = {a.name: a for a in scenario.agents}
    out: dict[str, np.ndarray | None] = {}

    def goal_of(agent: PlanarAgent) -> np.ndarray | None:
        if agent.name not in out:
            if agent.follow is None:
                out[agent.name] = None if agent.goal is None else np.array(agent.goal, float)
            else:  # the chains have no cycle (_check_follow)
                leader = goal_of(by_name[agent.follow.agent])
                out[agent.name] = (
                    None
                    if leader is None
                    else np.array(agent.follow.matrix) @ leader + np.array(agent.follow.offset)
                )
        return out[agent.name]

    return [goal_of(a) for a in scenario.agents]


def check_goals(scenario: PlanarScenario) -> None:
    """Goals can be reached: outside the obstacles and inside the §C workspace.

    A goal inside an obstacle or outside the workspace is refused; a follower's final goal
    inside an obstacle, and goals that overlap, are warned.
    """
    goals = final_goals(scenario)
    for i, agent in enumerate(scenario.agents):
        goal = goals[i]
        if goal is None:
            continue
        goal_xy = goal[:2]
        for j, obstacle in enumerate(scenario.obstacles):
            # A goal on the boundary is the papers' own case (§A.8); strictly inside is not.
            if obstacle.clearance(goal_xy) < -1e-12:
                where = (
                    f"agents[{i}].goal = {list(agent.goal or ())!r} ({agent.name}) lies"
                    if agent.follow is None
                    else f"agents[{i}] ({agent.name}): its goal once its leader is at its own, "
                    f"{np.round(goal, 6).tolist()}, lies"
                )
                message = (
                    f"{where} inside obstacles[{j}] (center {obstacle.center.tolist()}, radius "
                    f"{obstacle.radius:g}) by {-obstacle.clearance(goal_xy):.3g} m"
                )
                if agent.follow is None:
                    raise ScenarioError(message)
                # a follower's goal moves with its leader: legal, but it never gets there
                warnings.warn(f"{message}: it cannot reach it", DualnavWarning, stacklevel=4)
        if scenario.law == "dynamic":
            radius_w = scenario.law_params().workspace_radius
            if float(np.linalg.norm(goal_xy)) >= radius_w:
                raise ScenarioError(
                    f"agents[{i}].goal = {list(agent.goal or ())!r} ({agent.name}) lies outside "
                    f"the workspace of radius {radius_w:g} m"
                )
    if scenario.law == "fingers":
        return  # fingers keep no distance to one another unless a spacing says so (§B.6)
    agents = scenario.agents
    for i in range(len(agents)):
        for j in range(i + 1, len(agents)):
            gi, gj = goals[i], goals[j]
            if gi is None or gj is None:
                continue
            distance = float(np.linalg.norm(gi[:2] - gj[:2]))
            reach = agents[i].radius + agents[j].radius
            if distance <= reach:
                following = agents[i].follow is not None or agents[j].follow is not None
                warnings.warn(
                    f"the goals of agents {agents[i].name!r} and {agents[j].name!r}"
                    + (" (once the leaders are at theirs)" if following else "")
                    + f" are {distance:.3g} m apart, not more than the sum of their radii "
                    f"{reach:g} m: they cannot both reach them",
                    DualnavWarning,
                    stacklevel=4,
                )


def check_start(scenario: PlanarScenario) -> None:
    """Evaluate every agent's law at the start: a violated factor is a bad file."""
    try:
        law = scenario.build_law()
    except InvalidParameter as exc:
        raise ScenarioError(str(exc)) from exc
    states = scenario.start_states()
    positions = states[:, :2]
    for i, agent in enumerate(scenario.agents):
        try:
            if scenario.law == "nonholonomic":
                law.evaluate(i, states)
            else:
                law.evaluate(i, positions)
        except ConstraintViolation as exc:
            raise ScenarioError(
                f"agents[{i}].start = {list(agent.start)!r} ({agent.name}) is outside the allowed "
                f"set: {exc}"
            ) from exc
    if scenario.law == "fingers":
        names = [agent.name for agent in scenario.agents]
        warn_flat_fingers(law, positions.tolist(), names, scenario.duration, stacklevel=4)
