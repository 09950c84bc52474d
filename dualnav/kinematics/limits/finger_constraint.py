r"""Fingertip distance and sector constraints as barrier rows (EQUATIONS.md §B.3, §D.3, §D.4).

For every fingertip ``j`` and each constraint ``c_k \ge 0`` of its allowed set (``c_1``:
``d_{\max}``, ``c_2``: ``d_{\min}``, ``c_3``: the sector angle), one row

.. math::  -\nabla_q c_k\,\dot q \le \alpha\,(c_k(q) - m_k)/\Delta t,\qquad
    \nabla_q c_k = \nabla_{p} c_k\;J_p ,

where ``p`` is the fingertip position relative to its hand (finger-plane coordinates
``(2,)`` for planar fingers, hand-frame position ``(3,)`` for 3-D fingers), ``J_p`` its
Jacobian (§D.1) and ``m_k`` the safety offset of
:func:`~dualnav.kinematics.limits.fingertip_sets.safety_offsets`. The functions ``c(p)`` are
those of :mod:`~dualnav.kinematics.limits.sector_functions`, or any callable
``function(p) -> (values (3,), gradients (3, dim p))``, e.g.
``lambda p: navigation.constraints(i, p)`` of :mod:`dualnav.navigation.fingers`.

All fingertips are evaluated together: one compiled call of
:func:`~dualnav.kinematics.limits.sector_functions.sector_constraints_into` for every kind,
and the chain rule ``\nabla_p c\;B\,R_H^T\,(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H)``
(``B`` the finger-plane basis) as one batched matrix product over the relative Jacobians of a
:class:`~dualnav.kinematics.fingertip_states.FingertipSet` (shared with the fingertip tasks
naming the same fingertips). The values at a configuration are kept until its next update,
so the safety step's check at the current configuration costs nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.fingertip_states import FingertipSet, relative_states
from dualnav.kinematics.limits.fingertip_sets import (
    FingertipCone,
    FingertipSector,
    safety_offsets,
)
from dualnav.kinematics.limits.limit import BarrierLimit
from dualnav.kinematics.limits.sector_functions import (
    CONE,
    NO_SET,
    PLANAR_ABS,
    PLANAR_SIGNED,
    sector_constraints_into,
)
from dualnav.kinematics.term_plan import (
    FINGER_ROWS,
    BoundParameters,
    CompiledTerm,
    bind_parameters,
    inherits,
    parameter_size,
)
from dualnav.kinematics.tracking import VersionCache

FloatArray = NDArray[np.float64]
CONSTRAINT_LABELS = ("d_max", "d_min", "angle")
#: The methods whose arithmetic the compiled term replaces.
_ARITHMETIC = (
    "compute_qp_inequalities",
    "compute_qp_bounds",
    "compute_margins_and_jacobian",
    "compute_margin_jacobian",
    "_evaluate",
)


@njit(cache=True)
def set_margins(
    values: FloatArray,
    kinds: NDArray[np.int64],
    d_min: FloatArray,
    d_max: FloatArray,
    d_max2: FloatArray,
    half: FloatArray,
    half2: FloatArray,
    out: FloatArray,
) -> None:
    r"""Each fingertip's distances to its set's bounds from its constraint values, into ``out``.

    Args:
        values: ``c_1, c_2, c_3`` of every fingertip, ``(3 N,)``.
        kinds: the kinds of :func:`~dualnav.kinematics.limits.sector_functions.
            sector_constraints_into` (``NO_SET``: a custom function, margins ``NaN``).
        d_min: ``(N,)`` [m].
        d_max: ``(N,)`` [m].
        d_max2: ``d_{\max}^2``, ``(N,)``.
        half: ``d_\theta``, ``(N,)`` [rad].
        half2: ``d_\theta^2``, ``(N,)``.
        out: output ``(N, 3)``: ``d_{\max} - \rho``, ``\rho - d_{\min}`` [m] and
            ``d_\theta - |\theta|`` (``d_\theta - \theta`` signed) [rad].
    """
    for i in range(kinds.shape[0]):
        if kinds[i] == NO_SET:
            out[i, 0] = out[i, 1] = out[i, 2] = math.nan
            continue
        rho2 = d_max2[i] - values[3 * i]
        rho = math.sqrt(rho2 if not rho2 < 0.0 else 0.0)  # NaN stays NaN
        out[i, 0] = d_max[i] - rho
        out[i, 1] = rho - d_min[i]
        if kinds[i] == PLANAR_SIGNED:
            out[i, 2] = values[3 * i + 2]
        else:
            theta2 = half2[i] - values[3 * i + 2]
            out[i, 2] = half[i] - math.sqrt(theta2 if not theta2 < 0.0 else 0.0)


@njit(cache=True)
def constraint_values(
    placements: FloatArray,
    tips: NDArray[np.int64],
    hands: NDArray[np.int64],
    bases: FloatArray,
    kinds: NDArray[np.int64],
    per_tip: FloatArray,
    directions: FloatArray,
    out: FloatArray,
) -> None:
    """The values ``c_1, c_2, c_3`` of every fingertip from the frame placements, ``(3 N,)``.

    As :meth:`FingerConstraint.compute_margins` (the fingertips' positions of
    :func:`~dualnav.kinematics.fingertip_states.relative_states`, then
    :func:`~dualnav.kinematics.limits.sector_functions.sector_constraints_into`), in one
    compiled call: the safety step evaluates them at every candidate configuration.
    ``per_tip``: each fingertip's centre, ``d_theta``, ``d_theta^2``, ``d_min^2`` and
    ``d_max^2``, one row each, ``(5, N)``; ``directions``: the cones' axes, ``(N, 3)``.
    """
    count = tips.shape[0]
    local, to_local = np.empty((count, 3)), np.empty((count, 3, 3))
    relative_states(placements, tips, hands, bases, local, to_local, np.empty((count, 3)))
    sector_constraints_into(
        local,
        kinds,
        per_tip[0],
        per_tip[1],
        per_tip[2],
        per_tip[3],
        per_tip[4],
        directions,
        False,
        out.reshape((count, 3)),
        np.empty((0, 3, 3)),
    )


class FingerConstraint(BoundParameters, BarrierLimit):
    r"""Barrier rows keeping every fingertip inside its allowed set.

    Args:
        fingertips: the fingertips and their sets.
        alpha: barrier rate ``\alpha`` in (0, 1].
        margin_fraction: ``f`` in [0, 0.5): the rows keep the fingertip (to first order) a
            fraction ``f`` of the radial width and of the half angle inside its set (see
            :func:`safety_offsets`); the constraints themselves stay the exact ``c >= 0``.
    """

    name = "fingers"

    def __init__(
        self,
        fingertips: Sequence[FingertipSector | FingertipCone],
        alpha: float = 0.5,
        margin_fraction: float = 0.01,
    ) -> None:
        super().__init__(alpha)
        if not (np.isfinite(margin_fraction) and 0.0 <= margin_fraction < 0.5):
            raise InvalidParameter(
                f"margin_fraction = {margin_fraction!r}: expected a value in [0, 0.5)"
            )
        self.fingertips = tuple(fingertips)
        self.margin_fraction = float(margin_fraction)
        self._offsets = np.concatenate(
            [safety_offsets(tip, margin_fraction) for tip in self.fingertips] or [np.zeros(0)]
        )
        # one array the compiled term reads (term_plan.bind_parameters; FINGER_ROWS' order)
        fields = [("_alpha", 1), ("_offsets", self._offsets.size)]
        self.compiled_parameters = bind_parameters(self, fields)
        self._names = tuple(
            f"{self.name}: {tip.tip_frame} {label}"
            for tip in self.fingertips
            for label in CONSTRAINT_LABELS
        )
        tips = self.fingertips
        self.fingertip_set = FingertipSet.shared(
            [tip.hand_frame for tip in tips],
            [tip.tip_frame for tip in tips],
            np.array([tip.basis for tip in tips]).reshape(len(tips), 3, 3),
        )
        self._values = VersionCache()  # values at the tick's and the candidate's states
        self._d_max = np.array([tip.d_max for tip in tips])
        self._d_min = np.array([tip.d_min for tip in tips])
        self._half = np.array([tip.half_angle for tip in tips])
        self._d_max2, self._half2 = self._d_max**2, self._half**2
        # the data of sector_constraints_into, one row per fingertip (custom ones skipped)
        self._kinds = np.array(
            [
                NO_SET
                if t.function is not None
                else CONE
                if isinstance(t, FingertipCone)
                else PLANAR_SIGNED
                if t.angle_variant == "signed"
                else PLANAR_ABS
                for t in tips
            ],
            dtype=np.int64,
        )
        # centre, d_theta, d_theta^2, d_min^2, d_max^2: one row each (one compiled argument)
        self._per_tip = np.array(
            [
                [getattr(t, "center", 0.0) for t in tips],
                self._half,
                self._half2,
                self._d_min**2,
                self._d_max2,
            ],
            dtype=float,
        ).reshape(5, len(tips))
        self._directions = np.array(
            [getattr(t, "direction", np.zeros(3)) for t in tips], dtype=float
        ).reshape(-1, 3)
        center, half, half2, d_min2, d_max2 = self._per_tip  # views of its rows
        self._sizes = (center, half, half2, d_min2, d_max2, self._directions)
        self._custom = [i for i, t in enumerate(tips) if t.function is not None]

    @classmethod
    def from_hands(
        cls, hands: Sequence[Any], alpha: float = 0.5, margin_fraction: float = 0.01
    ) -> FingerConstraint:
        """Build from :class:`~dualnav.robot_models.description.HandDescription` objects."""
        tips: list[FingertipSector | FingertipCone] = []
        for hand in hands:
            fx, fy = hand.finger_plane_x, hand.finger_plane_y
            for finger in hand.fingers:
                sector = finger.sector
                center = np.radians(sector.center_deg)
                half = np.radians(sector.half_angle_deg)
                frame, tip = hand.frame, finger.tip_frame
                limits = (half, sector.d_min, sector.d_max)
                if hand.finger_model == "3d":
                    direction = finger.direction
                    if direction is None:
                        direction = np.cos(center) * fx + np.sin(center) * fy
                    tips.append(FingertipCone(frame, tip, direction, *limits))
                else:
                    tips.append(FingertipSector(frame, tip, fx, fy, center, *limits))
        return cls(tips, alpha=alpha, margin_fraction=margin_fraction)

    @property
    def offsets(self) -> FloatArray:
        """The safety offsets ``m`` of the rows, ``(3 n,)``; set a number or ``3 n`` of them."""
        return self._offsets

    @offsets.setter
    def offsets(self, offsets: float | FloatArray) -> None:
        if "_offsets" not in self.__dict__:  # BarrierLimit.__init__'s default, replaced
            return
        try:
            values = np.asarray(offsets, dtype=float)
            values = np.broadcast_to(
                values.reshape(-1) if values.size == 1 else values, self._offsets.shape
            )
        except (TypeError, ValueError):
            values = np.full(self._offsets.shape, np.nan)
        if not np.all(np.isfinite(values)):
            raise InvalidParameter(
                f"offsets = {offsets!r}: expected a finite number or {self._offsets.size} of "
                "them (in the units of each constraint)"
            )
        self._offsets[...] = values

    def margin_names(self) -> tuple[str, ...]:
        """``"fingers: <tip> d_max"``, ``... d_min``, ``... angle`` for each fingertip."""
        return self._names

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The barrier rows' term of :mod:`~dualnav.kinematics.term_kernel`.

        For this class's arithmetic without custom constraint functions; its values are
        kept as :meth:`_evaluate` keeps them.
        """
        if not inherits(self, FingerConstraint, _ARITHMETIC) or self._custom or not self.fingertips:
            return None
        tips, hands, mask = self.fingertip_set.indices(configuration)
        center, half, half2, d_min2, d_max2, direction = self._sizes
        return CompiledTerm(
            FINGER_ROWS,
            parameter_size(self),
            ints=np.concatenate([tips, hands, self._kinds]),
            consts=np.concatenate(
                [self.fingertip_set.bases.reshape(-1), center, half, half2, d_min2, d_max2]
                + [direction.reshape(-1)]
            ),
            masks=mask,
            rows=3 * len(self.fingertips),
            store_values=self._values.put,
        )

    def compute_positions(self, configuration: Configuration) -> FloatArray:
        """Each fingertip's position in its hand's frame rotated to ``[f_x; f_y; f_n]``, ``(n, 3)``.

        For planar fingers the first two columns are the finger-plane position ``q_{j0}``;
        for 3-D fingers the rows are the hand-frame positions ``r_H``.
        """
        return self.fingertip_set.positions(configuration).copy()

    def _evaluate(
        self, configuration: Configuration, jacobian: bool
    ) -> tuple[FloatArray, FloatArray]:
        count = len(self.fingertips)
        local = self.fingertip_set.positions(configuration)
        values = np.empty((count, 3))
        gradients = np.zeros((count, 3, 3))  # w.r.t. the local position (planar: 3rd col 0)
        sector_constraints_into(local, self._kinds, *self._sizes, jacobian, values, gradients)
        for i in self._custom:
            tip = self.fingertips[i]
            function = tip.function
            assert function is not None  # _custom holds exactly the tips with a function
            value, gradient = function(local[i, : tip.dimension])
            value, gradient = np.asarray(value, dtype=float), np.asarray(gradient, dtype=float)
            if value.shape != (3,) or gradient.shape != (3, tip.dimension):
                raise InvalidParameter(
                    f"constraint function of {tip.tip_frame} returned shapes {value.shape}, "
                    f"{gradient.shape}: expected (3,) and (3, {tip.dimension})"
                )
            values[i] = value
            gradients[i, :, : tip.dimension] = gradient
        flat = values.reshape(-1)
        self._values.put(configuration, flat)
        if not jacobian:
            return flat, np.zeros((0, configuration.nv))
        chain = gradients @ self.fingertip_set.jacobians(configuration)  # (n, 3, nv)
        return flat, chain.reshape(3 * count, configuration.nv)

    def compute_set_margins(self, configuration: Configuration) -> FloatArray:
        r"""Distances to each fingertip's set bounds, ``(n, 3)``, negative outside.

        ``d_{\max} - \rho``, ``\rho - d_{\min}`` [m] and ``d_\theta - |\theta|``
        (``d_\theta - \theta`` for the signed variant) [rad]; ``NaN`` for tips with a custom
        function.

        Read back from the constraint values (``\rho^2 = d_{\max}^2 - c_1``,
        ``\theta^2 = d_\theta^2 - c_3``, :func:`set_margins`), so after the tick's QP this
        costs one compiled loop over the fingertips.
        """
        margins = np.empty((len(self.fingertips), 3))
        set_margins(
            self.compute_margins(configuration),  # a subclass's or an instance's too
            self._kinds,
            self._d_min,
            self._d_max,
            self._d_max2,
            self._half,
            self._half2,
            margins,
        )
        return margins

    def compiled_margins(self, configuration: Configuration) -> tuple[Any, tuple] | None:
        """:func:`constraint_values` and its arguments (no custom function, this class only)."""
        if (
            self._custom
            or not self.fingertips
            or not inherits(self, FingerConstraint, ("_evaluate", "compute_margins"))
        ):
            return None
        tips, hands, _ = self.fingertip_set.indices(configuration)
        arguments = (tips, hands, self.fingertip_set.bases, self._kinds, self._per_tip)
        return constraint_values, (*arguments, self._directions)

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """The values ``c_1, c_2, c_3`` of every fingertip, shape ``(3 n,)``."""
        values = self._values.get(configuration)
        if values is not None:
            return values.copy()  # type: ignore[attr-defined]
        compiled = FingerConstraint.compiled_margins(self, configuration)
        if compiled is None:
            return self._evaluate(configuration, jacobian=False)[0].copy()
        function, arguments = compiled  # the safety step's compiled evaluation
        flat = np.empty(3 * len(self.fingertips))
        function(configuration.placements(), *arguments, flat)
        self._values.put(configuration, flat)
        return flat.copy()

    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        r"""``\nabla_q c`` of every fingertip constraint, shape ``(3 n, nv)``."""
        return self._evaluate(configuration, jacobian=True)[1]

    def compute_margins_and_jacobian(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray]:
        """Both at once (one evaluation of each fingertip)."""
        values, jacobian = self._evaluate(configuration, jacobian=True)
        return values.copy(), jacobian
