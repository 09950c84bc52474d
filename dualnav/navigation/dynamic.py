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
:math:`\beta_{ij}`); the result equals :func:`dualnav.navigation.core.navigation_function`
on the same factors. The arithmetic of :math:`\phi_i`, :math:`G_i` and law (6) is compiled in
:mod:`dualnav.navigation.dynamic_kernel` (with :mod:`dualnav.navigation.rvf_kernel` for the
factors of :math:`G_i`), its only implementation; this module keeps the checks, the names and
the messages.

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
from dualnav.navigation import dynamic_kernel, dynamic_layout
from dualnav.navigation.core import NavigationValue
from dualnav.navigation.dynamic_params import (
    DynamicControl,
    DynamicParams,
    ThetaNhRate,
    cooperation,
    make_control,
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
_FLOAT = np.dtype(np.float64)
_empty = np.empty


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
        others = [rvf.others for rvf in self._rvf]
        self._pair_names = [
            [f"collision {names[i]}-{names[j]}" for j in others[i]] for i in range(n)
        ]
        self._factor_count = (
            self._rvf[0].n_relations if params.obstacle_function == "rvf" else n - 1
        )
        p = params
        scalars = (
            p.k,
            p.X,
            p.Y,
            math.log(p.X),
            p.eps_nh,
            p.workspace_radius**2,
            p.M,
            p.g,
            p.Kv,
            p.Ktheta,
            float(p.reading == "R0"),
            float(p.obstacle_function == "rvf"),
        )
        self.kernel_args = dynamic_layout.law_data(
            scalars,
            [(g[0], g[1], g[2], math.cos(g[2]), math.sin(g[2])) for g in goals.tolist()],
            [[(rad[i] + rad[j]) ** 2 for j in others[i]] for i in range(n)],
            self._rvf[0].kernel_args,
        )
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

    def _positions(self, positions: ArrayLike, width: int) -> FloatArray:
        """``positions`` as a float array of shape ``(N, >= width)`` (the kernels check NaN)."""
        if type(positions) is np.ndarray and positions.dtype == _FLOAT:
            arr = positions
        else:
            arr = np.asarray(positions, dtype=float)
        if arr.ndim != 2 or arr.shape[0] != len(self.names) or arr.shape[1] < width:
            raise InvalidParameter(
                f"states shape {arr.shape}: expected ({len(self.names)}, {width})"
            )
        return arr

    def _raise(
        self, status: int, i: int, m: int, value: float, pos: FloatArray, detail: bool = True
    ) -> None:
        """Raise what a :mod:`~dualnav.navigation.dynamic_kernel` function reported.

        Args:
            status: its status (``POSITION``, ``STATE``, ``WORKSPACE`` or ``COLLISION``).
            i: the agent evaluated.
            m: the agent (``POSITION``) or the other agent's position in the pairs of ``i``
                (``COLLISION``).
            value: the violated factor's value (``WORKSPACE``, ``COLLISION``).
            pos: the positions or states it was given, shape ``(N, >= 2)``.
            detail: whether a workspace violation tells :math:`|q_i|`.

        Raises:
            InvalidParameter: a position (or, from :meth:`control`, a state) is not finite.
            ConstraintViolation: a collision (naming the pair) or outside the workspace.
        """
        if status == dynamic_layout.POSITION:
            row = pos[m].tolist()
            raise InvalidParameter(
                f"position of agent {self.names[m]} = {row[:2]}: expected 2 finite numbers [m]"
            )
        xi, yi = pos[i, 0], pos[i, 1]
        if status == dynamic_layout.WORKSPACE:
            name = f"workspace boundary ({self.names[i]})"
            if not detail:
                raise ConstraintViolation(name, value)
            raise ConstraintViolation(name, value, f"|q| = {math.hypot(xi, yi):.6g} m")
        j = self._rvf[i].others[m]
        dx, dy = float(xi - pos[j, 0]), float(yi - pos[j, 1])
        raise ConstraintViolation(
            self._pair_names[i][m], value, f"centre distance {math.hypot(dx, dy):.6g} m"
        )

    # -- public API ------------------------------------------------------------------------

    def evaluate(self, i: int, positions: NDArray) -> NavigationValue:
        r""":math:`\phi_i` and :math:`\nabla_{q_i}\phi_i` (eq. 1, §C.2) at positions (N, 2) [m].

        Raises:
            ConstraintViolation: a collision (naming the pair) or a position outside the
                workspace.
        """
        self._check_index(i)
        pos = self._positions(positions, 2)
        grad = _empty(2)
        status, m, value, phi, log_b = dynamic_kernel.evaluate(i, pos, self.kernel_args, grad)
        if status != dynamic_layout.OK:
            self._raise(status, i, m, value, pos)
        return NavigationValue(phi, grad, log_b)

    def theta_nh(self, i: int, positions: NDArray) -> float:
        r"""Absolute :math:`\theta_{nh,i}` [rad] (§C.3); θ_d where :math:`\nabla\phi=0`.

        ``positions``: shape (N, 2) [m].
        """
        self._check_index(i)
        pos = self._positions(positions, 2)
        status, m, value, theta_nh = dynamic_kernel.theta_nh(i, pos, self.kernel_args)
        if status != dynamic_layout.OK:
            self._raise(status, i, m, value, pos)
        return theta_nh

    def control(self, i: int, states: NDArray, theta_nh_rate: float) -> DynamicControl:
        r"""Law (6) for agent ``i`` (§C.3) at states (N, 4) ``[x, y, θ, v]`` [m, m, rad, m/s].

        Only row ``i`` is read in full; of the others only ``x, y``. ``theta_nh_rate`` is
        :math:`\dot\theta_{nh,i}` [rad/s] from :class:`ThetaNhRate`.
        """
        if not (type(i) is int and 0 <= i < len(self.names)):
            self._check_index(i)
            i = int(i)
        arr = self._positions(states, 4)
        rate = theta_nh_rate if type(theta_nh_rate) is float else float(theta_nh_rate)
        grad = _empty(2)
        status, m, value, u, omega, phi, s_val, theta_nh, damping, drive, kz = (
            dynamic_kernel.control(i, arr, rate, self.kernel_args, grad)
        )
        if status != dynamic_layout.OK:
            if status == dynamic_layout.STATE:
                row = arr[i].tolist()
                raise InvalidParameter(
                    f"agent {self.names[i]}: theta = {row[2]!r}, v = {row[3]!r}, theta_nh_rate = "
                    f"{theta_nh_rate!r}: expected finite values"
                )
            self._raise(status, i, m, value, arr)
        return make_control(u, omega, phi, grad, s_val, theta_nh, damping, drive, kz)

    def obstacle_value(self, i: int, positions: NDArray) -> tuple[float, FloatArray]:
        r""":math:`G_i` and :math:`\nabla_{q_i}G_i` (RVF or product, §C.2) at positions (N, 2)."""
        self._check_index(i)
        pos = self._positions(positions, 2)
        grad = _empty(2)
        status, m, value, big_g = dynamic_kernel.obstacle_value(i, pos, self.kernel_args, grad)
        if status != dynamic_layout.OK:
            self._raise(status, i, m, value, pos)
        return big_g, grad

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
        out = _empty(2 + self._factor_count)
        status, m, value = dynamic_kernel.factors(i, pos, self.kernel_args, out)
        if status != dynamic_layout.OK:
            self._raise(status, i, m, value, pos, detail=False)
        names = (
            self._rvf[i].names if self.params.obstacle_function == "rvf" else self._pair_names[i]
        )
        return list(
            zip(
                [
                    f"workspace boundary ({self.names[i]})",
                    f"pseudo-obstacle ({self.names[i]})",
                    *names,
                ],
                out.tolist(),
                strict=True,
            )
        )

    def g_at_goals(self) -> FloatArray:
        r""":math:`G_i(q_{d1},\dots,q_{dN})` for every agent, shape ``(N,)``.

        The design condition eq. (3) of §C.2 asks :math:`X < G_i(q_d)` for all ``i``.
        """
        goals = self.goals[:, :2]
        return np.array([self.obstacle_value(i, goals)[0] for i in range(self.n_agents)])
