"""Writing a planar run's outputs: ``trajectory.csv`` and ``metrics.json`` (SCENARIOS.md §1)."""

from __future__ import annotations

import contextlib
import json
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.control.planar_records import PlanarResult
from dualnav.control.planar_scenario import PlanarScenario
from dualnav.errors import DualnavError, InvalidParameter
from dualnav.navigation.core import wrap_angle


def run_label(source: str, name: str) -> str:
    """The default output folder's name: a scenario file's stem, else (built-in) its name.

    A copy of a built-in keeps the built-in's ``name`` inside; its outputs must not
    overwrite the built-in's.
    """
    if source.startswith("built-in") or not source.endswith(".toml"):
        return name
    return Path(source).stem


def default_output_dir(name: str) -> Path:
    """``out/NAME``, the scenario's free-text name made a single folder name.

    Path separators and control characters (NUL among them) become ``_``: a name such as
    ``"my run: v2/final"`` must not create nested folders (``out/my run: v2_final``);
    ``""``, ``"."`` and ``".."`` become ``run``.
    """
    safe = re.sub(r"[/\\\x00-\x1f\x7f]", "_", name)
    return Path("out") / (safe if safe not in ("", ".", "..") else "run")


@contextlib.contextmanager
def output_dir(out_dir: Path | None, name: str) -> Iterator[Path]:
    """Create the output folder (``out_dir``, else :func:`default_output_dir`) for a run.

    A folder that cannot be created raises :class:`~dualnav.errors.InvalidParameter` naming
    it and why; if the run then fails with a :class:`~dualnav.errors.DualnavError` before
    writing anything, the folders created here are removed again.
    """
    out = out_dir if out_dir is not None else default_output_dir(name)
    created = []  # the folders mkdir will make, deepest first
    try:
        folder = out
        while not folder.exists() and folder != folder.parent:
            created.append(folder)
            folder = folder.parent
        out.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise InvalidParameter(
            f"output directory {str(out)!r} cannot be created: {reason}; expected a "
            "writable folder path (--out)"
        ) from exc
    try:
        yield out
    except DualnavError:
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if still empty
        raise


def trajectory_columns(scenario: PlanarScenario) -> list[str]:
    """The CSV header: ``t``, then per agent its state, ``phi`` and control columns."""
    columns = ["t"]
    for name in scenario.names:
        if scenario.law == "fingers":
            columns += [f"{name}.x", f"{name}.y", f"{name}.phi", f"{name}.ux", f"{name}.uy"]
        elif scenario.law == "dynamic":
            columns += [
                f"{name}.x",
                f"{name}.y",
                f"{name}.theta",
                f"{name}.v",
                f"{name}.phi",
                f"{name}.u",
                f"{name}.omega",
            ]
        else:
            columns += [
                f"{name}.x",
                f"{name}.y",
                f"{name}.theta",
                f"{name}.phi",
                f"{name}.u",
                f"{name}.omega",
            ]
    return columns


def trajectory_table(result: PlanarResult) -> np.ndarray:
    """The CSV body as an array ``(T, columns)`` in the order of :func:`trajectory_columns`."""
    t_count, n, dim = result.states.shape
    per_agent = np.concatenate(
        [result.states, result.phi[:, :, None], result.controls], axis=2
    ).reshape(t_count, n * (dim + 3))
    return np.concatenate([result.times[:, None], per_agent], axis=1)


def write_trajectory(path: Path, scenario: PlanarScenario, result: PlanarResult) -> None:
    """Write ``trajectory.csv`` with full-precision floats (``repr``)."""
    table = trajectory_table(result)
    lines = [",".join(trajectory_columns(scenario))]
    lines += [",".join(map(repr, row)) for row in table.tolist()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def planar_metrics(scenario: PlanarScenario, result: PlanarResult) -> dict[str, Any]:
    """The ``metrics.json`` content of a planar run (SCENARIOS.md §1)."""
    tracker = result.tracker
    agents: dict[str, Any] = {}
    collision = result.status == "collision"
    violation = False
    final_states = result.states[-1]
    final_goals = result.goals[-1]
    for i, agent in enumerate(scenario.agents):
        error = float(np.linalg.norm(final_states[i, :2] - final_goals[i, :2]))
        heading = None
        if scenario.law != "fingers":
            heading = wrap_angle(float(final_states[i, 2] - final_goals[i, 2]))  # signed
        min_agents = _finite_or_none(float(tracker.min_agent_distance[i]))
        min_obstacle = _finite_or_none(float(tracker.min_obstacle_clearance[i]))
        if (min_agents is not None and min_agents <= 0) or (
            min_obstacle is not None and min_obstacle <= 0
        ):
            collision = True
        margin = None
        if scenario.law == "fingers":
            d_max, d_min, angle = (float(x) for x in tracker.min_margin[i])
            margin = {"d_max": d_max, "d_min": d_min, "angle": angle}
            violation = violation or min(d_max, d_min, angle) < 0
        agents[agent.name] = {
            "final_position_error": error,
            "final_heading_error": heading,
            "min_distance_to_agents": min_agents,
            "min_obstacle_clearance": min_obstacle,
            "min_margin": margin,
            "path_length": float(tracker.path_length[i]),
        }
    return {
        "scenario": scenario.name,
        "law": scenario.law,
        "duration": scenario.duration,
        "simulated_time": float(result.times[-1]) if result.times.size else 0.0,
        "wall_time_s": round(result.wall_time_s, 3),
        "status": result.status,
        "complete": result.status == "completed",
        "message": result.message,
        "steps": result.steps,
        "collision": collision,
        "constraint_violation": violation,
        "agents": agents,
    }


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    """Write ``metrics.json`` (indented, keys in a stable order)."""
    path.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
