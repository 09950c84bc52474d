r"""What a planar run records: its output samples and its running minima (SCENARIOS.md §1).

:class:`Recorder` holds one row per output sample (``trajectory.csv``); :class:`MinimaTracker`
folds in every integrator step, so that the minima of ``metrics.json`` (distances between
agents, obstacle clearances, finger margins) and the path lengths include the motion
between two samples; :class:`PlanarResult` is both, returned by
:func:`~dualnav.control.simulate_planar`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dualnav.control.planar_scenario import PlanarScenario
from dualnav.control.schema import sample_count

__all__ = ["MinimaTracker", "PlanarResult", "Recorder", "output_times"]


@dataclass
class PlanarResult:
    """What a planar run produced.

    Attributes:
        times: output sample times [s], shape ``(T,)``.
        states: agent states at the samples, shape ``(T, N, 2 | 3 | 4)``.
        phi: navigation function values, shape ``(T, N)``.
        controls: control inputs at the samples, shape ``(T, N, 2)``: (u, omega) or (ux, uy).
        goals: the agents' goals at the samples, shape ``(T, N, 2 | 3)``.
        status: ``"completed"``, ``"collision"``, ``"interrupted"`` (Ctrl-C) or
            ``"diverged"`` (the integrator's step budget exhausted, see
            :data:`~dualnav.control.planar_simulator.MAX_STEPS_PER_SAMPLE`).
        message: why a run stopped early.
        steps: number of integrator steps.
        wall_time_s: wall time of the run [s].
        tracker: running minima and path lengths measured at every step.
    """

    times: np.ndarray
    states: np.ndarray
    phi: np.ndarray
    controls: np.ndarray
    goals: np.ndarray
    status: str
    message: str
    steps: int
    wall_time_s: float
    tracker: MinimaTracker


@dataclass
class MinimaTracker:
    """Minima over every integrator step: distances, clearances, finger margins, path length."""

    scenario: PlanarScenario
    law: Any
    min_agent_distance: np.ndarray = field(init=False)
    min_obstacle_clearance: np.ndarray = field(init=False)
    min_margin: np.ndarray = field(init=False)  # (N, 3): d_max, d_min, angle
    path_length: np.ndarray = field(init=False)
    dense_path: list[np.ndarray] = field(init=False)  # positions (N, 2), for the plot

    def __post_init__(self) -> None:
        self.dense_path = []
        self._last_stored: np.ndarray | None = None
        scale = 1e-3
        if self.scenario.law == "fingers":
            scale = 1e-2 * min(a.sector.d_max for a in self.scenario.agents if a.sector)
        self._store_distance = scale
        n = len(self.scenario.agents)
        self.min_agent_distance = np.full(n, np.inf)
        self.min_obstacle_clearance = np.full(n, np.inf)
        self.min_margin = np.full((n, 3), np.inf)
        self.path_length = np.zeros(n)
        self._radii = np.array([a.radius for a in self.scenario.agents])
        self._centers = np.array([o.center for o in self.scenario.obstacles]).reshape(-1, 2)
        self._obstacle_radii = np.array([o.radius for o in self.scenario.obstacles])

    def update(self, positions: np.ndarray, previous: np.ndarray | None) -> None:
        """Fold in the agents' positions ``(N, 2)`` after a step from ``previous``."""
        n = positions.shape[0]
        if previous is not None:
            self.path_length += np.linalg.norm(positions - previous, axis=1)
        if (
            self._last_stored is None
            or np.max(np.abs(positions - self._last_stored)) >= self._store_distance
        ):
            self._last_stored = positions.copy()
            self.dense_path.append(self._last_stored)
        if n > 1:
            diff = positions[:, None, :] - positions[None, :, :]
            dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
            dist -= self._radii[:, None] + self._radii[None, :]
            np.fill_diagonal(dist, np.inf)
            np.minimum(self.min_agent_distance, dist.min(axis=1), out=self.min_agent_distance)
        if self._centers.shape[0]:
            diff = positions[:, None, :] - self._centers[None, :, :]
            clearance = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) - self._obstacle_radii
            np.minimum(
                self.min_obstacle_clearance, clearance.min(axis=1), out=self.min_obstacle_clearance
            )
        if self.scenario.law == "fingers":
            for i in range(n):
                m = self.law.margins(i, positions[i])
                row = self.min_margin[i]
                row[0] = min(row[0], m.d_max)
                row[1] = min(row[1], m.d_min)
                row[2] = min(row[2], m.angle)


class Recorder:
    """Preallocated output arrays, one row per output sample."""

    def __init__(self, n_rows: int, n_agents: int, state_dim: int, goal_dim: int) -> None:
        self.times = np.zeros(n_rows)
        self.states = np.zeros((n_rows, n_agents, state_dim))
        self.phi = np.zeros((n_rows, n_agents))
        self.controls = np.zeros((n_rows, n_agents, 2))
        self.goals = np.zeros((n_rows, n_agents, goal_dim))
        self.rows = 0

    def add(
        self,
        t: float,
        states: np.ndarray,
        phi: list[float],
        controls: np.ndarray,
        goals: np.ndarray,
    ) -> None:
        """Store one output sample at time ``t`` [s]."""
        r = self.rows
        self.times[r] = t
        self.states[r] = states
        self.phi[r] = phi
        self.controls[r] = controls
        self.goals[r] = goals
        self.rows += 1


def output_times(duration: float, dt: float) -> np.ndarray:
    """``0, dt, 2 dt, ...`` up to ``duration`` (SCENARIOS.md §1: a row every ``dt``).

    When ``duration`` is not a multiple of ``dt`` the run ends at the last multiple below
    it, as ``dualnav run`` does.
    """
    return dt * np.arange(sample_count(duration, dt) + 1)
