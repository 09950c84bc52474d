r"""What the planar and the 3-D finger laws share: :class:`FingerLaw` (EQUATIONS.md §B, §D.3).

The checks of a hand's fingers, goals and positions, the factor names and the messages, the
law's data for the compiled :func:`~dualnav.navigation.finger_kernel.finger_phi`, law (12)
and the QP rows of §D.3. A subclass supplies its angle factor: the planar law
:class:`~dualnav.navigation.fingers.FingerNavigation` (eq. 10; its module writes the finger
navigation function out) and the 3-D law
:class:`~dualnav.navigation.fingers3d.FingerNavigation3D` (the cone angle, §D.4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dualnav.errors import ConstraintViolation, InvalidParameter
from dualnav.navigation import finger_kernel
from dualnav.navigation.core import NavigationValue
from dualnav.navigation.sector import FingerMargins, FingerParams

FloatArray = NDArray[np.float64]

__all__ = ["FingerLaw"]


def _norm2(r: list[float]) -> float:
    """Squared norm, summed in the order of the unrolled hot paths (same rounding)."""
    total = r[0] * r[0] + r[1] * r[1]
    return total + r[2] * r[2] if len(r) == 3 else total


class FingerLaw:
    """What the planar and the 3-D finger laws share: checks, law (12), QP rows (§B, §D.3).

    A subclass sets ``_dim``, ``_mode`` (the kind of angle factor the compiled law of
    :mod:`~dualnav.navigation.finger_kernel` evaluates) and the Python side of its angle
    factor (``_angle_factor``, margins and messages).

    Attributes:
        params: the law's parameters.
        sectors: the allowed set of each finger, relative to the hand.
        goals: targets relative to the hand [m], shape ``(n, d)``, read-only.
        names: finger names, used in factor names such as ``"finger index: d_max"``.
        n_fingers: ``n``.
        kernel_args: the law's data for the compiled law (``finger_kernel.finger_phi``'s
            ``law``), read-only views of ``packed_args``.
        packed_args: the same data as one read-only float array, for compiled callers
            (``finger_kernel.finger_law_data`` reads the tuple back from it).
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
        if goals_arr.shape != (n, dim):
            raise InvalidParameter(
                f"goals have shape {goals_arr.shape}: expected ({n}, {dim}) finite values [m], "
                "one row per sector"
            )
        if not np.all(np.isfinite(goals_arr)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(goals_arr), axis=1))[0])
            raise InvalidParameter(
                f"goals[{bad}] = {goals_arr[bad].tolist()}: expected {dim} finite values [m]"
            )
        names = tuple(str(j) for j in range(n)) if names is None else tuple(names)
        if (
            len(names) != n
            or len(set(names)) != n
            or not all(isinstance(m, str) and m for m in names)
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
        self._dmin2 = tuple(s.d_min**2 for s in sectors)
        self._dmax2 = tuple(s.d_max**2 for s in sectors)
        self._fnames = tuple(
            (f"finger {m}: d_max", f"finger {m}: d_min", f"finger {m}: angle") for m in names
        )
        self._snames = tuple(
            tuple(f"finger {m}: spacing to finger {o}" for o in names) for m in names
        )
        # the law's data for the compiled code, as one array and as the tuple of its views
        self.packed_args, self.kernel_args = finger_kernel.pack_finger_law(*self._kernel_args())

    def _kernel_args(self) -> tuple[Any, ...]:
        """The law's data for :func:`~dualnav.navigation.finger_kernel.finger_phi`.

        ``(goals, d_min^2, d_max^2, half, half^2, centres, axes, mode, s^2 or -1, k)``.
        """
        n = self.n_fingers
        array = np.array
        return (
            self.goals,
            array(self._dmin2, dtype=float),
            array(self._dmax2, dtype=float),
            array(self._half, dtype=float),
            array(self._half2, dtype=float),
            array([getattr(s, "center", 0.0) for s in self.sectors], dtype=float),
            array(
                [getattr(s, "direction", np.zeros(3)) for s in self.sectors], dtype=float
            ).reshape(n, 3),
            self._mode(),
            -1.0 if self._s2 is None else float(self._s2),
            float(self._k),
        )

    # --- supplied by the subclass ---------------------------------------------------------
    def _mode(self) -> int:
        """The angle factor's kind: ``finger_kernel.PLANAR_ABS``, ``PLANAR_SIGNED`` or ``CONE``."""
        raise NotImplementedError

    def _angle_factor(
        self, i: int, r: list[float], rho2: float
    ) -> tuple[float, float, list[float]]:
        """``(theta, beta_3, grad beta_3)``; the gradient is zero at ``rho2 == 0``."""
        raise NotImplementedError

    def _angle_margin(self, i: int, theta: float) -> float:
        raise NotImplementedError

    def _angle_detail(self, i: int, theta: float) -> str:
        raise NotImplementedError

    # --- checks -----------------------------------------------------------------------------
    def _index(self, i: int) -> int:
        if not (isinstance(i, (int, np.integer)) and 0 <= i < self.n_fingers):
            raise InvalidParameter(
                f"finger index i = {i!r}: expected an int in [0, {self.n_fingers})"
            )
        return int(i)

    def _positions(self, positions: ArrayLike) -> FloatArray:
        """``positions`` as a fresh ``(n, d)`` float array, checked: what the kernel reads."""
        p = np.array(positions, dtype=float)
        if p.shape != (self.n_fingers, self._dim):
            raise InvalidParameter(
                f"positions have shape {p.shape}: expected ({self.n_fingers}, {self._dim}) "
                "fingertip positions relative to the hand [m]"
            )
        return p

    def _row(self, position: ArrayLike) -> list[float]:
        r = np.asarray(position, dtype=float)
        row = r.tolist() if r.shape == (self._dim,) else None
        if row is None or not all(map(math.isfinite, row)):
            raise InvalidParameter(
                f"position {position!r}: expected {self._dim} finite numbers relative to the "
                "hand [m]"
            )
        return row

    def _raise_distance(self, i: int, r: list[float], rho2: float) -> None:
        """Raise for a non-finite position or a violated ``d_min`` / ``d_max`` factor."""
        if not math.isfinite(rho2):
            raise InvalidParameter(
                f"position of finger {self.names[i]} = {r!r}: expected finite numbers [m]"
            )
        rho, sector = math.sqrt(rho2), self.sectors[i]
        b2 = rho2 - self._dmin2[i]
        if not b2 > 0.0:  # also the fingertip at the hand, where its angle is undefined
            raise ConstraintViolation(
                self._fnames[i][1], b2, f"rho = {rho:.6g} m, expected > d_min = {sector.d_min} m"
            )
        raise ConstraintViolation(
            self._fnames[i][0],
            self._dmax2[i] - rho2,
            f"rho = {rho:.6g} m, expected < d_max = {sector.d_max} m",
        )

    def _raise_spacing(self, i: int, j: int, factor: float, other: list[float]) -> None:
        r"""Raise for a violated §B.6 factor :math:`\|q_i-q_j\|^2-s^2` (or a NaN position)."""
        if math.isnan(factor):
            raise InvalidParameter(
                f"position of finger {self.names[j]} = {other!r}: expected finite numbers [m]"
            )
        spacing2 = 0.0 if self._s2 is None else self._s2  # set: a spacing factor failed
        distance = math.sqrt(max(factor + spacing2, 0.0))
        raise ConstraintViolation(
            self._snames[i][j],
            factor,
            f"distance = {distance:.6g} m, expected > spacing = {self.params.spacing} m",
        )

    def raise_violation(self, i: int, rows: Any, status: int, value: float, other: int) -> None:
        """Raise what :func:`~dualnav.navigation.finger_kernel.finger_phi` reported.

        ``rows`` are the positions it was given (``(n, d)``, list or array); ``status``,
        ``value`` and ``other`` its outputs for finger ``i`` (``status`` not ``OK``).

        Raises:
            ConstraintViolation: the factor that is ``<= 0``, named, with its value.
            InvalidParameter: a position that is not finite.
        """
        r = [float(c) for c in rows[i]]
        if status == finger_kernel.DISTANCE:
            self._raise_distance(i, r, value)
        if status == finger_kernel.SPACING:
            self._raise_spacing(i, other, value, [float(c) for c in rows[other]])
        theta = self._angle_factor(i, r, _norm2(r))[0]
        raise ConstraintViolation(self._fnames[i][2], value, self._angle_detail(i, theta))

    def _phi(self, i: int, positions: FloatArray) -> tuple[float, list[float], float]:
        """``(phi, gradient, ln B)`` of finger ``i`` at checked positions (:meth:`_positions`).

        Raises on a factor ``<= 0``.
        """
        grad = np.empty(self._dim)
        status, phi, log_b, value, other = finger_kernel.finger_phi(
            i, positions, self.kernel_args, grad
        )
        if status != finger_kernel.OK:
            self.raise_violation(i, positions, status, value, other)
        return phi, grad.tolist(), log_b

    # --- the law ------------------------------------------------------------------------------
    def evaluate(self, i: int, positions: ArrayLike) -> NavigationValue:
        r"""Value :math:`\phi_i` (eq. 4) and gradient :math:`\nabla_{q_{i0}}\phi_i`, shape ``(d,)``.

        Args:
            i: finger index.
            positions: all fingertip positions relative to the hand [m], shape ``(n, d)``
                (the other rows enter only through the spacing factors of §B.6).

        Raises:
            ConstraintViolation: a factor of finger ``i`` is ``<= 0``; the error names the
                finger and the constraint (``d_max``, ``d_min``, ``angle``,
                ``spacing to finger X``) and carries the factor's value.
        """
        phi, grad, log_b = self._phi(self._index(i), self._positions(positions))
        return NavigationValue(phi, np.array(grad), log_b)

    def phi_and_gradient(self, i: int, rows: Any) -> tuple[float, list[float], float]:
        r"""``(phi_i, grad phi_i, ln B_i)`` on Python floats: :meth:`evaluate` without the array.

        ``rows`` are the ``(n, d)`` positions (a list of rows or an array); the index and
        the shape are checked (the law is compiled and indexes without bounds checks).
        Raises as :meth:`evaluate`.
        """
        return self._phi(self._index(i), self._positions(rows))

    def control(self, i: int, positions: ArrayLike) -> FloatArray:
        r"""Law (12): :math:`u_{i0} = -K\,\nabla_{q_{i0}}\phi_i` [m/s], shape ``(d,)``."""
        gain = -self._gain
        return np.array(
            [gain * g for g in self._phi(self._index(i), self._positions(positions))[1]]
        )

    def controls(self, positions: ArrayLike) -> FloatArray:
        """Law (12) for every finger [m/s], shape ``(n, d)``."""
        checked, gain = self._positions(positions), -self._gain
        return np.array(
            [[gain * g for g in self._phi(i, checked)[1]] for i in range(self.n_fingers)]
        )

    # --- diagnostics and the QP rows: never raise on a violated constraint -------------------
    def margins(self, i: int, position: ArrayLike) -> FingerMargins:
        """Margins of finger ``i`` at ``position``, shape ``(d,)`` (negative when violated)."""
        i, r = self._index(i), self._row(position)
        rho2 = _norm2(r)
        rho, sector = math.sqrt(rho2), self.sectors[i]
        theta = self._angle_factor(i, r, rho2)[0]
        return FingerMargins(sector.d_max - rho, rho - sector.d_min, self._angle_margin(i, theta))

    def constraints(self, i: int, position: ArrayLike) -> tuple[FloatArray, FloatArray]:
        r"""The §D.3 constraint functions :math:`c(q) \ge 0` of finger ``i`` for the QP.

        Returns:
            ``values``, shape ``(3,)``, :math:`[d_{\max}^2-\rho^2,\ \rho^2-d_{\min}^2,\ c_3]`
            (:math:`c_3 = \beta_3` of §B.3 or §D.4), and their gradients with respect to the
            fingertip position, shape ``(3, d)``; at :math:`\rho = 0` the angle row is zero.
        """
        i, r = self._index(i), self._row(position)
        rho2 = _norm2(r)
        b3, g3 = self._angle_factor(i, r, rho2)[1:]
        two_r = [2.0 * c for c in r]
        values = np.array([self._dmax2[i] - rho2, rho2 - self._dmin2[i], b3])
        return values, np.array([[-c for c in two_r], two_r, g3])

    def factors(self, i: int, positions: ArrayLike) -> list[tuple[str, float]]:
        """Every named factor of :math:`G_i` with its value (``<= 0`` when violated)."""
        i, rows = self._index(i), self._positions(positions).tolist()
        r = rows[i]
        rho2 = _norm2(r)
        names = self._fnames[i]
        out = [
            (names[0], self._dmax2[i] - rho2),
            (names[1], rho2 - self._dmin2[i]),
            (names[2], self._angle_factor(i, r, rho2)[1]),
        ]
        if self._s2 is not None:
            for j, other in enumerate(rows):
                if j != i:
                    dist2 = _norm2([a - b for a, b in zip(r, other, strict=True)])
                    out.append((self._snames[i][j], dist2 - self._s2))
        return out
