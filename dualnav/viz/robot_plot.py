"""Plots of a robot run: hands in the work plane, fingertips in their sectors, margins.

Paper style (as :mod:`dualnav.viz.planar_plot`): paths, start and final poses as arrows,
goals, obstacles and finger sectors, plus the constraint margins over time.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dualnav.viz.planar_plot import _arrow, _pyplot


def plot_robot_run(run: Any, path: Path | str) -> None:
    """Draw a :class:`~dualnav.control.robot_run.RobotRun` to ``path`` (PNG)."""
    from matplotlib.patches import Circle, Wedge

    plt = _pyplot()
    ctrl = run.controller
    ticks = run.ticks
    n_hands = len(ctrl.hands)
    fig = plt.figure(figsize=(12, 7.5), dpi=100)
    grid = fig.add_gridspec(2, max(2, n_hands), height_ratios=[1.4, 1])
    ax = fig.add_subplot(grid[0, :])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    states = np.array([t.hand_states for t in ticks])
    goals = ticks[-1].hand_goals
    span = float(np.max(np.ptp(states[:, :, :2].reshape(-1, 2), axis=0))) if len(ticks) > 1 else 0.1
    arrow = 0.08 * max(span, 0.05)
    for i, name in enumerate(ctrl.hand_names):
        c = colors[i % len(colors)]
        ax.plot(states[:, i, 0], states[:, i, 1], "-", color=c, label=f"hand {name}")
        _arrow(ax, states[0, i, 0], states[0, i, 1], float(states[0, i, 2]), arrow, c, ls="--")
        _arrow(ax, states[-1, i, 0], states[-1, i, 1], float(states[-1, i, 2]), arrow, c)
        ax.plot(goals[i, 0], goals[i, 1], "x", color=c, ms=9, mew=2)
        _arrow(ax, goals[i, 0], goals[i, 1], float(goals[i, 2]), 0.6 * arrow, "0.4")
    for obstacle in ctrl.scenario.obstacles:
        ax.add_patch(
            Circle(
                tuple(obstacle.center),
                obstacle.radius,
                facecolor="0.75",
                edgecolor="0.3",
                alpha=0.8,
            )
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("work plane x [m]")
    ax.set_ylabel("work plane y [m]")
    ax.legend(loc="best", fontsize=8)
    status = "" if run.status == "completed" else f" ({run.status})"
    ax.set_title(
        f"{ctrl.scenario.name} on {ctrl.robot.name}: hands ({ctrl.hand_law}), "
        f"t = {run.times[-1]:.3g} s{status}"
    )
    positions = np.array([t.finger_positions for t in ticks]) if ctrl.fingers else None
    for h, hand in enumerate(ctrl.hands[: max(2, n_hands)]):
        fax = fig.add_subplot(grid[1, h])
        idx = [i for i, f in enumerate(ctrl.fingers) if f.hand == hand.name]
        for k, i in enumerate(idx):
            finger = ctrl.fingers[i]
            c = colors[k % len(colors)]
            assert positions is not None
            pts = positions[:, i, :2]
            fax.plot(pts[:, 0], pts[:, 1], "-", color=c, label=finger.name)
            fax.plot(pts[0, 0], pts[0, 1], "o", color=c, mfc="none")
            fax.plot(pts[-1, 0], pts[-1, 1], "o", color=c)
            law, members = next((law, m) for law, m in ctrl.finger_laws if i in m)
            goal = law.goals[members.index(i)]
            fax.plot(goal[0], goal[1], "x", color=c, ms=8, mew=2)
            s = finger.sector
            if hasattr(s, "center"):
                centre = math.degrees(s.center)
                half = math.degrees(s.half_angle)
                fax.add_patch(
                    Wedge(
                        (0, 0),
                        s.d_max,
                        centre - half,
                        centre + half,
                        width=s.d_max - s.d_min,
                        facecolor=c,
                        alpha=0.12,
                        edgecolor=c,
                    )
                )
        fax.plot(0, 0, "ks", ms=5)
        fax.set_aspect("equal", adjustable="datalim")
        fax.grid(True, alpha=0.3)
        fax.set_title(f"hand {hand.name}: fingertips in the hand frame [m]", fontsize=9)
        if idx:
            fax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_margins(run: Any, path: Path | str) -> None:
    """The smallest finger margins and the joint-limit margin over time."""
    plt = _pyplot()
    ctrl = run.controller
    model = ctrl.robot.model
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), dpi=100, sharex=True)
    if ctrl.fingers:
        margins = np.array([t.finger_margins for t in run.ticks])
        for k, label in enumerate(("d_max - rho [m]", "rho - d_min [m]")):
            a1.plot(run.times, margins[:, :, k].min(axis=1), label=label)
        a1b = a1.twinx()
        a1b.plot(run.times, margins[:, :, 2].min(axis=1), "g-", label="angle margin [rad]")
        a1b.set_ylabel("[rad]")
        a1.legend(loc="upper left", fontsize=8)
    a1.set_title("smallest fingertip margins")
    qs = np.array([t.q for t in run.ticks])
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    a2.plot(run.times, np.minimum(qs - lo, hi - qs).min(axis=1))
    a2.set_title("smallest joint-limit margin [rad]")
    a2.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
