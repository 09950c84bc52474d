r"""The sub-steps of one §C control period in the planar simulator, compiled (numba).

Over a control period the dynamic law's ``(a, b, omega)`` are held (EQUATIONS.md §C, §V-C):
each sub-step of ``tau`` integrates the speed exactly
(:func:`~dualnav.control.velocity_hold.hold_velocity_into`), moves each agent along its
heading at mid-step, turns it, then folds the new positions into the run's minima (path
length, distances to the other agents and to the obstacles, the dense path for the plot)
and checks that no agent collided or left the workspace. The arithmetic is the former
numpy code's, element by element and in its order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dualnav.control.velocity_hold import hold_velocity_into
from dualnav.navigation.kernel_math import wrap_angle

__all__ = ["COLLISION", "STORE", "substeps"]

#: Flags returned by :func:`substeps`: a dense-path point to store; a collision.
STORE, COLLISION = 1, 2


@njit(cache=True)
def substeps(
    x: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    omega: np.ndarray,
    tau: float,
    start: int,
    n_sub: int,
    set_valued: bool,
    r_w2: float,
    radii: np.ndarray,
    centers: np.ndarray,
    obstacle_radii: np.ndarray,
    path_length: np.ndarray,
    min_agent: np.ndarray,
    min_clearance: np.ndarray,
    last_stored: np.ndarray,
    store_distance: float,
) -> tuple[int, int]:
    r"""Sub-steps ``start, ..., n_sub - 1`` of a period, until one stores a point or collides.

    Args:
        x: the states ``(N, 4)``: ``x, y, theta, v`` [m, m, rad, m/s], updated.
        a: the held damping [1/s], ``(N,)``.
        b: the held drive [m/s^2], ``(N,)``.
        omega: the held turn rates [rad/s], ``(N,)``.
        tau: the sub-step [s].
        start: the first sub-step to take.
        n_sub: the number of sub-steps of the period.
        set_valued: reading R0 (§C.3).
        r_w2: the workspace radius squared [m^2].
        radii: the agents' radii [m], ``(N,)``.
        centers: the obstacles' centres [m], ``(O, 2)``.
        obstacle_radii: their radii [m], ``(O,)``.
        path_length: the agents' path lengths [m], updated.
        min_agent: the agents' smallest distances to another agent (radii subtracted) [m],
            updated (``N > 1``).
        min_clearance: the agents' smallest obstacle clearances [m], updated.
        last_stored: the last point of the dense path ``(N, 2)``; overwritten by a new one.
        store_distance: a new dense-path point once an agent moved this far [m].

    Returns:
        ``(k, flags)``: the sub-steps done so far (``k <= n_sub``) and ``STORE`` (a new
        point is in ``last_stored``) and / or ``COLLISION`` (two agents overlap or one left
        the workspace), or 0 when the period is done.
    """
    n = x.shape[0]
    speeds, v_new, dist = np.empty(n), np.empty(n), np.empty(n)
    previous = np.empty((n, 2))
    half_tau = 0.5 * tau
    for k in range(start, n_sub):
        for i in range(n):
            speeds[i] = x[i, 3]
        hold_velocity_into(speeds, a, b, tau, set_valued, v_new, dist)
        for i in range(n):
            heading = x[i, 2] + half_tau * omega[i]
            previous[i, 0], previous[i, 1] = x[i, 0], x[i, 1]
            x[i, 0] += dist[i] * math.cos(heading)
            x[i, 1] += dist[i] * math.sin(heading)
            x[i, 2] = wrap_angle(x[i, 2] + tau * omega[i])
            x[i, 3] = v_new[i]
        flags = 0
        # the run's minima (MinimaTracker.update)
        moved = 0.0
        for i in range(n):
            dx, dy = x[i, 0] - previous[i, 0], x[i, 1] - previous[i, 1]
            path_length[i] += math.sqrt(dx * dx + dy * dy)
            moved = max(moved, abs(x[i, 0] - last_stored[i, 0]), abs(x[i, 1] - last_stored[i, 1]))
        if moved >= store_distance:
            for i in range(n):
                last_stored[i, 0], last_stored[i, 1] = x[i, 0], x[i, 1]
            flags |= STORE
        # each pair's distance once: the run's minimum and the overlap check (free space)
        for i in range(n):
            if x[i, 0] * x[i, 0] + x[i, 1] * x[i, 1] >= r_w2:
                flags |= COLLISION  # left the workspace
            nearest = math.inf
            for j in range(n):
                if j != i:
                    dx, dy = x[i, 0] - x[j, 0], x[i, 1] - x[j, 1]
                    distance = math.sqrt(dx * dx + dy * dy)
                    nearest = min(nearest, distance - (radii[i] + radii[j]))
                    if not distance > radii[i] + radii[j]:
                        flags |= COLLISION
            if n > 1:
                min_agent[i] = min(min_agent[i], nearest)
        if centers.shape[0]:
            for i in range(n):
                nearest = math.inf
                for o in range(centers.shape[0]):
                    dx, dy = x[i, 0] - centers[o, 0], x[i, 1] - centers[o, 1]
                    nearest = min(nearest, math.sqrt(dx * dx + dy * dy) - obstacle_radii[o])
                min_clearance[i] = min(min_clearance[i], nearest)
        if flags:
            return k + 1, flags
    return n_sub, 0
