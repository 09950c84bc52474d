r"""The data of the compiled law (6) and RVF: the arrays their kernels read, and their statuses.

The law's data is one flat float array (:func:`law_data`): a header (``N``, ``k``, ``X``,
``Y``, :math:`\ln X`, :math:`\varepsilon_{nh}`, :math:`R_w^2`, ``M``, ``g``, :math:`K_v`,
:math:`K_\theta`, R0 as 0/1, the RVF as 0/1, the exponent 2), one block of ``4 + N`` numbers
per agent (its goal :math:`x_d, y_d, \theta_d, \cos\theta_d, \sin\theta_d`, then
:math:`(r_i+r_j)^2` for the others in index order), then the relation structure
(:func:`relation_data`), the same for every agent. The relation structure alone is
:class:`~dualnav.navigation.rvf.RelationVerification`'s data. The kernels keep their
intermediate results in a work space (:func:`work_space`), whose rows are laid out here too.

:class:`~dualnav.navigation.dynamic.DynamicNavigation` and
:class:`~dualnav.navigation.rvf.RelationVerification` build the data once;
:mod:`~dualnav.navigation.rvf_kernel` (the pair and relation factors, :math:`G_i`) and
:mod:`~dualnav.navigation.dynamic_kernel` (:math:`\phi_i` and law (6)) read it through the
offsets and :func:`_block` below, and report with the statuses defined here. numba compiles
the offsets into the kernels, and its cache checks only the kernels' own files: after
changing one here, delete their ``__pycache__``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

__all__ = [
    "COLLISION",
    "FACTOR_ROW",
    "OK",
    "PAIR_ROW",
    "POSITION",
    "STATE",
    "WORKSPACE",
    "law_data",
    "relation_data",
    "work_space",
]

#: Statuses: evaluated; a position is not finite; ``theta``, ``v`` or the rate is not
#: finite; :math:`\beta_{0i}\le 0`; a pair factor :math:`\beta_{ij}\le 0` (or NaN).
OK, POSITION, STATE, WORKSPACE, COLLISION = 0, 1, 2, 3, 4

# header of the law's data
_N, _K, _X, _Y, _LOG_X, _EPS, _RW2, _M, _G, _KV, _KTHETA, _R0, _RVF, _TWO = range(14)
_HEADER = 14
# offsets in an agent's block: the goal and its direction (5), then the others' (r_i + r_j)^2
_GOAL, _PAIRS = 0, 5
# the relation structure: lambda, 1/h, |J|, the number of relations, then per relation its
# members as a bit mask over J, the first relation of its level and the level's size
_LAM, _INV_H, _N_OTHERS, _N_RELATIONS, _RELATIONS = range(5)
# rows of the work space (work_space): the pair factors and their gradients; b_R, its
# gradient, ln b_R and grad ln b_R; from column 2 on, the factors of B (beta_0i and H_nh,i
# in columns 0 and 1, then g_R or beta_ij), their logs and gradients; fsum's partials
_BETA, _BETA_X, _BETA_Y = 0, 1, 2
_B, _BX, _BY, _LOG_B, _LX, _LY = 3, 4, 5, 6, 7, 8
_FAC, _LOG_FAC, _FAC_X, _FAC_Y, _PARTIALS = 9, 10, 11, 12, 13
_ROWS = 14
#: Rows of the work space (:func:`work_space`): the first of the pair factors and their
#: gradients (the input of :func:`~dualnav.navigation.rvf_kernel.relation_factors`), the first of
#: the factors of :math:`G_i`, their logs and gradients (its output, from column 2).
PAIR_ROW, FACTOR_ROW = _BETA, _FAC


def relation_data(
    lam: float, inv_h: float, n_others: int, members: Sequence[Sequence[int]]
) -> np.ndarray:
    r"""The relation structure of the RVF in the layout the kernels read (module docstring).

    Args:
        lam: RVF :math:`\lambda`.
        inv_h: :math:`1/h`.
        n_others: :math:`|J|`, the number of other agents.
        members: per relation, the positions of its members in ``J`` (increasing), the
            relations grouped by level in increasing level; the same-level relations other
            than ``R`` are its complements :math:`R^C` (§C.2).
    """
    n_rel = len(members)
    data = np.zeros(_RELATIONS + 3 * n_rel)
    data[_LAM], data[_INV_H], data[_N_OTHERS], data[_N_RELATIONS] = lam, inv_h, n_others, n_rel
    levels = [len(rel) for rel in members]
    for r, rel in enumerate(members):
        base = _RELATIONS + 3 * r
        data[base] = sum(1 << m for m in rel)
        data[base + 1] = levels.index(levels[r])
        data[base + 2] = levels.count(levels[r])
    return data


def law_data(
    scalars: tuple[float, ...],
    goals: list[tuple[float, float, float, float, float]],
    contact: list[list[float]],
    relations: np.ndarray,
) -> np.ndarray:
    r"""The law's data in the layout the kernels read (module docstring).

    Writeable, though the kernels only read it: numba's dispatcher types a read-only array
    on its slow path.

    Args:
        scalars: ``(k, X, Y, ln X, eps_nh, R_w^2, M, g, Kv, Ktheta, R0, rvf)``, the last two
            as 0/1.
        goals: per agent :math:`(x_d, y_d, \theta_d, \cos\theta_d, \sin\theta_d)`.
        contact: per agent :math:`(r_i+r_j)^2` for the other agents, in index order.
        relations: the relation structure (:func:`relation_data`).
    """
    n = len(goals)
    width = _PAIRS + n - 1
    data = np.zeros(_HEADER + n * width + relations.shape[0])
    data[_N] = n
    data[_K:_TWO] = scalars
    data[_TWO] = 2.0
    for i in range(n):
        base = _HEADER + i * width
        data[base + _GOAL : base + _PAIRS] = goals[i]
        data[base + _PAIRS : base + width] = contact[i]
    data[_HEADER + n * width :] = relations
    return data


def work_space(n_others: int, n_relations: int) -> np.ndarray:
    """Scratch space of the kernels for ``|J|`` other agents and that many relations."""
    return np.empty((_ROWS, max(n_others, n_relations) + 2))


@njit(cache=True)
def _block(law: np.ndarray, i: int) -> int:
    """Index of agent ``i``'s block in the law's data."""
    n = int(law[_N])
    return _HEADER + i * (_PAIRS + n - 1)
