"""Paper-style planar figure of a run (SCENARIOS.md §1 ``plot.png``).

Paths, start and final poses as arrows, goals, obstacles as circles and finger sectors as
annular wedges. Uses matplotlib's Agg backend: it never opens a window.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _arrow(ax: Any, x: float, y: float, theta: float, length: float, color: str, **kw: Any) -> None:
    ax.annotate(
        "",
        xy=(x + length * math.cos(theta), y + length * math.sin(theta)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.5, **kw},
    )


def plot_planar(scenario: Any, result: Any, path: Path | str, title: str | None = None) -> None:
    """Draw ``result`` of ``scenario`` (a :class:`~dualnav.control.PlanarScenario`) to ``path``."""
    from matplotlib.patches import Circle, Wedge

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 6.0), dpi=110)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    states = result.states
    x0, y0, th0 = scenario.hand
    rot = np.array([[math.cos(th0), -math.sin(th0)], [math.sin(th0), math.cos(th0)]])

    def world(points: np.ndarray) -> np.ndarray:
        return points @ rot.T + np.array([x0, y0]) if scenario.law == "fingers" else points

    span = np.ptp(
        np.concatenate([states[:, :, :2].reshape(-1, 2), result.goals[:, :, :2].reshape(-1, 2)]),
        axis=0,
    )
    arrow_len = 0.06 * max(float(np.max(span)), 1e-3)
    dense = result.tracker.dense_path
    dense_xy = np.array(dense + [states[-1, :, :2]]) if dense else states[:, :, :2]
    for i, agent in enumerate(scenario.agents):
        color = colors[i % len(colors)]
        path_xy = world(dense_xy[:, i, :2])
        ax.plot(path_xy[:, 0], path_xy[:, 1], "-", color=color, lw=1.2, label=agent.name)
        goal = world(result.goals[-1:, i, :2])[0]
        ax.plot(goal[0], goal[1], "x", color=color, ms=9, mew=2)
        if scenario.law == "fingers":
            ax.plot(path_xy[0, 0], path_xy[0, 1], "o", color=color, mfc="none")
            ax.plot(path_xy[-1, 0], path_xy[-1, 1], "o", color=color)
            s = agent.sector
            centre = math.degrees(th0) + s.center_deg
            ax.add_patch(
                Wedge(
                    (x0, y0),
                    s.d_max,
                    centre - s.half_angle_deg,
                    centre + s.half_angle_deg,
                    width=s.d_max - s.d_min,
                    facecolor=color,
                    alpha=0.12,
                    edgecolor=color,
                    lw=0.8,
                )
            )
        else:
            _arrow(
                ax, path_xy[0, 0], path_xy[0, 1], float(states[0, i, 2]), arrow_len, color, ls="--"
            )
            _arrow(ax, path_xy[-1, 0], path_xy[-1, 1], float(states[-1, i, 2]), arrow_len, color)
            theta_goal = float(result.goals[-1, i, 2])
            _arrow(ax, goal[0], goal[1], theta_goal, 0.6 * arrow_len, "0.4")
            if agent.radius > 0:
                ax.add_patch(Circle(tuple(path_xy[-1]), agent.radius, fill=False, color=color))
    if scenario.law == "fingers":
        ax.plot(x0, y0, "ks", ms=6)
        _arrow(ax, x0, y0, th0, arrow_len, "k")
    for obstacle in scenario.obstacles:
        ax.add_patch(
            Circle(
                tuple(obstacle.center),
                obstacle.radius,
                facecolor="0.75",
                edgecolor="0.3",
                alpha=0.8,
            )
        )
    if scenario.law == "dynamic":
        radius = scenario.law_params().workspace_radius
        ax.add_patch(Circle((0.0, 0.0), radius, fill=False, ls=":", color="0.5"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    status = "" if result.status == "completed" else f" ({result.status})"
    ax.set_title(title or f"{scenario.name}: {scenario.law}, t = {result.times[-1]:.3g} s{status}")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
