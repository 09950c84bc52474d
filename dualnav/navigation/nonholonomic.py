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
:meth:`NonholonomicNavigation.control`. The arithmetic is compiled in
:mod:`dualnav.navigation.nonholonomic_kernel` (:math:`\phi_i`) and
:mod:`dualnav.navigation.nonholonomic_law_kernel` (law (7)), its only implementation; this
module keeps the checks, the names and the messages.

Decentralized: agent ``i`` reads its own pose, the other agents' positions, its leader's pose
(a follower, to form its goal) and its followers' poses (the :math:`K_c` terms).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter
from dualnav.navigation import nonholonomic_kernel, nonholonomic_law_kernel, nonholonomic_layout
from dualnav.navigation.core import NavigationValue
from dualnav.navigation.formation import Formation, check_formation_chains
from dualnav.navigation.nonholonomic_params import (
    NonholonomicControl,
    NonholonomicParams,
    make_control,
)
from dualnav.navigation.obstacles import CircleObstacle

__all__ = ["Formation", "NonholonomicControl", "NonholonomicNavigation", "NonholonomicParams"]

FloatArray = NDArray[np.float64]
_FLOAT = np.dtype(np.float64)
_empty = np.empty
# TOML spells λ "lambda", a Python keyword (SCENARIOS.md §1).
_TOML_KEYS = {"lambda": "lam"}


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
        goals_checked: list[tuple[float, float, float] | None] = []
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
                goals_checked.append((float(g[0]), float(g[1]), float(g[2])))
                continue
            if not isinstance(form, Formation):
                raise InvalidParameter(f"{who}: formation = {form!r}: expected a Formation")
            if form.leader >= n or form.leader == i:
                raise InvalidParameter(
                    f"{who}: formation leader = {form.leader}: expected the index of another "
                    f"agent (0..{n - 1}, not {i})"
                )
            goals_checked.append(None)
        check_formation_chains(self._formations, self._names)
        self._obstacles = tuple(obstacles)
        for o, obs in enumerate(self._obstacles):
            if not isinstance(obs, CircleObstacle):
                raise InvalidParameter(f"obstacle {o} = {obs!r}: expected a CircleObstacle")
        _warn_small_k(params.k, n, len(self._obstacles))
        # Per agent the factor names: the pseudo-obstacle, each other agent, each obstacle.
        self._factor_names: list[list[str]] = []
        for i, name in enumerate(self._names):
            self._factor_names.append(
                [f"pseudo-obstacle H of agent '{name}'"]
                + [f"agent pair '{name}'-'{self._names[j]}'" for j in range(n) if j != i]
                + [
                    f"obstacle {o} (center ({obs.center[0]:g}, {obs.center[1]:g}), radius "
                    f"{obs.radius:g}) for agent '{name}'"
                    for o, obs in enumerate(self._obstacles)
                ]
            )
        self._shape = (n, 3)
        self._status = np.zeros(n, dtype=np.int64)  # commands_into's scratch
        self.kernel_args = self._kernel_args(goals_checked)

    def _kernel_args(self, goals: list[tuple[float, float, float] | None]) -> FloatArray:
        """The law's data, laid out by :mod:`~dualnav.navigation.nonholonomic_layout`.

        Args:
            goals: per agent its checked static goal, or None for a follower.
        """
        p, radii = self.params, self._radii
        scalars = (p.k, p.h, p.lam, p.Ku, p.Komega, p.Kz, p.Kc, p.eps_nh, float(p.diff_c_through_q))
        forms = self._formations
        return nonholonomic_layout.law_data(
            scalars,
            goals,
            [-1 if form is None else form.leader for form in forms],
            [
                None if form is None else [*form.matrix.ravel().tolist(), *form.offset.tolist()]
                for form in forms
            ],
            [[(r_i + r_j) ** 2 for r_j in radii] for r_i in radii],
            [(float(obs.center[0]), float(obs.center[1])) for obs in self._obstacles],
            [[(obs.radius + r_i) ** 2 for obs in self._obstacles] for r_i in radii],
        )

    @property
    def n_agents(self) -> int:
        """Number of agents N."""
        return len(self._names)

    @property
    def names(self) -> tuple[str, ...]:
        """Agent names, in index order."""
        return self._names

    # -- public evaluation (the arithmetic is the kernels') -------------------------------------

    def goal(self, i: int, poses: ArrayLike) -> FloatArray:
        r"""Goal :math:`p_{di}` [m, m, rad] of agent ``i``: static, or :math:`M p_l + b` (§A.3).

        Args:
            i: agent index.
            poses: all poses :math:`[x, y, \theta]`, shape ``(N, 3)``.

        Returns:
            :math:`[x_d, y_d, \theta_d]`, shape ``(3,)``.
        """
        i, array = self._index(i), self._poses(poses)
        out = np.empty(3)
        bad = nonholonomic_kernel.goal(i, array, self.kernel_args, out)
        if bad >= 0:
            self._raise(nonholonomic_layout.POSE, bad, -1, 0.0, array)
        return out

    def goal_term(self, i: int, poses: ArrayLike) -> tuple[float, FloatArray]:
        r""":math:`\gamma_i` and its gradient wrt :math:`(x_i,y_i,\theta_i)`, shape ``(3,)`` (§A.3).

        With ``diff_c_through_q`` the leader's :math:`K_c` terms are differentiated through
        :math:`p_{df}(p_l)`, :math:`2K_cM_f^T\Lambda\langle p_{df}-p_f\rangle`; otherwise
        :math:`c_{lf}=p_l-p_{df}` is frozen, :math:`2K_c\Lambda\langle p_{df}-p_f\rangle` (§A.3).
        """
        i, array = self._index(i), self._poses(poses)
        grad = np.empty(3)
        status, agent, gamma = nonholonomic_kernel.goal_term(i, array, self.kernel_args, grad)
        if status != nonholonomic_layout.OK:
            self._raise(status, agent, -1, gamma, array)
        return gamma, grad

    def factors(self, i: int, poses: ArrayLike) -> list[tuple[str, float]]:
        r"""The named factors of :math:`B=H_{nh,i}G_i` (§A.4, §A.5); never raises on a value <= 0.

        Order: the pseudo-obstacle, each other agent (index order), each obstacle.
        """
        i, array = self._index(i), self._poses(poses)
        names = self._factor_names[i]
        values = np.empty(len(names))
        bad = nonholonomic_kernel.factors(i, array, self.kernel_args, values)
        if bad >= 0:
            self._raise(nonholonomic_layout.POSE, bad, -1, 0.0, array)
        return list(zip(names, values.tolist(), strict=True))

    def evaluate(self, i: int, poses: ArrayLike) -> NavigationValue:
        r""":math:`\phi_i` and its gradient wrt :math:`(x_i,y_i,\theta_i)`, via §0 (§A.6).

        The θ component comes from :math:`\gamma_i` only; :math:`H` and :math:`G` do not depend on
        :math:`\theta_i` (a moving goal depends on the leader, not on the agent's own state).
        The same numbers as :meth:`control`'s ``phi`` and ``gradient``.

        Raises:
            ConstraintViolation: a factor is <= 0 (names the agent pair or obstacle).
        """
        i, array = self._index(i), self._poses(poses)
        grad = np.empty(3)
        status, agent, factor, value, phi, log_b = nonholonomic_kernel.evaluate(
            i, array, self.kernel_args, grad
        )
        if status != nonholonomic_layout.OK:
            self._raise(status, agent, factor, value, array)
        if not (math.isfinite(grad[0]) and math.isfinite(grad[1]) and math.isfinite(grad[2])):
            self._raise_overflow(i, array, f"grad phi = {grad.tolist()}")
        return NavigationValue(phi, grad, log_b)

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
        i, array = self._index(i), self._poses(poses)
        grad = _empty(3)
        status, agent, factor, value, u, omega, phi, s_val, delta, theta_nh, track = (
            nonholonomic_law_kernel.control(i, array, self.kernel_args, grad)
        )
        if status != nonholonomic_layout.OK:
            self._raise(status, agent, factor, value, array)
        if not (math.isfinite(u) and math.isfinite(omega)):
            self._raise_overflow(i, array, f"u = {u}, omega = {omega}")
        branch = "track" if track else "descend"
        return make_control(u, omega, phi, grad, s_val, delta, theta_nh, branch)

    def controls(self, poses: ArrayLike) -> FloatArray:
        """Law (7) for every agent: rows ``[u_i [m/s], omega_i [rad/s]]``, shape ``(N, 2)``."""
        array = self._poses(poses)
        out = np.empty((len(self._names), 2))
        status, agent, factor, value = nonholonomic_law_kernel.controls(
            array, self.kernel_args, out
        )
        if status != nonholonomic_layout.OK:
            self._raise(status, agent, factor, value, array)
        if not np.isfinite(out).all():
            bad = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
            self._raise_overflow(bad, array, f"u = {out[bad, 0]}, omega = {out[bad, 1]}")
        return out

    def commands_into(
        self, poses: ArrayLike, controls: FloatArray, phi: FloatArray, goals: FloatArray
    ) -> list[int]:
        r"""Law (7), :math:`\phi_i` and the goal of every agent into the arrays; the failures.

        One compiled call for a control tick (the same numbers as :meth:`control` and
        :meth:`goal`, agent by agent). An agent that cannot be evaluated keeps its rows as
        they were and is returned: :meth:`control` on it raises the reason. The outputs are
        written agent by agent: they must not share memory with ``poses``.

        Args:
            poses: all poses :math:`[x, y, \theta]`, shape ``(N, 3)``.
            controls: output, rows ``[u_i, omega_i]`` [m/s, rad/s], float ``(N, 2)``.
            phi: output, :math:`\phi_i`, float ``(N,)``.
            goals: output, :math:`p_{di}` [m, m, rad], float ``(N, 3)``.

        Returns:
            The agents not evaluated, in index order.

        Raises:
            InvalidParameter: a pose is not finite, or an output array has the wrong shape.
        """
        array = self._poses(poses)
        n = len(self._names)
        for name, out, shape in (
            ("controls", controls, (n, 2)),
            ("phi", phi, (n,)),
            ("goals", goals, (n, 3)),
        ):
            if not (
                type(out) is np.ndarray
                and out.dtype == _FLOAT
                and out.shape == shape
                and out.flags.writeable
            ):
                raise InvalidParameter(
                    f"{name}: got {type(out).__name__} {getattr(out, 'shape', '')}: expected a "
                    f"writeable float64 array of shape {shape}"
                )
        status = self._status
        bad = nonholonomic_law_kernel.commands(
            array, self.kernel_args, controls, phi, goals, status
        )
        if bad >= 0:
            self._raise(nonholonomic_layout.POSE, bad, -1, 0.0, array)
        if not status.any():
            return []
        return np.flatnonzero(status).tolist()

    # -- input checks and the kernels' errors ---------------------------------------------------

    def _index(self, i: int) -> int:
        if type(i) is int and 0 <= i < self._shape[0]:
            return i  # the common case, checked first
        if (
            isinstance(i, bool)
            or not isinstance(i, (int, np.integer))
            or not (0 <= i < len(self._names))
        ):
            raise InvalidParameter(
                f"agent index = {i!r}: expected an int in 0..{len(self._names) - 1}"
            )
        return int(i)

    def _poses(self, poses: ArrayLike) -> FloatArray:
        """``poses`` as a float array of shape ``(N, 3)`` (the kernels check finiteness)."""
        if type(poses) is np.ndarray and poses.dtype == _FLOAT:
            array = poses
        else:
            array = np.asarray(poses, dtype=float)
        if array.shape != self._shape:
            raise InvalidParameter(
                f"poses have shape {array.shape}: expected ({len(self._names)}, 3) rows "
                "[x, y, theta]"
            )
        return array

    def _raise_overflow(self, i: int, poses: FloatArray, outputs: str) -> None:
        """Raise for a law (7) whose output is not finite (B^(-1/k) beyond float range)."""
        raise InvalidParameter(
            f"agent '{self._names[i]}': law (7) at pose {poses[i].tolist()} gives {outputs}: "
            f"its obstacle function B is so small that B^(-1/k) (k = "
            f"{self.params.k}) overflows; expected factors that are not vanishingly small "
            "(or a larger k)"
        )

    def _raise(self, status: int, agent: int, factor: int, value: float, poses: FloatArray) -> None:
        r"""Raise what a compiled function (``nonholonomic_kernel``, ``_law_kernel``) reported.

        Args:
            status: its status (``POSE``, ``GOAL`` or ``FACTOR``).
            agent: the agent concerned.
            factor: for ``FACTOR``, the factor's index in the agent's factor names.
            value: :math:`\gamma_i` for ``GOAL``, the factor's value for ``FACTOR``.
            poses: the poses it was given, shape ``(N, 3)``.

        Raises:
            InvalidParameter: a pose is not finite, or :math:`\gamma_i` overflowed.
            ConstraintViolation: a factor is <= 0, named, with its value.
        """
        name, row = self._names[agent], poses[agent].tolist()
        if status == nonholonomic_layout.POSE:
            raise InvalidParameter(
                f"pose of agent '{name}' = {row}: expected 3 finite numbers [x, y, theta]"
            )
        if status == nonholonomic_layout.GOAL:
            raise InvalidParameter(
                f"agent '{name}': goal term gamma = {value!r} at pose {row} "
                "overflowed: expected a pose at a finite, representable distance from its goal"
            )
        raise ConstraintViolation(
            self._factor_names[agent][factor],
            value,
            f"agent '{name}' at ({row[0]:.9g}, {row[1]:.9g})",
        )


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
