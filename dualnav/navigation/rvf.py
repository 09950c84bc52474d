r"""The relation verification function :math:`G_i` of [S1] and its gradient (EQUATIONS.md §C.2).

For agent :math:`i` and the other agents :math:`J=\{j\ne i\}`, with the pair factors
:math:`\beta_{ij}=\|q_i-q_j\|^2-(r_i+r_j)^2`, every non-empty subset :math:`R\subseteq J`
(a *relation* of level :math:`l=|R|`) gets

.. math::

    b_R = \sum_{j\in R}\beta_{ij}, \qquad
    B_{R^C} = \prod_{R'\ne R,\ |R'|=l} b_{R'} \ (\text{empty product} = 1),

    g_R = b_R + \frac{\lambda\, b_R}{b_R + B_{R^C}^{1/h}}, \qquad
    G_i = \prod_{l=1}^{|J|}\ \prod_{|R|=l} g_R,

    \nabla_i g_R = \Big[1+\frac{\lambda C}{(b_R+C)^2}\Big]\nabla_i b_R
        - \frac{\lambda\, b_R\, C}{h\,(b_R+C)^2}\sum_{R'\in R^C}\frac{\nabla_i b_{R'}}{b_{R'}},
    \qquad C = B_{R^C}^{1/h},\quad \nabla_i b_R = \sum_{j\in R} 2(q_i-q_j).

Numerics: :math:`C` is formed as :math:`\exp(\tfrac1h\sum\ln b_{R'})`, so a product of many
small factors cannot underflow to a wrong value (it may reach 0, which is the correct limit
and harmless), and :math:`\ln g_R=\ln b_R+\operatorname{log1p}(\lambda/(b_R+C))`. The division
by :math:`b_{R'}` is safe: in free space every :math:`\beta_{ij}>0`, hence
:math:`b_{R'}\ge\min_j\beta_{ij}>0`; a pair with :math:`\beta_{ij}\le0` is refused before any
relation is formed. The navigation function takes the individual :math:`g_R` as its
factors (§0), never their product. The arithmetic is compiled in
:mod:`dualnav.navigation.rvf_kernel`; this module keeps the structure and the names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import ConstraintViolation, InvalidParameter
from dualnav.navigation import dynamic_layout, rvf_kernel

__all__ = ["RelationVerification"]

FloatArray = NDArray[np.float64]


class RelationVerification:
    r"""The RVF :math:`G_i` of one agent over the others (EQUATIONS.md §C.2).

    The relation index structure (members and same-level complements of every relation) is
    built once, also as :attr:`kernel_args`, the layout of the compiled RVF
    (:mod:`~dualnav.navigation.rvf_kernel`, its only implementation) that
    :meth:`relation_factors`, :meth:`value_and_gradient` and the dynamic law call.

    Args:
        n_agents: number of agents N >= 1.
        agent: index i of the agent that owns :math:`G_i`.
        lam: RVF :math:`\lambda`, >= 0.
        h: RVF exponent :math:`h`, > 0.
        names: agent names, used to name relations (default ``"agent1"``...).

    Attributes:
        others: indices of the other agents, in increasing order (``J``).
        members: per relation, the positions in ``others`` of its members.
        complements: per relation, the indices of the other relations of its level.
        names: per relation, ``"relation agentI:{agentJ,agentK}"``.
        kernel_args: the relation structure for the kernels
            (:func:`~dualnav.navigation.dynamic_layout.relation_data`).
    """

    def __init__(
        self,
        n_agents: int,
        agent: int,
        lam: float,
        h: float,
        names: Sequence[str] | None = None,
    ) -> None:
        if not (isinstance(n_agents, (int, np.integer)) and n_agents >= 1):
            raise InvalidParameter(f"n_agents = {n_agents!r}: expected an integer >= 1")
        if not (isinstance(agent, (int, np.integer)) and 0 <= agent < n_agents):
            raise InvalidParameter(f"agent = {agent!r}: expected an index in [0, {n_agents})")
        if not (math.isfinite(lam) and lam >= 0.0):
            raise InvalidParameter(f"RVF lambda = {lam!r}: expected a finite number >= 0")
        if not (math.isfinite(h) and h > 0.0):
            raise InvalidParameter(f"RVF h = {h!r}: expected a finite number > 0")
        if names is None:
            names = [f"agent{m + 1}" for m in range(n_agents)]
        if len(names) != n_agents:
            raise InvalidParameter(f"names = {list(names)!r}: expected {n_agents} names")
        self.agent = int(agent)
        self.lam = float(lam)
        self.inv_h = 1.0 / float(h)
        self.others: tuple[int, ...] = tuple(j for j in range(n_agents) if j != agent)
        members: list[tuple[int, ...]] = []
        complements: list[tuple[int, ...]] = []
        for level in range(1, len(self.others) + 1):
            first = len(members)
            level_members = list(combinations(range(len(self.others)), level))
            ids = range(first, first + len(level_members))
            members.extend(level_members)
            complements.extend(tuple(r for r in ids if r != own) for own in ids)
        self.members: tuple[tuple[int, ...], ...] = tuple(members)
        self.complements: tuple[tuple[int, ...], ...] = tuple(complements)
        own = names[agent]
        self.names: tuple[str, ...] = tuple(
            f"relation {own}:{{{','.join(names[self.others[m]] for m in rel)}}}"
            for rel in self.members
        )
        self.kernel_args = dynamic_layout.relation_data(
            self.lam, self.inv_h, len(self.others), self.members
        )

    @property
    def n_relations(self) -> int:
        """Number of relations, :math:`2^{N-1}-1`."""
        return len(self.members)

    def relation_factors(
        self, beta: Sequence[float], beta_dx: Sequence[float], beta_dy: Sequence[float]
    ) -> tuple[list[float], list[float], list[float], list[float]]:
        r"""The factors :math:`g_R`, their logs and gradients from the pair factors (§C.2).

        Args:
            beta: :math:`\beta_{ij}` for ``j`` in :attr:`others`, each > 0 (not checked here).
            beta_dx: :math:`\partial\beta_{ij}/\partial x_i` = :math:`2(x_i-x_j)`.
            beta_dy: :math:`\partial\beta_{ij}/\partial y_i`.

        Returns:
            ``(g, log_g, g_dx, g_dy)``, one entry per relation.
        """
        n_others = len(self.others)
        work = dynamic_layout.work_space(n_others, len(self.members))
        row = dynamic_layout.PAIR_ROW
        work[row, :n_others] = beta[:n_others]
        work[row + 1, :n_others] = beta_dx[:n_others]
        work[row + 2, :n_others] = beta_dy[:n_others]
        count = rvf_kernel.relation_factors(self.kernel_args, work) + 2
        row = dynamic_layout.FACTOR_ROW
        g, log_g, gx, gy = work[row : row + 4, 2:count].tolist()
        return g, log_g, gx, gy

    def value_and_gradient(
        self, positions: NDArray, radii: NDArray, pair_names: Sequence[str] | None = None
    ) -> tuple[float, FloatArray]:
        r""":math:`G_i` and :math:`\nabla_{q_i}G_i` at ``positions`` (N, 2) [m], radii (N,) [m].

        Raises:
            ConstraintViolation: a pair with :math:`\beta_{ij}\le 0` (collision), named.
        """
        pos = np.asarray(positions, dtype=float)
        rad = np.asarray(radii, dtype=float).tolist()
        contact = np.array([(rad[self.agent] + rad[j]) ** 2 for j in self.others])
        grad = np.empty(2)
        status, m, value, big_g = rvf_kernel.rvf_value(
            self.agent, pos, contact, self.kernel_args, grad
        )
        if status != dynamic_layout.OK:
            j = self.others[m]
            name = pair_names[m] if pair_names is not None else f"collision {self.agent}-{j}"
            raise ConstraintViolation(name, value)
        return big_g, grad
