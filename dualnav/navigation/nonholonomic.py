r"""Decentralized dipolar navigation for kinematic unicycles, law (7) (EQUATIONS.md §A).

Each agent :math:`i` with pose :math:`p_i=[x_i,y_i,\theta_i]` follows (§A.1)
:math:`\dot x_i=u_i\cos\theta_i,\ \dot y_i=u_i\sin\theta_i,\ \dot\theta_i=\omega_i` under

.. math::

    \phi_i = \frac{\gamma_i}{(\gamma_i^k + H_{nh,i}\,G_i)^{1/k}}              \quad (§A.6),

    \gamma_i = \|p_i - p_{di}\|_\lambda^2
        + K_c \sum_{f \text{ follows } i} \|p_{df}(p_i) - p_f\|_\lambda^2       \quad (§A.2, §A.3),

    H_{nh,i} = \varepsilon_{nh} + h\,\eta_i^2,\quad
        \eta_i = (q_i - q_{di})\cdot n_{di}                                      \quad (§A.4),

    G_i = \prod_{j\ne i}\big(\|q_i-q_j\|^2-(r_i+r_j)^2\big)
          \prod_o\big(\|q_i-c_o\|^2-(r_o+r_i)^2\big)                           \quad (§A.5),

with :math:`\|p\|_\lambda^2 = x^2+y^2+\lambda\langle\theta\rangle^2`. ``p_di`` is a static goal or,
for a follower, :math:`p_{df}(p_l)=M p_l+b` (:class:`Formation`). The value and gradient come
from the log-domain form of §0; law (7) and its singular-point rules are in
:meth:`NonholonomicNavigation.control`.

Decentralized: agent ``i`` reads its own pose, the other agents' positions, its leader's pose
(a follower, to form its goal) and its followers' poses (the :math:`K_c` terms).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter
from dualnav.navigation.core import NavigationValue, navigation_function
from dualnav.navigation.formation import Formation, check_formation_chains
from dualnav.navigation.nonholonomic_params import NonholonomicControl, NonholonomicParams
from dualnav.navigation.obstacles import CircleObstacle

__all__ = ["Formation", "NonholonomicControl", "NonholonomicNavigation", "NonholonomicParams"]

FloatArray = NDArray[np.float64]
_TWO_PI = 2.0 * math.pi
# TOML spells λ "lambda", a Python keyword (SCENARIOS.md §1).
_TOML_KEYS = {"lambda": "lam"}


def _wrap(angle: float) -> float:
    wrapped = math.remainder(angle, _TWO_PI)
    return math.pi if wrapped == -math.pi else wrapped


class NonholonomicNavigation:
    r"""The navigation functions :math:`\phi_i` and law (7) of N unicycles (EQUATIONS.md §A).

    Args:
        params: the law's parameters.
        goals: per agent a static goal :math:`p_{di}=[x,y,\theta]` (shape ``(3,)``) or None.
        formations: per agent a :class:`Formation` (its moving goal) or None; exactly one of
            ``goals[i]``, ``formations[i]`` is given. Every agent followed by ``f`` carries
            the :math:`K_c` term of ``f`` (§A.3); formation chains must not form a cycle.
        obstacles: circular obstacles, in every agent's :math:`G_i` (§A.5).
        radii: agent radii :math:`r_i` [m], >= 0 (default 0, the seed's point agents).
        names: agent names used in error messages (default ``"agent i"``).

    Raises:
        InvalidParameter: a goal, formation, radius or name is malformed.
    """

    def __init__(
        self,
        params: NonholonomicParams,
        goals: Sequence[ArrayLike | None],
        formations: Sequence[Formation | None],
        obstacles: Sequence[CircleObstacle] = (),
        radii: Sequence[float] | None = None,
        names: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(params, NonholonomicParams):
            raise InvalidParameter(f"params = {params!r}: expected a NonholonomicParams")
        n = len(goals)
        if n < 1 or len(formations) != n:
            raise InvalidParameter(
                f"{n} goals and {len(formations)} formations: expected one entry per agent "
                "(at least one agent)"
            )
        self._names = _check_names(names, n)
        self._radii = _check_radii(radii, n, self._names)
        self.params = params
        self._goals: list[tuple[float, float, float] | None] = []
        self._formations: list[Formation | None] = list(formations)
        for i, (goal, form) in enumerate(zip(goals, formations, strict=True)):
            who = f"agent '{self._names[i]}'"
            if (goal is None) == (form is None):
                got = (
                    "neither a goal nor a formation"
                    if goal is None
                    else (f"both goal = {np.asarray(goal).tolist()} and a formation")
                )
                raise InvalidParameter(
                    f"{who}: got {got}: expected exactly one of a static goal [x, y, theta] "
                    "or a Formation"
                )
            if goal is not None:
                g = np.asarray(goal, dtype=float)
                if g.shape != (3,) or not np.all(np.isfinite(g)):
                    raise InvalidParameter(
                        f"{who}: goal = {g.tolist()}: expected 3 finite numbers [x, y, theta]"
                    )
                self._goals.append((float(g[0]), float(g[1]), float(g[2])))
                continue
            if not isinstance(form, Formation):
                raise InvalidParameter(f"{who}: formation = {form!r}: expected a Formation")
            if form.leader >= n or form.leader == i:
                raise InvalidParameter(
                    f"{who}: formation leader = {form.leader}: expected the index of another "
                    f"agent (0..{n - 1}, not {i})"
                )
            self._goals.append(None)
        check_formation_chains(self._formations, self._names)
        # followers[l]: (f, formation, M as rows) for every f following l (§A.3).
        self._followers: list[list[tuple[int, Formation, list[list[float]]]]] = [
            [] for _ in range(n)
        ]
        for f, form in enumerate(self._formations):
            if form is not None:
                self._followers[form.leader].append((f, form, form.matrix.tolist()))
        self._obstacles = tuple(obstacles)
        for o, obs in enumerate(self._obstacles):
            if not isinstance(obs, CircleObstacle):
                raise InvalidParameter(f"obstacle {o} = {obs!r}: expected a CircleObstacle")
        _warn_small_k(params.k, n, len(self._obstacles))
        # Per agent: factor names, then (j, (r_i + r_j)^2) and (cx, cy, (r_o + r_i)^2).
        self._factor_names: list[list[str]] = []
        self._pairs: list[list[tuple[int, float]]] = []
        self._obs: list[list[tuple[float, float, float]]] = []
        for i, name in enumerate(self._names):
            others = [j for j in range(n) if j != i]
            self._factor_names.append(
                [f"pseudo-obstacle H of agent '{name}'"]
                + [f"agent pair '{name}'-'{self._names[j]}'" for j in others]
                + [
                    f"obstacle {o} (center ({obs.center[0]:g}, {obs.center[1]:g}), radius "
                    f"{obs.radius:g}) for agent '{name}'"
                    for o, obs in enumerate(self._obstacles)
                ]
            )
            self._pairs.append([(j, (self._radii[i] + self._radii[j]) ** 2) for j in others])
            self._obs.append(
                [
                    (float(obs.center[0]), float(obs.center[1]), (obs.radius + self._radii[i]) ** 2)
                    for obs in self._obstacles
                ]
            )

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return len(self._names)

    @property
    def names(self) -> tuple[str, ...]:
        """Agent names, in index order."""
        return self._names

    # -- public evaluation -------------------------------------------------------------------

    def goal(self, i: int, poses: ArrayLike) -> FloatArray:
        r"""Goal :math:`p_{di}` [m, m, rad] of agent ``i``: static, or :math:`M p_l + b` (§A.3).

        Args:
            i: agent index.
            poses: all poses :math:`[x, y, \theta]`, shape ``(N, 3)``.

        Returns:
            :math:`[x_d, y_d, \theta_d]`, shape ``(3,)``.
        """
        i, table = self._index(i), self._table(poses)
        return np.array(self._goal_of(i, table))

    def goal_term(self, i: int, poses: ArrayLike) -> tuple[float, FloatArray]:
        r""":math:`\gamma_i` and its gradient wrt :math:`(x_i,y_i,\theta_i)`, shape ``(3,)`` (§A.3).

        With ``diff_c_through_q`` the leader's :math:`K_c` terms are differentiated through
        :math:`p_{df}(p_l)`, :math:`2K_cM_f^T\Lambda\langle p_{df}-p_f\rangle`; otherwise
        :math:`c_{lf}=p_l-p_{df}` is frozen, :math:`2K_c\Lambda\langle p_{df}-p_f\rangle` (§A.3).
        """
        i, table = self._index(i), self._table(poses)
        gamma, dx, dy, dth = self._goal_parts(i, table)[:4]
        return gamma, np.array([dx, dy, dth])

    def factors(self, i: int, poses: ArrayLike) -> list[tuple[str, float]]:
        r"""The named factors of :math:`B=H_{nh,i}G_i` (§A.4, §A.5); never raises on a value <= 0.

        Order: the pseudo-obstacle, each other agent (index order), each obstacle.
        """
        i, table = self._index(i), self._table(poses)
        values = self._factor_parts(i, table, self._goal_of(i, table), check=False)[0]
        return list(zip(self._factor_names[i], values, strict=True))

    def evaluate(self, i: int, poses: ArrayLike) -> NavigationValue:
        r""":math:`\phi_i` and its gradient wrt :math:`(x_i,y_i,\theta_i)`, via §0 (§A.6).

        The θ component comes from :math:`\gamma_i` only; :math:`H` and :math:`G` do not depend on
        :math:`\theta_i` (a moving goal depends on the leader, not on the agent's own state).

        Raises:
            ConstraintViolation: a factor is <= 0 (names the agent pair or obstacle).
        """
        i, table = self._index(i), self._table(poses)
        gamma, dx, dy, dth, goal = self._goal_parts(i, table)
        values, gxs, gys, _ = self._factor_parts(i, table, goal, check=True)
        grads = [np.array([gx, gy, 0.0]) for gx, gy in zip(gxs, gys, strict=True)]
        return navigation_function(
            gamma, np.array([dx, dy, dth]), values, grads, self.params.k, self._factor_names[i]
        )

    def control(self, i: int, poses: ArrayLike) -> NonholonomicControl:
        r"""Law (7) for agent ``i`` (EQUATIONS.md §A.7, singular points §A.8).

        .. math::

            S_i=\phi_x\cos\theta_i+\phi_y\sin\theta_i,\quad
            Z_i=K_u(\phi_x^2+\phi_y^2)+K_z\|q_i-q_{di}\|^2,\quad
            u_i=-\operatorname{sgn}(S_i)Z_i,

            \theta_{nh}=\operatorname{atan2}(s\phi_y, s\phi_x),\ s=\operatorname{sgn}(\eta_i),\quad
            \omega_i=\begin{cases}K_\omega\langle\theta_{nh}-\theta_i\rangle & \Delta_i<0\\
            -K_\omega\phi_\theta & \Delta_i\ge0\end{cases}

        with :math:`\operatorname{sgn}(0)=+1` and :math:`\theta_{nh}:=\theta_i` where
        :math:`\nabla_q\phi_i=0`.

        Raises:
            ConstraintViolation: a factor is <= 0 (collision).
        """
        i, table = self._index(i), self._table(poses)
        u, omega, phi, gx, gy, gth, s_val, delta, theta_nh, branch = self._law(i, table)
        return NonholonomicControl(
            u, omega, phi, np.array([gx, gy, gth]), s_val, delta, theta_nh, branch
        )

    def controls(self, poses: ArrayLike) -> FloatArray:
        """Law (7) for every agent: rows ``[u_i [m/s], omega_i [rad/s]]``, shape ``(N, 2)``."""
        table = self._table(poses)
        return np.array([self._law(i, table)[:2] for i in range(len(self._names))])

    # -- scalar kernels (math on Python floats: this runs at 1 kHz and in long simulations) --

    def _law(self, i: int, table: list[list[float]]) -> tuple[Any, ...]:
        p = self.params
        phi, gx, gy, gth, ex, ey, eta = self._kernel(i, table)
        theta = table[i][2]
        s_val = gx * math.cos(theta) + gy * math.sin(theta)
        z_val = p.Ku * (gx * gx + gy * gy) + p.Kz * (ex * ex + ey * ey)
        u = -z_val if s_val >= 0.0 else z_val
        if gx == 0.0 and gy == 0.0:
            theta_nh = theta  # §A.8: undefined, keep the heading
        else:
            sign = 1.0 if eta >= 0.0 else -1.0
            theta_nh = math.atan2(sign * gy, sign * gx)
        err = _wrap(theta_nh - theta)
        delta = p.Komega * gth * err - abs(s_val) * z_val
        if delta < 0.0:
            return u, p.Komega * err, phi, gx, gy, gth, s_val, delta, theta_nh, "track"
        return u, -p.Komega * gth, phi, gx, gy, gth, s_val, delta, theta_nh, "descend"

    def _kernel(self, i: int, table: list[list[float]]) -> tuple[float, ...]:
        """§0 on scalars: ``(phi, phi_x, phi_y, phi_theta, x - x_d, y - y_d, eta)``."""
        k = self.params.k
        gamma, dgx, dgy, dgth, goal = self._goal_parts(i, table)
        logs, gxs, gys, eta = self._factor_parts(i, table, goal, check=True, logs=True)
        ex, ey = table[i][0] - goal[0], table[i][1] - goal[1]
        log_b = math.fsum(logs)
        if gamma <= 0.0:  # at the goal: phi = 0, grad = B^(-1/k) grad gamma (§0)
            scale = math.exp(-log_b / k)
            return 0.0, scale * dgx, scale * dgy, scale * dgth, ex, ey, eta
        a = k * math.log(gamma)
        big_l = max(a, log_b) + math.log1p(math.exp(-abs(a - log_b)))
        c = math.exp(-big_l / k)
        one_minus_w = math.exp(log_b - big_l)
        sx = sy = 0.0
        for log_bm, gbx, gby in zip(logs, gxs, gys, strict=True):
            weight = math.exp(log_b - log_bm - big_l)
            sx += weight * gbx
            sy += weight * gby
        t = gamma / k
        # phi = gamma c loses |ln gamma| ulps and can exceed 1 by 1e-14 where gamma^k >> B; there
        # phi = exp((a - L)/k) = (1 + B/gamma^k)^(-1/k) is accurate and <= 1 by construction.
        phi = math.exp((a - big_l) / k) if a >= log_b else gamma * c
        return (
            phi,
            c * (one_minus_w * dgx - t * sx),
            c * (one_minus_w * dgy - t * sy),
            c * one_minus_w * dgth,
            ex,
            ey,
            eta,
        )

    def _goal_of(self, i: int, table: list[list[float]]) -> tuple[float, float, float]:
        form = self._formations[i]
        if form is None:
            return self._goals[i]  # type: ignore[return-value]
        return form.goal_tuple(*table[form.leader])

    def _goal_parts(self, i: int, table: list[list[float]]) -> tuple[Any, ...]:
        r""":math:`\gamma_i`, its gradient (3 floats) and the goal (§A.3)."""
        p = self.params
        lam, kc = p.lam, p.Kc
        x, y, theta = table[i]
        goal = self._goal_of(i, table)
        ex, ey, eth = x - goal[0], y - goal[1], _wrap(theta - goal[2])
        gamma = ex * ex + ey * ey + lam * eth * eth
        dx, dy, dth = 2.0 * ex, 2.0 * ey, 2.0 * lam * eth
        for f, form, m in self._followers[i]:
            xf, yf, thf = table[f]
            xd, yd, thd = form.goal_tuple(x, y, theta)
            ax, ay, ath = xd - xf, yd - yf, _wrap(thd - thf)
            gamma += kc * (ax * ax + ay * ay + lam * ath * ath)
            lx, ly, lth = 2.0 * kc * ax, 2.0 * kc * ay, 2.0 * kc * lam * ath
            if p.diff_c_through_q:  # 2 Kc M^T Lambda <p_df(p_l) - p_f>
                dx += m[0][0] * lx + m[1][0] * ly + m[2][0] * lth
                dy += m[0][1] * lx + m[1][1] * ly + m[2][1] * lth
                dth += m[0][2] * lx + m[1][2] * ly + m[2][2] * lth
            else:  # c_lf = p_l - p_df frozen: d/dp_l ||p_l - p_f - c_lf||^2 = 2 Kc Lambda <...>
                dx, dy, dth = dx + lx, dy + ly, dth + lth
        if not math.isfinite(gamma):
            raise InvalidParameter(
                f"agent '{self._names[i]}': goal term gamma = {gamma!r} at pose {table[i]} "
                "overflowed: expected a pose at a finite, representable distance from its goal"
            )
        return gamma, dx, dy, dth, goal

    def _factor_parts(
        self,
        i: int,
        table: list[list[float]],
        goal: tuple[float, float, float],
        check: bool,
        logs: bool = False,
    ) -> tuple[list[float], list[float], list[float], float]:
        r"""Factors (or their logs) and gradients :math:`\nabla_{q_i}b_m` (§A.4, §A.5), and η."""
        p = self.params
        x, y = table[i][0], table[i][1]
        cd, sd = math.cos(goal[2]), math.sin(goal[2])
        eta = (x - goal[0]) * cd + (y - goal[1]) * sd
        values = [p.eps_nh + p.h * eta * eta]
        gxs, gys = [2.0 * p.h * eta * cd], [2.0 * p.h * eta * sd]
        for j, rr in self._pairs[i]:
            dx, dy = x - table[j][0], y - table[j][1]
            values.append(dx * dx + dy * dy - rr)
            gxs.append(2.0 * dx)
            gys.append(2.0 * dy)
        for cx, cy, rr in self._obs[i]:
            dx, dy = x - cx, y - cy
            values.append(dx * dx + dy * dy - rr)
            gxs.append(2.0 * dx)
            gys.append(2.0 * dy)
        if check or logs:
            for m, b in enumerate(values):
                if not b > 0.0:
                    raise ConstraintViolation(
                        self._factor_names[i][m],
                        b,
                        f"agent '{self._names[i]}' at ({x:.9g}, {y:.9g})",
                    )
                if logs:
                    values[m] = math.log(b)
        return values, gxs, gys, eta

    # -- input checks ------------------------------------------------------------------------

    def _index(self, i: int) -> int:
        if (
            isinstance(i, bool)
            or not isinstance(i, (int, np.integer))
            or not (0 <= i < len(self._names))
        ):
            raise InvalidParameter(
                f"agent index = {i!r}: expected an int in 0..{len(self._names) - 1}"
            )
        return int(i)

    def _table(self, poses: ArrayLike) -> list[list[float]]:
        array = np.asarray(poses, dtype=float)
        n = len(self._names)
        if array.shape != (n, 3):
            raise InvalidParameter(
                f"poses have shape {array.shape}: expected ({n}, 3) rows [x, y, theta]"
            )
        table = array.tolist()
        for row, name in zip(table, self._names, strict=True):
            if not (math.isfinite(row[0]) and math.isfinite(row[1]) and math.isfinite(row[2])):
                raise InvalidParameter(
                    f"pose of agent '{name}' = {row}: expected 3 finite numbers [x, y, theta]"
                )
        return table


def _warn_small_k(k: float, agents: int, obstacles: int) -> None:
    r"""Warn when :math:`\phi_i \not\to 1` far from the goal (§A.6, §IV).

    Far from everything, :math:`\gamma_i \sim d^2` and each of the :math:`M` factors of
    :math:`G_i` (the pseudo-obstacle, the other agents, the obstacles) grows like
    :math:`d^2`, so :math:`\phi_i \sim (1 + d^{2(M-k)})^{-1/k}`: it tends to 1 only for
    :math:`k > M`.
    """
    factors = agents + obstacles  # 1 pseudo-obstacle + (N - 1) agents + obstacles
    if k <= factors:
        warnings.warn(
            f"nonholonomic law: k = {k:g} is not above the number of factors of G_i "
            f"(M = {factors}: the pseudo-obstacle, {agents - 1} other agent(s), {obstacles} "
            f"obstacle(s)); phi then does not tend to 1 far from the goal "
            f"({'2^(-1/k)' if k == factors else '0'} instead), so a distant agent is not "
            "pulled back: use k > M (the papers use k = 80)",
            DualnavWarning,
            stacklevel=3,
        )


def _check_names(names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    if names is None:
        return tuple(f"agent {i}" for i in range(n))
    result = tuple(names)
    if len(result) != n or not all(isinstance(s, str) for s in result) or len(set(result)) != n:
        raise InvalidParameter(f"names = {names!r}: expected {n} distinct strings")
    return result


def _check_radii(radii: Sequence[float] | None, n: int, names: tuple[str, ...]) -> list[float]:
    if radii is None:
        return [0.0] * n
    values = [float(r) for r in radii]
    if len(values) != n:
        raise InvalidParameter(f"radii = {radii!r}: expected {n} values [m], one per agent")
    for r, name in zip(values, names, strict=True):
        if not (math.isfinite(r) and r >= 0.0):
            raise InvalidParameter(f"radius of agent '{name}' = {r!r}: expected finite >= 0 [m]")
    return values
