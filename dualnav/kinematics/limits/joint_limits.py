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
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.limit import Limit

FloatArray = NDArray[np.float64]

#: Limits beyond this magnitude are treated as absent (URDF "no limit" is often +-1.8e308).
UNLIMITED = 1e30


class JointLimits(Limit):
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

    def __init__(
        self,
        model: pin.Model,
        velocity_limit: float | FloatArray | None = None,
        position_gain: float = 1.0,
    ) -> None:
        if not (np.isfinite(position_gain) and 0.0 < position_gain <= 1.0):
            raise InvalidParameter(f"position_gain = {position_gain!r}: expected a value in (0, 1]")
        self.position_gain = float(position_gain)
        vmax = np.array(model.velocityLimit, dtype=float) if velocity_limit is None else (
            np.broadcast_to(np.asarray(velocity_limit, dtype=float), (model.nv,)).copy()
        )
        if vmax.shape != (model.nv,) or np.any(np.isnan(vmax)):
            raise InvalidParameter(f"velocity_limit {velocity_limit!r}: expected (nv,) numbers")
        vmax[(vmax <= 0.0) | (vmax > UNLIMITED)] = np.inf
        self.velocity_limit = vmax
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
        self._margin_names = tuple(
            [f"{self.name}: {n} lower" for n in names] + [f"{self.name}: {n} upper" for n in names]
        )

    def compute_qp_bounds(
        self, configuration: Configuration, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """Bounds ``(lb, ub)`` on ``qdot``, each ``(nv,)``, exact after integration."""
        lb = -self.velocity_limit.copy()
        ub = self.velocity_limit.copy()
        if self.idx_q.size == 0:
            return lb, ub
        q = configuration.q[self.idx_q]
        with np.errstate(invalid="ignore"):
            low = np.where(self.has_lower, self.position_gain * (self.lower - q) / dt, -np.inf)
            high = np.where(self.has_upper, self.position_gain * (self.upper - q) / dt, np.inf)
        low = _tighten(q, low, dt, self.lower, self.has_lower, sign=+1.0)
        high = _tighten(q, high, dt, self.upper, self.has_upper, sign=-1.0)
        vel_lb, vel_ub = lb[self.idx_v], ub[self.idx_v]
        sub_lb = np.maximum(vel_lb, low)
        sub_ub = np.minimum(vel_ub, high)
        # Outside a limit by more than one velocity step: move back at the velocity limit.
        above = high < vel_lb
        below = low > vel_ub
        sub_lb[above], sub_ub[above] = vel_lb[above], vel_lb[above]
        sub_lb[below], sub_ub[below] = vel_ub[below], vel_ub[below]
        lb[self.idx_v] = sub_lb
        ub[self.idx_v] = sub_ub
        return lb, ub

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """``[q - q_min, q_max - q]`` for the bounded joints [rad or m] (``inf`` if unlimited)."""
        q = configuration.q[self.idx_q]
        return np.concatenate([q - self.lower, self.upper - q])

    def margin_names(self) -> tuple[str, ...]:
        """``"joint_limits: <joint> lower"``, then the upper ones."""
        return self._margin_names


def _tighten(
    q: FloatArray, bound: FloatArray, dt: float, limit: FloatArray, active: FloatArray,
    sign: float,
) -> FloatArray:
    """Move ``bound`` inward until ``fl(q + fl(bound*dt))`` is on the right side of ``limit``.

    ``sign = -1`` for an upper limit (need ``q + bound*dt <= limit``), ``+1`` for a lower one.
    """
    bound = bound.copy()
    for attempt in range(60):
        reached = q + bound * dt
        crossed = active & ((reached > limit) if sign < 0 else (reached < limit))
        if not np.any(crossed):
            return bound
        step = np.spacing(np.maximum(np.abs(limit[crossed]), np.abs(q[crossed]))) / dt
        bound[crossed] += sign * step * 2.0**attempt
    return bound
