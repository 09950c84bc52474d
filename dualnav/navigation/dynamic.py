r"""Decentralized dipolar navigation of dynamic unicycles, law (6) of [S1] (EQUATIONS.md §C).

Agent :math:`i` (a disk of radius :math:`r_i`) follows (§C.1)
:math:`\dot x_i=v_i\cos\theta_i,\ \dot y_i=v_i\sin\theta_i,\ \dot\theta_i=\omega_i,\ \dot v_i=u_i`
under the navigation function of eq. (1) (§C.2)

.. math::

    \phi_i=\frac{\gamma_{di}+f_i}{\big((\gamma_{di}+f_i)^k+H_{nh,i}\,G_i\,\beta_{0i}\big)^{1/k}},
    \quad \gamma_{di}=\|q_i-q_{di}\|^2,\quad \beta_{0i}=R_w^2-\|q_i\|^2,

    H_{nh,i}=\varepsilon_{nh}+\big((q_i-q_{di})\cdot n_{di}\big)^2 \ (\text{no } h),\qquad
    f_i(G_i)=Y\big(1-3t^2+2t^3\big),\ t=G_i/X \ (G_i\le X),\ 0 \text{ otherwise},

with :math:`G_i` the relation verification function (:mod:`dualnav.navigation.rvf`) or, as
an option, :math:`\prod_j\beta_{ij}`. The value and gradient follow the log-domain form of
§0 with the factors :math:`\{\beta_{0i}, H_{nh,i}, g_R\ \forall R\}` (or the pair
:math:`\beta_{ij}`), evaluated on scalars for speed; the result equals
:func:`dualnav.navigation.core.navigation_function` on the same factors.

Law (6) (§C.3), with :math:`S_i=\nabla\phi_i\cdot[\cos\theta_i,\sin\theta_i]`,
:math:`K_{zi}=\|\nabla\phi_i\|^2+\|q_i-q_{di}\|^2`, :math:`a_i=|S_i|+M_i+g_i`:

.. math::

    \text{R1 (default)}:\ u_i=-a_i v_i-K_vK_{zi}\operatorname{sgn}(S_i),\qquad
    \text{R0 (the text)}:\ u_i=-a_i v_i-K_vK_{zi}\operatorname{sgn}(v_i),

    \omega_i=-K_\theta\langle\theta_i-\theta_{nh,i}\rangle+\dot\theta_{nh,i},\qquad
    \theta_{nh,i}=\operatorname{atan2}(s_i\phi_y,\ s_i\phi_x),\quad
    s_i=\operatorname{sgn}\big((q_i-q_{di})\cdot n_{di}\big),

where :math:`\theta_{nh}` is absolute (``= θ_d`` where :math:`\nabla\phi=0`), so that
:math:`\langle\theta_i-\theta_{nh}\rangle=\langle\theta_i-\theta_{di}-\theta^{rel}_{nh}\rangle`,
and :math:`\dot\theta_{nh}` is a backward difference (:class:`ThetaNhRate`). R0 stops every
vehicle (§C.3); at :math:`v_i=0` its sgn is set-valued, which the integrator must honour.
Decentralized: agent ``i`` reads its own state, its goal and the others' positions only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter
from dualnav.navigation.core import NavigationValue, sgn, wrap_angle
from dualnav.navigation.dynamic_params import (
    DynamicControl,
    DynamicParams,
    ThetaNhRate,
    cooperation,
)
from dualnav.navigation.rvf import RelationVerification

__all__ = [
    "DynamicControl",
    "DynamicNavigation",
    "DynamicParams",
    "ThetaNhRate",
    "cooperation",
]

FloatArray = NDArray[np.float64]


class DynamicNavigation:
    r"""The navigation functions :math:`\phi_i` and law (6) of N dynamic unicycles (§C).

    Args:
        params: the law's parameters.
        goals: destinations :math:`[x_{di},y_{di},\theta_{di}]` [m, m, rad], shape ``(N, 3)``.
        radii: agent radii :math:`r_i` [m], >= 0, shape ``(N,)``.
        names: agent names used in factor names and errors (default ``"agent1"``...).
    """

    def __init__(
        self,
        params: DynamicParams,
        goals: ArrayLike,
        radii: ArrayLike,
        names: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(params, DynamicParams):
            raise InvalidParameter(f"params = {params!r}: expected a DynamicParams")
        goals = np.array(goals, dtype=float)
        if goals.ndim != 2 or goals.shape[1] != 3 or goals.shape[0] < 1:
            raise InvalidParameter(f"goals shape {goals.shape}: expected (N, 3) [x, y, theta]")
        n = goals.shape[0]
        radii = np.array(radii, dtype=float).reshape(-1)
        if radii.shape != (n,) or not np.all(np.isfinite(radii)) or np.any(radii < 0.0):
            raise InvalidParameter(f"radii = {radii.tolist()}: expected {n} finite values >= 0 [m]")
        if not np.all(np.isfinite(goals)):
            raise InvalidParameter(f"goals = {goals.tolist()}: expected finite values")
        names = [f"agent{m + 1}" for m in range(n)] if names is None else [str(s) for s in names]
        if len(names) != n or len(set(names)) != n:
            raise InvalidParameter(f"names = {names!r}: expected {n} distinct names")
        goals.setflags(write=False)
        radii.setflags(write=False)
        self.params = params
        self.goals = goals
        self.radii = radii
        self.names: tuple[str, ...] = tuple(names)
        self._rvf = [RelationVerification(n, i, params.lam, params.h, names) for i in range(n)]
        rad = radii.tolist()
        self._others = [rvf.others for rvf in self._rvf]
        self._contact = [[(rad[i] + rad[j]) ** 2 for j in self._others[i]] for i in range(n)]
        self._pair_names = [
            [f"collision {names[i]}-{names[j]}" for j in self._others[i]] for i in range(n)
        ]
        self._goal = [(g[0], g[1], g[2], math.cos(g[2]), math.sin(g[2])) for g in goals.tolist()]
        self._use_rvf = params.obstacle_function == "rvf"
        self._r0 = params.reading == "R0"
        self._log_x = math.log(params.X)
        self._warn_cooperation_at_goals()

    def _warn_cooperation_at_goals(self) -> None:
        r"""Warn when eq. (3) fails: ``X`` not below :math:`G_i` at the destinations (§C.2).

        Then :math:`f_i \ne 0` at the goals, and an agent sitting on its goal is pushed
        off it. Goals that overlap are left to the scenario's own checks.
        """
        if self.n_agents < 2:
            return
        try:
            values = self.g_at_goals()
        except ConstraintViolation:
            return
        i = int(np.argmin(values))
        if values[i] <= self.params.X:
            warnings.warn(
                f"dynamic law: X = {self.params.X:g} is not below G_i at the destinations "
                f"(agent {self.names[i]!r}: G = {values[i]:.3g}); eq. (3) of §C.2 asks "
                "X < G_i(q_d), else the cooperation term stays active at the goals",
                DualnavWarning,
                stacklevel=3,
            )

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return len(self.names)

    # -- internals -------------------------------------------------------------------------

    def _check_index(self, i: int) -> None:
        if (
            isinstance(i, bool)
            or not isinstance(i, (int, np.integer))
            or not 0 <= i < len(self.names)
        ):
            raise InvalidParameter(
                f"agent index {i!r}: expected an int with 0 <= i < {len(self.names)}"
            )

    def _positions(self, positions: ArrayLike, width: int) -> list[list[float]]:
        arr = np.asarray(positions, dtype=float)
        if arr.ndim != 2 or arr.shape[0] != len(self.names) or arr.shape[1] < width:
            raise InvalidParameter(
                f"states shape {arr.shape}: expected ({len(self.names)}, {width})"
            )
        rows = arr.tolist()
        for row, name in zip(rows, self.names, strict=True):
            # A NaN position must not reach the factors, where it would read as a collision.
            if not (math.isfinite(row[0]) and math.isfinite(row[1])):
                raise InvalidParameter(
                    f"position of agent {name} = {row[:2]}: expected 2 finite numbers [m]"
                )
        return rows

    def _obstacle_terms(
        self, i: int, pos: list[list[float]]
    ) -> tuple[list[float], list[float], list[float], list[float]]:
        """Factors of :math:`G_i` (g_R or β_ij), their logs and gradients; checks collisions."""
        xi, yi = pos[i][0], pos[i][1]
        beta, bdx, bdy = [], [], []
        for m, j in enumerate(self._others[i]):
            dx, dy = xi - pos[j][0], yi - pos[j][1]
            value = dx * dx + dy * dy - self._contact[i][m]
            if not value > 0.0:
                raise ConstraintViolation(
                    self._pair_names[i][m], value, f"centre distance {math.hypot(dx, dy):.6g} m"
                )
            beta.append(value)
            bdx.append(2.0 * dx)
            bdy.append(2.0 * dy)
        if self._use_rvf:
            return self._rvf[i].relation_factors(beta, bdx, bdy)
        return beta, [math.log(b) for b in beta], bdx, bdy

    def _phi(self, i: int, pos: list[list[float]]) -> tuple[float, float, float, float]:
        r""":math:`(\phi_i, \phi_x, \phi_y, \ln B)` by the §0 log-domain formula."""
        p = self.params
        xi, yi = pos[i][0], pos[i][1]
        xd, yd, _, cd, sd = self._goal[i]
        beta0 = p.workspace_radius**2 - xi * xi - yi * yi
        if not beta0 > 0.0:
            raise ConstraintViolation(
                f"workspace boundary ({self.names[i]})", beta0, f"|q| = {math.hypot(xi, yi):.6g} m"
            )
        g, log_g, gx, gy = self._obstacle_terms(i, pos)
        ex, ey = xi - xd, yi - yd
        eta = ex * cd + ey * sd
        big_h = p.eps_nh + eta * eta
        nx, ny = 2.0 * ex, 2.0 * ey
        log_gi = math.fsum(log_g)
        if log_gi <= self._log_x:  # f active: N gains f(G), grad N gains f'(G) G grad ln G
            t = math.exp(log_gi) / p.X
            f = p.Y * (1.0 + t * t * (2.0 * t - 3.0))
            fg = 6.0 * p.Y * t * t * (t - 1.0)  # f'(G) * G
            nx += fg * sum(a / b for a, b in zip(gx, g, strict=True))
            ny += fg * sum(a / b for a, b in zip(gy, g, strict=True))
        else:
            f = 0.0
        big_n = ex * ex + ey * ey + f
        log_m = [math.log(beta0), math.log(big_h), *log_g]
        dx_m = [-2.0 * xi, 2.0 * eta * cd, *gx]
        dy_m = [-2.0 * yi, 2.0 * eta * sd, *gy]
        log_b = math.fsum(log_m)
        if big_n <= 0.0:
            scale = math.exp(-log_b / p.k)
            return 0.0, scale * nx, scale * ny, log_b
        a = p.k * math.log(big_n)
        big_l = max(a, log_b) + math.log1p(math.exp(-abs(a - log_b)))
        c = math.exp(-big_l / p.k)
        one_minus_w = math.exp(log_b - big_l)
        sx = sy = 0.0
        base = log_b - big_l
        for lm, dxm, dym in zip(log_m, dx_m, dy_m, strict=True):
            w = math.exp(base - lm)
            sx += w * dxm
            sy += w * dym
        r = big_n / p.k
        # N c rounds above 1 where N^k >> B; exp((a - L)/k) is accurate there and <= 1 (§0).
        phi = math.exp((a - big_l) / p.k) if a >= log_b else big_n * c
        return phi, c * (one_minus_w * nx - r * sx), c * (one_minus_w * ny - r * sy), log_b

    def _theta_nh(self, i: int, x: float, y: float, phi_x: float, phi_y: float) -> float:
        xd, yd, theta_d, cd, sd = self._goal[i]
        if phi_x == 0.0 and phi_y == 0.0:
            return theta_d
        s = sgn((x - xd) * cd + (y - yd) * sd)
        return math.atan2(s * phi_y, s * phi_x)

    # -- public API ------------------------------------------------------------------------

    def evaluate(self, i: int, positions: NDArray) -> NavigationValue:
        r""":math:`\phi_i` and :math:`\nabla_{q_i}\phi_i` (eq. 1, §C.2) at positions (N, 2) [m].

        Raises:
            ConstraintViolation: a collision (naming the pair) or a position outside the
                workspace.
        """
        self._check_index(i)
        phi, gx, gy, log_b = self._phi(i, self._positions(positions, 2))
        return NavigationValue(phi, np.array([gx, gy]), log_b)

    def theta_nh(self, i: int, positions: NDArray) -> float:
        r"""Absolute :math:`\theta_{nh,i}` [rad] (§C.3); θ_d where :math:`\nabla\phi=0`.

        ``positions``: shape (N, 2) [m].
        """
        self._check_index(i)
        pos = self._positions(positions, 2)
        _, gx, gy, _ = self._phi(i, pos)
        return self._theta_nh(i, pos[i][0], pos[i][1], gx, gy)

    def control(self, i: int, states: NDArray, theta_nh_rate: float) -> DynamicControl:
        r"""Law (6) for agent ``i`` (§C.3) at states (N, 4) ``[x, y, θ, v]`` [m, m, rad, m/s].

        Only row ``i`` is read in full; of the others only ``x, y``. ``theta_nh_rate`` is
        :math:`\dot\theta_{nh,i}` [rad/s] from :class:`ThetaNhRate`.
        """
        self._check_index(i)
        p = self.params
        pos = self._positions(states, 4)
        x, y, theta, v = pos[i][0], pos[i][1], pos[i][2], pos[i][3]
        if not (math.isfinite(theta) and math.isfinite(v) and math.isfinite(theta_nh_rate)):
            raise InvalidParameter(
                f"agent {self.names[i]}: theta = {theta!r}, v = {v!r}, theta_nh_rate = "
                f"{theta_nh_rate!r}: expected finite values"
            )
        phi, gx, gy, _ = self._phi(i, pos)
        s_val = gx * math.cos(theta) + gy * math.sin(theta)
        xd, yd = self._goal[i][0], self._goal[i][1]
        kz = gx * gx + gy * gy + (x - xd) ** 2 + (y - yd) ** 2
        damping = abs(s_val) + p.M + p.g
        drive = -p.Kv * kz * sgn(v if self._r0 else s_val) + 0.0  # no -0.0
        theta_nh = self._theta_nh(i, x, y, gx, gy)
        omega = -p.Ktheta * wrap_angle(theta - theta_nh) + theta_nh_rate
        return DynamicControl(
            u=-damping * v + drive + 0.0,
            omega=omega,
            phi=phi,
            gradient=np.array([gx, gy]),
            S=s_val,
            theta_nh=theta_nh,
            damping=damping,
            drive=drive,
            Kz=kz,
        )

    def obstacle_value(self, i: int, positions: NDArray) -> tuple[float, FloatArray]:
        r""":math:`G_i` and :math:`\nabla_{q_i}G_i` (RVF or product, §C.2) at positions (N, 2)."""
        self._check_index(i)
        g, log_g, gx, gy = self._obstacle_terms(i, self._positions(positions, 2))
        big_g = math.exp(math.fsum(log_g))
        grad = [
            sum(a / b for a, b in zip(gx, g, strict=True)),
            sum(a / b for a, b in zip(gy, g, strict=True)),
        ]
        return big_g, big_g * np.array(grad)

    def factors(self, i: int, positions: NDArray) -> list[tuple[str, float]]:
        r"""The named factors of :math:`B=\beta_{0i}H_{nh,i}G_i` (§C.2) at positions (N, 2).

        In order: ``"workspace boundary (NAME)"``, ``"pseudo-obstacle (NAME)"``, then the
        relations ``"relation NAME:{A,B}"`` (RVF) or the pairs ``"collision NAME-A"``
        (product). Their product is :math:`B`; they are the factors of §0.

        Raises:
            ConstraintViolation: a collision (naming the pair) or outside the workspace.
        """
        self._check_index(i)
        pos = self._positions(positions, 2)
        xi, yi = pos[i][0], pos[i][1]
        xd, yd, _, cd, sd = self._goal[i]
        beta0 = self.params.workspace_radius**2 - xi * xi - yi * yi
        if not beta0 > 0.0:
            raise ConstraintViolation(f"workspace boundary ({self.names[i]})", beta0)
        eta = (xi - xd) * cd + (yi - yd) * sd
        g = self._obstacle_terms(i, pos)[0]
        names = self._rvf[i].names if self._use_rvf else self._pair_names[i]
        return [
            (f"workspace boundary ({self.names[i]})", beta0),
            (f"pseudo-obstacle ({self.names[i]})", self.params.eps_nh + eta * eta),
            *zip(names, g, strict=True),
        ]

    def g_at_goals(self) -> FloatArray:
        r""":math:`G_i(q_{d1},\dots,q_{dN})` for every agent, shape ``(N,)``.

        The design condition eq. (3) of §C.2 asks :math:`X < G_i(q_d)` for all ``i``.
        """
        goals = self.goals[:, :2]
        return np.array([self.obstacle_value(i, goals)[0] for i in range(self.n_agents)])
