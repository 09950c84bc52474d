r"""The data of the compiled law (7): the flat float array its kernels read, and their statuses.

The law's data is one flat float array (:func:`law_data`; one array argument keeps the
call from Python cheap): a header (``N``, the number of obstacles, then ``k``, ``h``,
:math:`\lambda`, :math:`K_u`, :math:`K_\omega`, :math:`K_z`, :math:`K_c`,
:math:`\varepsilon_{nh}`, ``diff_c_through_q`` as 0/1), one block of ``16 + N + N_obs``
numbers per agent (its static goal, its leader or -1, :math:`M` row by row and :math:`b`,
:math:`(r_i+r_j)^2` for every ``j``, :math:`(r_o+r_i)^2` for every obstacle), then the
obstacles' centres.

:class:`~dualnav.navigation.nonholonomic.NonholonomicNavigation` builds it once;
:mod:`~dualnav.navigation.nonholonomic_kernel` (the goal, the factors, :math:`\phi_i`) and
:mod:`~dualnav.navigation.nonholonomic_law_kernel` (law (7)) read it through the offsets and
:func:`_block` below, and report with the statuses defined here. numba compiles the offsets
into the kernels, and its cache checks only the kernels' own files: after changing one here,
delete their ``__pycache__``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["FACTOR", "GOAL", "OK", "POSE", "law_data"]

#: Statuses: evaluated; a pose is not finite; :math:`\gamma_i` is not finite (overflow);
#: a factor of :math:`B` is ``<= 0`` (or NaN).
OK, POSE, GOAL, FACTOR = 0, 1, 2, 3

# header of the law's data
_N, _N_OBS, _K, _H, _LAM, _KU, _KOMEGA, _KZ, _KC, _EPS, _DIFF = range(11)
_HEADER = 11
# offsets in an agent's block: static goal (3), leader, M row by row (9) then b (3), the
# agent-pair (r_i + r_j)^2 (N), the obstacle (r_o + r_i)^2 (N_obs)
_GOAL, _LEADER, _AFFINE, _PAIRS = 0, 3, 4, 16


def law_data(
    scalars: tuple[float, ...],
    goals: list[tuple[float, float, float] | None],
    leaders: list[int],
    affine: list[list[float] | None],
    pair_rr: list[list[float]],
    centres: list[tuple[float, float]],
    obstacle_rr: list[list[float]],
) -> np.ndarray:
    r"""The law's data in the layout the kernels read (module docstring).

    Writeable, though the kernels only read it: numba's dispatcher types a read-only array
    on its slow path (about 0.25 us more per call).

    Args:
        scalars: ``(k, h, lam, Ku, Komega, Kz, Kc, eps_nh, diff_c_through_q)``.
        goals: per agent its static goal :math:`p_{di}` or None (a follower).
        leaders: per agent its leader's index, -1 for a static goal.
        affine: per agent :math:`M` row by row then :math:`b` (12 numbers, §A.3), or None.
        pair_rr: per agent :math:`(r_i+r_j)^2` for every ``j`` (the ``j = i`` entry unused).
        centres: the obstacles' centres [m].
        obstacle_rr: per agent :math:`(r_o+r_i)^2` for every obstacle.
    """
    n, n_obs = len(goals), len(centres)
    width = _PAIRS + n + n_obs
    data = np.zeros(_HEADER + n * width + 2 * n_obs)
    data[_N], data[_N_OBS] = n, n_obs
    data[_K : _DIFF + 1] = scalars
    for i in range(n):
        base = _HEADER + i * width
        goal_i, affine_i = goals[i], affine[i]
        if goal_i is not None:
            data[base + _GOAL : base + _LEADER] = goal_i
        data[base + _LEADER] = leaders[i]
        if affine_i is not None:
            data[base + _AFFINE : base + _PAIRS] = affine_i
        data[base + _PAIRS : base + _PAIRS + n] = pair_rr[i]
        data[base + _PAIRS + n : base + width] = obstacle_rr[i]
    data[_HEADER + n * width :] = [c for centre in centres for c in centre]
    return data


@njit(cache=True)
def _block(law: np.ndarray, i: int) -> int:
    """Index of agent ``i``'s block in the law's data."""
    n = int(law[_N])
    return _HEADER + i * (_PAIRS + n + int(law[_N_OBS]))
