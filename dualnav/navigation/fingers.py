r"""The finger navigation function and laws (11)/(12) of [S0] (EQUATIONS.md §B).

Finger :math:`i` is a single integrator relative to its hand (agent 0, at the origin of its own
frame with :math:`\theta_0 = 0`, §D.1). Its navigation function is eq. (4),

.. math::

    \phi_i = \frac{\gamma_i}{(\gamma_i^k + G_i)^{1/k}}, \qquad
    \gamma_i = \|q_i - q_{di}\|^2, \qquad
    G_i = \beta_{i01}\,\beta_{i02}\,\beta_{i03}\prod_{j \ne i} \sigma_{ij},

with the extended obstacle function eq. (10) (§B.3),

.. math::

    \beta_{i01} = d_{\max}^2 - \rho_i^2, \quad \beta_{i02} = \rho_i^2 - d_{\min}^2, \quad
    \beta_{i03} = d_\theta^2 - \theta_i^2 \ (\text{abs}) \ \text{or}\ d_\theta - \theta_i
    \ (\text{signed}),

:math:`\theta_i = \langle\operatorname{atan2}(y_i, x_i) - \theta_{ni}\rangle` (eq. 5),
:math:`\nabla\theta_i = [-y_i, x_i]/\rho_i^2` (§B.2), and, with a spacing :math:`s` (§B.6), the
collision factors :math:`\sigma_{ij} = \|q_i - q_j\|^2 - s^2` against the other fingertips'
measured positions. The gradient is the §0 log-domain formula over the individual factors,
evaluated on Python floats (see :func:`log_domain_phi`). Laws (11)/(12):
:math:`u_{i0} = -K\,\nabla_{q_{i0}}\phi_i`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import ConstraintViolation, InvalidParameter
from dualnav.navigation.core import NavigationValue, wrap_angle
from dualnav.navigation.sector import FingerMargins, FingerParams, Sector

FloatArray = NDArray[np.float64]

__all__ = [
    "FingerLaw",
    "FingerMargins",
    "FingerNavigation",
    "FingerParams",
    "Sector",
    "log_domain_phi",
]


def log_domain_phi(
    goal_term: float,
    goal_gradient: list[float],
    factors: Sequence[float],
    factor_gradients: Sequence[Sequence[float]],
    k: float,
) -> tuple[float, list[float], float]:
    r"""The §0 formula of :func:`dualnav.navigation.core.navigation_function` on Python floats.

    .. math::

        L = \operatorname{logaddexp}(k\ln N, \ln B), \quad c = e^{-L/k}, \quad
        \phi = N c, \quad
        \nabla\phi = c\Big[e^{\ln B - L}\nabla N
            - \frac{N}{k}\sum_m e^{\ln B - \ln b_m - L}\nabla b_m\Big],

    and :math:`\nabla\phi = B^{-1/k}\nabla N` at :math:`N = 0`. It is the same formula as the
    core's, written with ``math`` on scalars because the core's numpy operations on
    2-vectors cost about 9 µs per call with three factors, over the 1 kHz robot loop's budget.
    The caller has checked every factor ``> 0`` (with a message naming it).

    Returns:
        ``(phi, gradient, ln B)`` with the gradient as a list of floats.
    """
    logs = [math.log(b) for b in factors]
    log_b = math.fsum(logs)
    if goal_term <= 0.0:
        c = math.exp(-log_b / k)
        return 0.0, [c * g for g in goal_gradient], log_b
    a = k * math.log(goal_term)
    big_l = a + math.log1p(math.exp(log_b - a)) if a >= log_b else (
        log_b + math.log1p(math.exp(a - log_b))
    )
    c = math.exp(-big_l / k)
    one_minus_w = math.exp(log_b - big_l)
    grad = [one_minus_w * g for g in goal_gradient]
    scale = goal_term / k
    dims = range(len(grad))
    for log_bm, grad_bm in zip(logs, factor_gradients, strict=True):
        w = scale * math.exp(log_b - log_bm - big_l)  # (prod_{l != m} b_l) / (N^k + B), no /b_m
        for d in dims:
            grad[d] -= w * grad_bm[d]
    return goal_term * c, [c * g for g in grad], log_b


class FingerLaw:
    """What the planar and the 3-D finger laws share: factors, checks, law (12) (§B).

    A subclass sets ``_dim`` and supplies the angle factor of its allowed set.
    """

    _dim = 2

    def __init__(
        self,
        params: FingerParams,
        sectors: Sequence[Any],
        goals: ArrayLike,
        names: Sequence[str] | None,
        sector_type: type,
    ) -> None:
        if not isinstance(params, FingerParams):
            raise InvalidParameter(f"params = {params!r}: expected a FingerParams")
        sectors = tuple(sectors)
        if not sectors:
            raise InvalidParameter("sectors = (): expected at least one finger")
        for j, sector in enumerate(sectors):
            if not isinstance(sector, sector_type):
                raise InvalidParameter(
                    f"sectors[{j}] = {sector!r}: expected a {sector_type.__name__}"
                )
        n, dim = len(sectors), self._dim
        try:
            goals_arr = np.array(goals, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter(f"goals = {goals!r}: expected an ({n}, {dim}) array") from exc
        if goals_arr.shape != (n, dim) or not np.all(np.isfinite(goals_arr)):
            raise InvalidParameter(
                f"goals have shape {goals_arr.shape}: expected ({n}, {dim}) finite values [m], "
                "one row per sector"
            )
        if names is None:
            names = [str(j) for j in range(n)]
        names = tuple(names)
        if len(names) != n or len(set(names)) != n or not all(
            isinstance(m, str) and m for m in names
        ):
            raise InvalidParameter(
                f"names = {names!r}: expected {n} distinct non-empty strings, one per sector"
            )
        goals_arr.setflags(write=False)
        self.params = params
        self.sectors = sectors
        self.goals = goals_arr
        self.names: tuple[str, ...] = names
        self.n_fingers = n
        self._k, self._gain = params.k, params.K
        self._s2 = None if params.spacing is None else params.spacing**2
        self._goal = goals_arr.tolist()
        self._half = tuple(s.half_angle for s in sectors)
        self._half2 = tuple(s.half_angle**2 for s in sectors)
        self._dmin = tuple(s.d_min for s in sectors)
        self._dmax = tuple(s.d_max for s in sectors)
        self._dmin2 = tuple(s.d_min**2 for s in sectors)
        self._dmax2 = tuple(s.d_max**2 for s in sectors)
        self._fnames = tuple(
            (f"finger {m}: d_max", f"finger {m}: d_min", f"finger {m}: angle") for m in names
        )
        self._snames = tuple(
            tuple(f"finger {m}: spacing to finger {o}" for o in names) for m in names
        )

    # --- to be supplied by the subclass -------------------------------------------------
    def _angle_factor(
        self, i: int, r: list[float], rho2: float
    ) -> tuple[float, float, list[float]]:
        """Return ``(theta, beta_3, grad beta_3)``; a zero gradient at ``rho2 == 0``."""
        raise NotImplementedError

    def _angle_margin(self, i: int, theta: float) -> float:
        raise NotImplementedError

    def _angle_detail(self, i: int, theta: float) -> str:
        raise NotImplementedError

    # --- input checks ---------------------------------------------------------------------
    def _index(self, i: int) -> int:
        if not (isinstance(i, (int, np.integer)) and 0 <= i < self.n_fingers):
            raise InvalidParameter(
                f"finger index i = {i!r}: expected an int in [0, {self.n_fingers})"
            )
        return int(i)

    def _rows(self, positions: ArrayLike) -> list[list[float]]:
        p = np.asarray(positions, dtype=float)
        if p.shape != (self.n_fingers, self._dim):
            raise InvalidParameter(
                f"positions have shape {p.shape}: expected ({self.n_fingers}, {self._dim}) "
                "fingertip positions relative to the hand [m]"
            )
        return p.tolist()

    def _row(self, position: ArrayLike) -> list[float]:
        r = np.asarray(position, dtype=float)
        if r.shape != (self._dim,) or not np.all(np.isfinite(r)):
            raise InvalidParameter(
                f"position {position!r}: expected {self._dim} finite numbers relative to the "
                "hand [m]"
            )
        return r.tolist()

    # --- the law ---------------------------------------------------------------------------
    def _phi(self, i: int, rows: list[list[float]]) -> tuple[float, list[float], float]:
        """Check every factor of finger ``i`` (§B.3, §B.6), then the §0 formula."""
        r = rows[i]
        rho2 = math.fsum(c * c for c in r) if self._dim != 2 else r[0] * r[0] + r[1] * r[1]
        if not math.isfinite(rho2):
            raise InvalidParameter(
                f"position of finger {self.names[i]} = {r!r}: expected finite numbers [m]"
            )
        b1 = self._dmax2[i] - rho2
        b2 = rho2 - self._dmin2[i]
        names = self._fnames[i]
        rho = math.sqrt(rho2)
        if not b2 > 0.0:  # also the fingertip at the hand, where theta is undefined
            raise ConstraintViolation(
                names[1], b2, f"rho = {rho:.6g} m, expected > d_min = {self._dmin[i]:.6g} m"
            )
        if not b1 > 0.0:
            raise ConstraintViolation(
                names[0], b1, f"rho = {rho:.6g} m, expected < d_max = {self._dmax[i]:.6g} m"
            )
        theta, b3, g3 = self._angle_factor(i, r, rho2)
        if not b3 > 0.0:
            raise ConstraintViolation(names[2], b3, self._angle_detail(i, theta))
        two_r = [2.0 * c for c in r]
        factors = [b1, b2, b3]
        grads = [[-c for c in two_r], two_r, g3]
        if self._s2 is not None:
            for j, other in enumerate(rows):
                if j == i:
                    continue
                diff = [a - b for a, b in zip(r, other, strict=True)]
                dist2 = math.fsum(d * d for d in diff)
                b = dist2 - self._s2
                if not b > 0.0:
                    if math.isnan(b):
                        raise InvalidParameter(
                            f"position of finger {self.names[j]} = {other!r}: "
                            "expected finite numbers [m]"
                        )
                    raise ConstraintViolation(
                        self._snames[i][j], b,
                        f"distance = {math.sqrt(dist2):.6g} m, "
                        f"expected > spacing = {self.params.spacing:.6g} m",
                    )
                factors.append(b)
                grads.append([2.0 * d for d in diff])
        e = [a - b for a, b in zip(r, self._goal[i], strict=True)]
        gamma = math.fsum(d * d for d in e)
        return log_domain_phi(gamma, [2.0 * d for d in e], factors, grads, self._k)

    def evaluate(self, i: int, positions: ArrayLike) -> NavigationValue:
        r"""Value :math:`\phi_i` and gradient :math:`\nabla_{q_{i0}}\phi_i`, shape ``(d,)``.

        Args:
            i: finger index.
            positions: all fingertip positions relative to the hand [m], shape ``(n, d)``
                (the other rows are used only by the spacing factors of §B.6).

        Raises:
            ConstraintViolation: a factor of finger ``i`` is ``<= 0``; names the finger and
                the constraint (``d_max``, ``d_min``, ``angle``, ``spacing to finger X``).
        """
        phi, grad, log_b = self._phi(self._index(i), self._rows(positions))
        return NavigationValue(phi, np.array(grad), log_b)

    def control(self, i: int, positions: ArrayLike) -> FloatArray:
        r"""Law (12): :math:`u_{i0} = -K\,\nabla_{q_{i0}}\phi_i` [m/s], shape ``(d,)``."""
        _, grad, _ = self._phi(self._index(i), self._rows(positions))
        gain = -self._gain
        return np.array([gain * g for g in grad])

    def controls(self, positions: ArrayLike) -> FloatArray:
        """Law (12) for every finger [m/s], shape ``(n, d)``."""
        rows = self._rows(positions)
        gain = -self._gain
        out = [[gain * g for g in self._phi(i, rows)[1]] for i in range(self.n_fingers)]
        return np.array(out)

    # --- diagnostics and the QP (never raise on a violated constraint) ---------------------
    def margins(self, i: int, position: ArrayLike) -> FingerMargins:
        """Margins of finger ``i`` at ``position``, shape ``(d,)`` (negative when violated)."""
        i = self._index(i)
        r = self._row(position)
        rho2 = math.fsum(c * c for c in r)
        rho = math.sqrt(rho2)
        theta = self._angle_factor(i, r, rho2)[0]
        return FingerMargins(self._dmax[i] - rho, rho - self._dmin[i], self._angle_margin(i, theta))

    def constraints(self, i: int, position: ArrayLike) -> tuple[FloatArray, FloatArray]:
        r"""The §D.3 constraint functions :math:`c(q) \ge 0` of finger ``i`` for the QP.

        Returns:
            ``values`` shape ``(3,)`` = :math:`[d_{\max}^2-\rho^2,\ \rho^2-d_{\min}^2,\ c_3]`
            (:math:`c_3 = \beta_3` of §B.3 / §D.4) and their gradients with respect to the
            fingertip position, shape ``(3, d)``; at :math:`\rho = 0` the angle row is zero.
        """
        i = self._index(i)
        r = self._row(position)
        rho2 = math.fsum(c * c for c in r)
        _, b3, g3 = self._angle_factor(i, r, rho2)
        values = np.array([self._dmax2[i] - rho2, rho2 - self._dmin2[i], b3])
        two_r = [2.0 * c for c in r]
        return values, np.array([[-c for c in two_r], two_r, g3])

    def factors(self, i: int, positions: ArrayLike) -> list[tuple[str, float]]:
        """Every named factor of :math:`G_i` and its value (``<= 0`` when violated)."""
        i = self._index(i)
        rows = self._rows(positions)
        r = rows[i]
        rho2 = math.fsum(c * c for c in r)
        names = self._fnames[i]
        out = [
            (names[0], self._dmax2[i] - rho2),
            (names[1], rho2 - self._dmin2[i]),
            (names[2], self._angle_factor(i, r, rho2)[1]),
        ]
        if self._s2 is not None:
            for j, other in enumerate(rows):
                if j != i:
                    dist2 = math.fsum((a - b) ** 2 for a, b in zip(r, other, strict=True))
                    out.append((self._snames[i][j], dist2 - self._s2))
        return out


class FingerNavigation(FingerLaw):
    r"""Planar finger navigation functions, one per fingertip (EQUATIONS.md §B.1-§B.6).

    Args:
        params: the law's parameters (``params.angle`` picks the eq. (10) variant).
        sectors: one :class:`Sector` per finger, relative to the hand.
        goals: targets :math:`q_{di} = c_{i0}` relative to the hand, in the hand frame [m],
            shape ``(n, 2)``; a target may lie outside the allowed set (§V-B runs B2, B3).
        names: finger names used in error messages (default ``"0"``, ``"1"``, ...).

    Positions passed to the methods are fingertip positions :math:`q_{i0} = q_i - q_0`
    relative to the hand, in the hand frame [m]: ``(n, 2)`` for all fingers, ``(2,)`` for one.
    """

    _dim = 2

    def __init__(
        self,
        params: FingerParams,
        sectors: Sequence[Sector],
        goals: ArrayLike,
        names: Sequence[str] | None = None,
    ) -> None:
        super().__init__(params, sectors, goals, names, Sector)
        self._signed = params.angle == "signed"
        self._center = tuple(s.center for s in self.sectors)

    def _angle_factor(
        self, i: int, r: list[float], rho2: float
    ) -> tuple[float, float, list[float]]:
        r""":math:`\theta_i`, :math:`\beta_{i03}` and :math:`\nabla\beta_{i03}` (eq. 5, §B.3).

        At :math:`\rho = 0` the angle is undefined; the gradient returned there is zero.
        """
        x, y = r
        theta = wrap_angle(math.atan2(y, x) - self._center[i])
        if rho2 > 0.0:
            tx, ty = -y / rho2, x / rho2  # grad theta = [-y, x] / rho^2 (§B.2)
        else:
            tx = ty = 0.0
        if self._signed:
            return theta, self._half[i] - theta, [-tx, -ty]
        g = -2.0 * theta
        return theta, self._half2[i] - theta * theta, [g * tx, g * ty]

    def _angle_margin(self, i: int, theta: float) -> float:
        if self._signed:
            return self._half[i] - theta
        return self._half[i] - abs(theta)

    def _angle_detail(self, i: int, theta: float) -> str:
        bound = "theta" if self._signed else "|theta|"
        return (
            f"theta = {math.degrees(theta):.6g} deg from the sector centre, "
            f"expected {bound} < half_angle = {math.degrees(self._half[i]):.6g} deg"
        )
