r"""Joint position and velocity limits as bounds on the joint velocity (EQUATIONS.md §D.3).

.. math::
    \underline{\dot q} = \max\big(-\dot q_{\max},\ \kappa\,(q_{\min}-q)/\Delta t\big),\qquad
    \overline{\dot q} = \min\big(\dot q_{\max},\ \kappa\,(q_{\max}-q)/\Delta t\big),

with the position gain ``0 < \kappa \le 1``. Position terms apply to the joints whose
configuration is one coordinate (revolute, prismatic: ``nq = nv = 1``) with a finite limit;
continuous joints, free flyers and spherical joints only get velocity limits.

**Exact after integration.** The position bounds are tightened by a few units in the last
place until ``q + \overline{\dot q}\,\Delta t`` and ``q + \underline{\dot q}\,\Delta t``,
evaluated in floating point exactly as ``pin.integrate`` does, lie inside
``[q_{\min}, q_{\max}]``. Any velocity inside the bounds (and any scaled-down copy of it) then
keeps the integrated configuration inside the limits, rounding included.

A joint already outside its limits is driven back: where the position bound would exceed
the velocity limit, the velocity limit wins (``lb = ub``), so the bounds never contradict.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.limit import Limit
from dualnav.kinematics.term_plan import (
    JOINT_BOUNDS,
    BoundParameters,
    CompiledTerm,
    bind_parameters,
    inherits,
    number,
    parameter_size,
)

FloatArray = NDArray[np.float64]

#: Limits beyond this magnitude are treated as absent (URDF "no limit" is often +-1.8e308).
UNLIMITED = 1e30


def _checked_position_gain(gain: float) -> float:
    value = number(gain)
    if not (np.isfinite(value) and 0.0 < value <= 1.0):
        raise InvalidParameter(f"position_gain = {gain!r}: expected a value in (0, 1]")
    return value


class JointLimits(BoundParameters, Limit):
    r"""Joint position and velocity limits of a model, as velocity bounds.

    Args:
        model: the Pinocchio model (its ``lowerPositionLimit``, ``upperPositionLimit``,
            ``velocityLimit``).
        velocity_limit: override of ``\dot q_{\max}`` [rad/s or m/s], scalar or ``(nv,)``;
            ``None`` uses the model's (values <= 0 or beyond 1e30 mean unlimited).
        position_gain: ``\kappa`` in (0, 1].
    """

    name = "joint_limits"
    hard = True
    exact_bounds = True  # see "Exact after integration" above

    def __init__(
        self,
        model: pin.Model,
        velocity_limit: float | FloatArray | None = None,
        position_gain: float = 1.0,
    ) -> None:
        self._position_gain = np.array([_checked_position_gain(position_gain)])
        vmax = (
            np.array(model.velocityLimit, dtype=float)
            if velocity_limit is None
            else (np.broadcast_to(np.asarray(velocity_limit, dtype=float), (model.nv,)).copy())
        )
        if vmax.shape != (model.nv,) or np.any(np.isnan(vmax)):
            raise InvalidParameter(f"velocity_limit {velocity_limit!r}: expected (nv,) numbers")
        vmax[(vmax <= 0.0) | (vmax > UNLIMITED)] = np.inf
        self._velocity_limit = vmax
        idx_q, idx_v, names = [], [], []
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq == 1 and joint.nv == 1:
                idx_q.append(joint.idx_q)
                idx_v.append(joint.idx_v)
                names.append(model.names[joint_id])
        self.idx_q = np.array(idx_q, dtype=int)
        self.idx_v = np.array(idx_v, dtype=int)
        lower = np.array(model.lowerPositionLimit, dtype=float)[self.idx_q]
        upper = np.array(model.upperPositionLimit, dtype=float)[self.idx_q]
        bad = (lower > upper) & (np.abs(lower) < UNLIMITED) & (np.abs(upper) < UNLIMITED)
        if np.any(bad):
            name = np.array(names)[bad][0]
            raise InvalidParameter(f"joint {name}: lower position limit above the upper one")
        self.has_lower = np.abs(lower) < UNLIMITED
        self.has_upper = np.abs(upper) < UNLIMITED
        self.lower = np.where(self.has_lower, lower, -np.inf)
        self.upper = np.where(self.has_upper, upper, np.inf)
        self.joint_names = tuple(names)
        # lower then upper bounds, computed together
        count = self.idx_q.size
        self._idx_q2 = np.concatenate([self.idx_q, self.idx_q]).astype(np.int64)
        self._idx_v2 = np.concatenate([self.idx_v, self.idx_v]).astype(np.int64)
        self._limits = np.concatenate([self.lower, self.upper])
        # the same with 0 for the absent ones, whose +-inf bounds never count as crossed:
        # no inf - inf (NaN) in the check
        self._finite_limits = np.where(np.isfinite(self._limits), self._limits, 0.0)
        self._inward = np.concatenate([np.ones(count), -np.ones(count)])
        self._vmax2 = np.concatenate([vmax[self.idx_v], vmax[self.idx_v]])
        # one array the compiled term reads (term_plan.bind_parameters; JOINT_BOUNDS' order)
        fields = [("_position_gain", 1), ("_velocity_limit", model.nv), ("_vmax2", 2 * count)]
        self.compiled_parameters = bind_parameters(self, fields)
        self._margin_names = tuple(
            [f"{self.name}: {n} lower" for n in names] + [f"{self.name}: {n} upper" for n in names]
        )

    @property
    def position_gain(self) -> float:
        r"""``\kappa`` in (0, 1]: the fraction of the distance to a limit allowed in one step."""
        return float(self._position_gain[0])

    @position_gain.setter
    def position_gain(self, gain: float) -> None:
        self._position_gain[0] = _checked_position_gain(gain)

    @property
    def velocity_limit(self) -> FloatArray:
        r"""``\dot q_{\max}`` [rad/s or m/s], ``(nv,)`` (``inf``: unlimited); set it in place."""
        return self._velocity_limit

    @velocity_limit.setter
    def velocity_limit(self, limit: float | FloatArray) -> None:
        shape = self._velocity_limit.shape
        try:
            vmax = np.array(np.broadcast_to(np.asarray(limit, dtype=float), shape))
        except (TypeError, ValueError):
            vmax = np.full(shape, np.nan)
        if np.any(np.isnan(vmax)):
            raise InvalidParameter(
                f"velocity_limit {limit!r}: expected a number or {shape[0]} numbers [rad/s or "
                "m/s] (<= 0 or inf: unlimited)"
            )
        vmax[(vmax <= 0.0) | (vmax > UNLIMITED)] = np.inf
        self._velocity_limit[...] = vmax
        self._vmax2[...] = np.concatenate([vmax[self.idx_v], vmax[self.idx_v]])

    def compute_qp_bounds(
        self, configuration: Configuration, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """Bounds ``(lb, ub)`` on ``qdot``, each ``(nv,)``, exact after integration.

        Lower and upper position bounds are computed together, ``(2 n,)``. Clamping them to
        ``[-qdot_max, qdot_max]`` gives both rules of the module docstring: inside the
        limits the tighter bound wins, beyond a limit both bounds sit at the velocity limit
        pointing back. Only the position bounds that survive the clamp are tightened.
        """
        lb = -self.velocity_limit
        ub = self.velocity_limit.copy()
        if self.idx_q.size == 0:
            return lb, ub
        position_bounds(
            configuration.q,
            self._idx_q2,
            self._idx_v2,
            self._limits,
            self._finite_limits,
            self._inward,
            self._vmax2,
            self.position_gain / dt,
            dt,
            lb,
            ub,
        )
        return lb, ub

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """The bounds' term of :mod:`~dualnav.kinematics.term_kernel` (this class only)."""
        arithmetic = ("compute_qp_bounds", "compute_qp_inequalities")
        if not inherits(self, JointLimits, arithmetic) or self.velocity_limit.shape != (
            configuration.nv,
        ):  # another model's limits: the Python method refuses them by name
            return None
        return CompiledTerm(
            JOINT_BOUNDS,
            parameter_size(self),
            ints=np.concatenate([self._idx_q2, self._idx_v2]),
            consts=np.concatenate([self._limits, self._finite_limits, self._inward]),
        )

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """``[q - q_min, q_max - q]`` for the bounded joints [rad or m] (``inf`` if unlimited)."""
        q = configuration.q[self.idx_q]
        return np.concatenate([q - self.lower, self.upper - q])

    def margin_names(self) -> tuple[str, ...]:
        """``"joint_limits: <joint> lower"``, then the upper ones."""
        return self._margin_names


@njit(cache=True)
def position_bounds(
    q: FloatArray,
    idx_q: NDArray[np.int64],
    idx_v: NDArray[np.int64],
    limits: FloatArray,
    finite_limits: FloatArray,
    inward: FloatArray,
    vmax: FloatArray,
    rate: float,
    dt: float,
    lb: FloatArray,
    ub: FloatArray,
) -> None:
    r"""Write the position bounds ``\kappa (q_{lim} - q)/\Delta t``, made exact, into ``lb``/``ub``.

    One entry per bound (lower limits with ``inward = +1``, upper ones with ``-1``); a
    bound is moved inward, by doubling multiples of a unit in the last place, until
    ``fl(q + fl(bound \Delta t))`` is on the right side of its limit, then clamped to
    ``[-vmax, vmax]`` and written to ``lb[idx_v]`` (``inward = +1``) or ``ub[idx_v]``.
    Bounds beyond the velocity limit (the clamp replaces them) are not tightened, nor are
    infinite ones, whose limit is given as 0 in ``finite_limits``.

    Args:
        q: the configuration, ``(nq,)``.
        idx_q: each bound's coordinate in ``q``.
        idx_v: each bound's coordinate in ``lb`` / ``ub``.
        limits: each bound's position limit (``+-inf`` when absent).
        finite_limits: ``limits`` with 0 for the absent ones.
        inward: ``+1`` for a lower limit, ``-1`` for an upper one.
        vmax: each bound's velocity limit (``inf`` when absent).
        rate: ``\kappa / \Delta t`` [1/s].
        dt: the step [s].
        lb: output, the lower bounds (the velocity limits where no position bound binds).
        ub: output, the upper bounds.
    """
    for k in range(idx_q.shape[0]):
        qk, limit, side, v = q[idx_q[k]], finite_limits[k], inward[k], vmax[k]
        bound = rate * (limits[k] - qk)
        for attempt in range(60):
            if not ((qk + bound * dt - limit) * side < 0.0 and bound * side > -v):
                break
            base = max(abs(limit), abs(qk))
            step = (np.nextafter(base, np.inf) - base) / dt  # np.spacing of base >= 0
            bound += side * step * 2.0**attempt
        clamped = min(max(bound, -v), v)
        if side > 0.0:
            lb[idx_v[k]] = clamped
        else:
            ub[idx_v[k]] = clamped
