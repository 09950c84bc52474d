"""The consistency checks of a planar scenario (SCENARIOS.md §1), after its fields are read.

Names are unique, ``follow`` chains end at an agent with a goal, goals lie outside the
obstacles and inside the workspace (refused) or can all be reached (warned), and every
agent's law can be evaluated at its start (EQUATIONS.md §0: no factor ``<= 0``).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from dualnav.control.flat_start import warn_flat_fingers
from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter, ScenarioError

if TYPE_CHECKING:  # the scenario module calls these checks
    from dualnav.control.planar_scenario import Follow, PlanarAgent, PlanarScenario

__all__ = [
    "check_follow",
    "check_goals",
    "check_names",
    "check_start",
    "final_goals",
    "warn_follower_goal_in_obstacles",
]


def check_names(agents: tuple[PlanarAgent, ...]) -> None:
    """Agent names are unique."""
    seen: dict[str, int] = {}
    for i, agent in enumerate(agents):
        if agent.name in seen:
            raise ScenarioError(
                f"agents[{i}].name = {agent.name!r}: duplicate agent name (agents"
                f"[{seen[agent.name]}] has it); expected a name unique in the file"
            )
        seen[agent.name] = i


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


def final_goals(
    names: Sequence[str],
    goals: Sequence[Any],
    follows: Sequence[Follow | None],
) -> list[np.ndarray | None]:
    """Each agent's goal once its leaders stand at theirs (a follower's ``M g + o``, §A.3).

    Args:
        names: the agents' names (``follow.agent`` refers to them).
        goals: each agent's own goal, or ``None`` (followers; fingers without one).
        follows: each agent's formation on its leader, or ``None``; the chains have no cycle
            (:func:`check_follow`).

    Returns:
        One goal per agent, ``None`` where there is none. Planar and robot scenarios alike.
    """
    index = {name: i for i, name in enumerate(names)}
    out: dict[int, np.ndarray | None] = {}

    def goal_of(i: int) -> np.ndarray | None:
        if i not in out:
            follow = follows[i]
            if follow is None:
                out[i] = None if goals[i] is None else np.array(goals[i], float)
            else:
                leader = goal_of(index[follow.agent])
                out[i] = (
                    None
                    if leader is None
                    else np.array(follow.matrix) @ leader + np.array(follow.offset)
                )
        return out[i]

    return [goal_of(i) for i in range(len(names))]


def warn_follower_goal_in_obstacles(
    where: str, goal: np.ndarray, obstacles: Sequence[Any], stacklevel: int
) -> None:
    """Warn if a follower's final goal lies inside an obstacle: legal, but never reached.

    A static goal there is refused instead (its agent could never get there either, and
    nothing moves it).
    """
    for j, obstacle in enumerate(obstacles):
        clearance = obstacle.clearance(goal[:2])
        if clearance < -1e-12:  # a goal on the boundary is the papers' own case (§A.8)
            warnings.warn(
                f"{where}: its goal once its leader is at its own, "
                f"{np.round(goal, 6).tolist()}, lies inside obstacles[{j}] (center "
                f"{obstacle.center.tolist()}, radius {obstacle.radius:g}) by "
                f"{-clearance:.3g} m: it cannot reach it",
                DualnavWarning,
                stacklevel=stacklevel + 1,
            )


def check_goals(scenario: PlanarScenario) -> None:
    """Goals can be reached: outside the obstacles and inside the §C workspace.

    A goal inside an obstacle or outside the workspace is refused; a follower's final goal
    inside an obstacle, and goals that overlap, are warned.
    """
    agents = scenario.agents
    goals = final_goals(
        [a.name for a in agents], [a.goal for a in agents], [a.follow for a in agents]
    )
    for i, agent in enumerate(agents):
        goal = goals[i]
        if goal is None:
            continue
        goal_xy = goal[:2]
        if agent.follow is not None:  # its goal moves with its leader
            warn_follower_goal_in_obstacles(
                f"agents[{i}] ({agent.name})", goal, scenario.obstacles, stacklevel=4
            )
        for j, obstacle in enumerate(scenario.obstacles):
            # A goal on the boundary is the papers' own case (§A.8); strictly inside is not.
            if agent.follow is None and obstacle.clearance(goal_xy) < -1e-12:
                raise ScenarioError(
                    f"agents[{i}].goal = {list(agent.goal or ())!r} ({agent.name}) lies inside "
                    f"obstacles[{j}] (center {obstacle.center.tolist()}, radius "
                    f"{obstacle.radius:g}) by {-obstacle.clearance(goal_xy):.3g} m"
                )
        if scenario.law == "dynamic":
            radius_w = scenario.law_params().workspace_radius
            if float(np.linalg.norm(goal_xy)) >= radius_w:
                raise ScenarioError(
                    f"agents[{i}].goal = {list(agent.goal or ())!r} ({agent.name}) lies outside "
                    f"the workspace of radius {radius_w:g} m"
                )
    if scenario.law == "fingers":
        return  # fingers keep no distance to one another unless a spacing says so (§B.6)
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
