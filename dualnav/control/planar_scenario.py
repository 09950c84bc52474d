"""Planar scenario files (SCENARIOS.md §1): agents only, no robot, the papers' own setting.

:func:`load_planar_scenario` reads a TOML file (or text) into a validated
:class:`PlanarScenario`; :meth:`PlanarScenario.build_law` turns it into the navigation law
object of EQUATIONS.md §A, §B or §C. Every problem is a :class:`~dualnav.errors.ScenarioError`
whose one-line message names the key, the value and what was expected.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.control.planar_checks import check_follow, check_goals, check_names, check_start
from dualnav.control.schema import Table, describe, parse_toml, read_text_file
from dualnav.errors import InvalidParameter, ScenarioError, suggest
from dualnav.navigation.obstacles import CircleObstacle

LAWS = ("nonholonomic", "fingers", "dynamic")
#: Most output rows of a planar run (``duration / dt``).
MAX_OUTPUT_ROWS = 5e6

# TOML key -> dataclass field of the law's parameter object.
_PARAM_KEYS: dict[str, dict[str, str]] = {
    "nonholonomic": {
        "k": "k",
        "h": "h",
        "lambda": "lam",
        "Ku": "Ku",
        "Komega": "Komega",
        "Kz": "Kz",
        "Kc": "Kc",
        "eps_nh": "eps_nh",
        "diff_c_through_q": "diff_c_through_q",
    },
    "fingers": {"k": "k", "K": "K", "angle": "angle", "spacing": "spacing"},
    "dynamic": {
        "k": "k",
        "X": "X",
        "Y": "Y",
        "eps_nh": "eps_nh",
        "lambda": "lam",
        "h": "h",
        "M": "M",
        "g": "g",
        "Kv": "Kv",
        "Ktheta": "Ktheta",
        "workspace_radius": "workspace_radius",
        "reading": "reading",
        "obstacle_function": "obstacle_function",
    },
}
# Bounds of the numeric parameters: (exclusive minimum, inclusive minimum).
_STRICTLY_POSITIVE = {
    "h",
    "lambda",
    "Ku",
    "Komega",
    "Kz",
    "eps_nh",
    "K",
    "X",
    "Y",
    "M",
    "g",
    "Kv",
    "Ktheta",
    "workspace_radius",
    "spacing",
}
_NON_NEGATIVE = {"Kc"}
_CHOICES = {
    "angle": ("abs", "signed"),
    "reading": ("R1", "R0"),
    "obstacle_function": ("rvf", "product"),
}
_BOOLEANS = {"diff_c_through_q"}
_STATE_LENGTH = {"nonholonomic": 3, "fingers": 2, "dynamic": 4}
_AGENT_KEYS = {
    "nonholonomic": ("name", "start", "goal", "follow"),
    "fingers": ("name", "start", "goal", "sector"),
    "dynamic": ("name", "start", "goal", "radius"),
}


@dataclass(frozen=True)
class Follow:
    """A follower's moving goal ``matrix @ p_agent + offset`` (EQUATIONS.md §A.3)."""

    agent: str
    matrix: tuple[tuple[float, float, float], ...]
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class SectorSpec:
    """A finger's allowed set as written in the file (degrees and metres)."""

    center_deg: float
    half_angle_deg: float
    d_min: float
    d_max: float


@dataclass(frozen=True)
class PlanarAgent:
    """One agent of a planar scenario; ``start`` has 3, 2 or 4 entries by law."""

    name: str
    start: tuple[float, ...]
    goal: tuple[float, ...] | None = None
    follow: Follow | None = None
    sector: SectorSpec | None = None
    radius: float = 0.0


@dataclass(frozen=True)
class IntegratorOptions:
    """Step limits of the planar integrator (see :mod:`dualnav.control.planar_simulator`).

    Attributes:
        max_displacement: largest position change of any agent in one step [m]; ``None``:
            1e-3 for the hands' laws, 1e-3 of ``d_max`` for fingers.
        max_rotation: largest heading change in one step [rad].
    """

    max_displacement: float | None = None
    max_rotation: float = 0.01


@dataclass(frozen=True)
class PlanarScenario:
    """A validated planar scenario (SCENARIOS.md §1)."""

    name: str
    law: str
    duration: float
    dt: float
    params: dict[str, Any]
    agents: tuple[PlanarAgent, ...]
    obstacles: tuple[CircleObstacle, ...] = ()
    hand: tuple[float, float, float] = (0.0, 0.0, 0.0)
    integrator: IntegratorOptions = field(default_factory=IntegratorOptions)
    source: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        """Agent names in file order."""
        return tuple(a.name for a in self.agents)

    def law_params(self) -> Any:
        """The law's parameter object (defaults of EQUATIONS.md §E for missing keys)."""
        return _make_params(self.law, self.params)

    def build_law(self) -> Any:
        """The navigation law of this scenario: §A, §B or §C object."""
        params = self.law_params()
        names = self.names
        if self.law == "nonholonomic":
            from dualnav.navigation.nonholonomic import Formation, NonholonomicNavigation

            index = {n: i for i, n in enumerate(names)}
            goals: list[Any] = []
            formations: list[Any] = []
            for agent in self.agents:
                if agent.follow is not None:
                    goals.append(None)
                    formations.append(
                        Formation(
                            leader=index[agent.follow.agent],
                            matrix=np.array(agent.follow.matrix, dtype=float),
                            offset=np.array(agent.follow.offset, dtype=float),
                        )
                    )
                else:
                    goals.append(np.array(agent.goal, dtype=float))
                    formations.append(None)
            return NonholonomicNavigation(params, goals, formations, self.obstacles, names=names)
        if self.law == "fingers":
            from dualnav.navigation.fingers import FingerNavigation, Sector

            sectors = [
                Sector.from_degrees(
                    a.sector.center_deg, a.sector.half_angle_deg, a.sector.d_min, a.sector.d_max
                )
                for a in self.agents
                if a.sector is not None
            ]
            goals_arr = np.array([a.goal for a in self.agents], dtype=float)
            return FingerNavigation(params, sectors, goals_arr, names=names)
        from dualnav.navigation.dynamic import DynamicNavigation

        goals_arr = np.array([a.goal for a in self.agents], dtype=float)
        radii = np.array([a.radius for a in self.agents], dtype=float)
        return DynamicNavigation(params, goals_arr, radii, names=names)

    def start_states(self) -> np.ndarray:
        """Initial states, shape ``(N, 3 | 2 | 4)``."""
        return np.array([a.start for a in self.agents], dtype=float)


def load_planar_scenario(source: str | Path, text: str | None = None) -> PlanarScenario:
    """Read and validate a planar scenario: a file, a built-in name, or ``text`` if given."""
    if not isinstance(source, (str, os.PathLike)) or not isinstance(text, (str, type(None))):
        raise InvalidParameter(
            f"load_planar_scenario(source, text=None): source = {describe(source, toml=False)}, "
            f"text of type {type(text).__name__}: expected a file path or built-in name, and "
            "None or the TOML text as a str"
        )
    if text is None and not Path(source).is_file():
        from dualnav.control.builtin import builtin_names, builtin_text

        if str(source) in builtin_names("planar"):
            text = builtin_text("planar", str(source))
    if text is None:
        text = read_text_file(source)
    data = parse_toml(text, str(source))
    scenario = _parse(Table(data, ""), text)
    check_start(scenario)
    return scenario


def _parse(root: Table, text: str) -> PlanarScenario:
    name = root.string("name", "scenario")
    law = root.string("law", choices=LAWS)
    duration = root.number("duration", exclusive_minimum=0.0, unit="s")
    dt = root.number("dt", exclusive_minimum=0.0, unit="s")
    if dt > duration:
        raise ScenarioError(f"dt = {dt!r}: expected a value <= duration = {duration!r} [s]")
    if duration / dt > MAX_OUTPUT_ROWS:
        raise ScenarioError(
            f"dt = {dt!r}: duration / dt = {duration / dt:.3g} output rows; expected at most "
            f"{MAX_OUTPUT_ROWS:g}"
        )
    params_table = root.table("params", {})
    params, hand = _parse_params(law, params_table)
    agent_tables = root.array_of_tables("agents")
    if not agent_tables:
        raise ScenarioError("agents is missing: at least one [[agents]] table is required")
    agents = tuple(_parse_agent(law, t, i) for i, t in enumerate(agent_tables))
    check_names(agents)
    if law == "nonholonomic":
        check_follow(agents)
    obstacle_tables = root.array_of_tables("obstacles")
    if obstacle_tables and law != "nonholonomic":
        raise ScenarioError(
            f"obstacles: circular obstacles are supported by law 'nonholonomic' only, "
            f"not by law {law!r}"
        )
    obstacles = tuple(_parse_obstacle(t) for t in obstacle_tables)
    integrator = _parse_integrator(root.table("integrator", {}))
    root.finish(("name", "law", "duration", "dt", "params", "agents", "obstacles", "integrator"))
    scenario = PlanarScenario(
        name=name,
        law=law,
        duration=duration,
        dt=dt,
        params=params,
        agents=agents,
        obstacles=obstacles,
        hand=hand,
        integrator=integrator,
        source=text,
    )
    check_goals(scenario)
    return scenario


def _parse_params(law: str, table: Table) -> tuple[dict[str, Any], tuple[float, float, float]]:
    keys = _PARAM_KEYS[law]
    allowed = list(keys) + (["hand"] if law == "fingers" else [])
    params: dict[str, Any] = {}
    hand = (0.0, 0.0, 0.0)
    for key in table.data:
        if key not in allowed:
            raise ScenarioError(
                f"{table.key_path(key)} = {describe(table.data[key])}: unknown parameter for "
                f"law {law!r}{suggest(key, sorted(allowed))}; expected one of "
                + ", ".join(sorted(allowed))
            )
        if key == "hand":
            x0, y0, th0 = table.vector("hand", 3)
            hand = (x0, y0, th0)
        elif key in _CHOICES:
            params[keys[key]] = table.string(key, choices=_CHOICES[key])
        elif key in _BOOLEANS:
            value = table.raw(key)
            if not isinstance(value, bool):
                raise ScenarioError(
                    f"{table.key_path(key)} = {describe(value)}: expected true or false"
                )
            params[keys[key]] = value
        elif key == "k":
            params["k"] = table.number("k", exclusive_minimum=1.0)
        elif key in _STRICTLY_POSITIVE:
            params[keys[key]] = table.number(key, exclusive_minimum=0.0)
        elif key in _NON_NEGATIVE:
            params[keys[key]] = table.number(key, minimum=0.0)
        else:  # pragma: no cover - every key is classified above
            params[keys[key]] = table.number(key)
    try:
        _make_params(law, params)
    except InvalidParameter as exc:
        raise ScenarioError(f"params: {exc}") from exc
    return params, hand


def _make_params(law: str, params: dict[str, Any]) -> Any:
    if law == "nonholonomic":
        from dualnav.navigation.nonholonomic import NonholonomicParams

        return NonholonomicParams(**params)
    if law == "fingers":
        from dualnav.navigation.fingers import FingerParams

        return FingerParams(**params)
    from dualnav.navigation.dynamic import DynamicParams

    return DynamicParams(**params)


def _parse_agent(law: str, table: Table, index: int) -> PlanarAgent:
    table.finish(_AGENT_KEYS[law])
    name = table.string("name", f"agent{index + 1}")
    if not name or any(c in name for c in ',"\n\r') or name != name.strip():
        raise ScenarioError(
            f"{table.key_path('name')} = {name!r}: expected a non-empty name without commas, "
            "quotes or surrounding spaces (it prefixes CSV columns)"
        )
    start = tuple(table.vector("start", _STATE_LENGTH[law]))
    goal: tuple[float, ...] | None = None
    follow: Follow | None = None
    sector: SectorSpec | None = None
    radius = 0.0
    if law == "nonholonomic":
        if table.has("goal") == table.has("follow"):
            raise ScenarioError(
                f"{table.path} ({name}): expected exactly one of 'goal' or 'follow'"
            )
        if table.has("goal"):
            goal = tuple(table.vector("goal", 3))
        else:
            follow = _parse_follow(table.table("follow"))
    else:
        goal = tuple(table.vector("goal", 3 if law == "dynamic" else 2))
    if law == "fingers":
        sector = _parse_sector(table.table("sector"))
    if law == "dynamic":
        radius = table.number("radius", 0.01, exclusive_minimum=0.0, unit="m")
    return PlanarAgent(name, start, goal, follow, sector, radius)


def _parse_follow(table: Table) -> Follow:
    agent = table.string("agent")
    matrix_raw = table.raw("matrix", [[-1, 0, 0], [0, 1, 0], [0, 0, -1]])
    if not isinstance(matrix_raw, list) or len(matrix_raw) != 3:
        raise ScenarioError(
            f"{table.key_path('matrix')} = {describe(matrix_raw)}: expected a 3x3 matrix "
            "(a list of 3 rows of 3 numbers)"
        )
    from dualnav.control.schema import check_vector

    rows = tuple(
        tuple(check_vector(row, f"{table.key_path('matrix')}[{i}]", 3))
        for i, row in enumerate(matrix_raw)
    )
    offset = tuple(table.vector("offset", 3, [0.0, 0.0, -math.pi]))
    table.finish(("agent", "matrix", "offset"))
    return Follow(agent, rows, (offset[0], offset[1], offset[2]))  # type: ignore[arg-type]


def _parse_sector(table: Table) -> SectorSpec:
    center = table.number("center_deg", unit="deg")
    half = table.number(
        "half_angle_deg", exclusive_minimum=0.0, exclusive_maximum=180.0, unit="deg"
    )
    d_min = table.number("d_min", minimum=0.0, unit="m")
    d_max = table.number("d_max", exclusive_minimum=0.0, unit="m")
    if d_min >= d_max:
        raise ScenarioError(
            f"{table.key_path('d_min')} = {d_min!r}: expected d_min < d_max = {d_max!r} [m]"
        )
    table.finish(("center_deg", "half_angle_deg", "d_min", "d_max"))
    return SectorSpec(center, half, d_min, d_max)


def _parse_obstacle(table: Table) -> CircleObstacle:
    center = table.vector("center", 2, unit="m")
    radius = table.number("radius", exclusive_minimum=0.0, unit="m")
    table.finish(("center", "radius"))
    return CircleObstacle(np.array(center), radius)


def _parse_integrator(table: Table) -> IntegratorOptions:
    max_disp = None
    if table.has("max_displacement"):
        max_disp = table.number("max_displacement", minimum=1e-9, unit="m")
    max_rot = table.number("max_rotation", 0.01, minimum=1e-9, unit="rad")
    table.finish(("max_displacement", "max_rotation"))
    return IntegratorOptions(max_disp, max_rot)
