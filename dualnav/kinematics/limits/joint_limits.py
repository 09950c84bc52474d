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
    exact_bounds = True  # see "Exact after integration" above

    def __init__(
        self,
        model: pin.Model,
        velocity_limit: float | FloatArray | None = None,
        position_gain: float = 1.0,
    ) -> None:
        if not (np.isfinite(position_gain) and 0.0 < position_gain <= 1.0):
            raise InvalidParameter(f"position_gain = {position_gain!r}: expected a value in (0, 1]")
        self.position_gain = float(position_gain)
        vmax = (
            np.array(model.velocityLimit, dtype=float)
            if velocity_limit is None
            else (np.broadcast_to(np.asarray(velocity_limit, dtype=float), (model.nv,)).copy())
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
        # lower then upper bounds, computed together
        count = self.idx_q.size
        self._idx_q2 = np.concatenate([self.idx_q, self.idx_q])
        self._limits = np.concatenate([self.lower, self.upper])
        # the same with 0 for the absent ones, whose +-inf bounds never count as crossed:
        # no inf - inf (NaN) in the check
        self._finite_limits = np.where(np.isfinite(self._limits), self._limits, 0.0)
        self._inward = np.concatenate([np.ones(count), -np.ones(count)])
        self._vmax2 = np.concatenate([vmax[self.idx_v], vmax[self.idx_v]])
        self._margin_names = tuple(
            [f"{self.name}: {n} lower" for n in names] + [f"{self.name}: {n} upper" for n in names]
        )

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
        q = configuration.q[self._idx_q2]
        # an absent limit is +-inf: its bound stays +-inf and is never "crossed"
        bound = (self.position_gain / dt) * (self._limits - q)
        bound = _tighten(q, bound, dt, self._finite_limits, self._inward, self._vmax2)
        clamped = np.minimum(np.maximum(bound, -self._vmax2), self._vmax2)
        count = self.idx_v.size
        lb[self.idx_v] = clamped[:count]
        ub[self.idx_v] = clamped[count:]
        return lb, ub

    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """``[q - q_min, q_max - q]`` for the bounded joints [rad or m] (``inf`` if unlimited)."""
        q = configuration.q[self.idx_q]
        return np.concatenate([q - self.lower, self.upper - q])

    def margin_names(self) -> tuple[str, ...]:
        """``"joint_limits: <joint> lower"``, then the upper ones."""
        return self._margin_names


def _tighten(
    q: FloatArray,
    bound: FloatArray,
    dt: float,
    limit: FloatArray,
    inward: FloatArray,
    vmax: FloatArray,
) -> FloatArray:
    """Move ``bound`` inward until ``fl(q + fl(bound*dt))`` is on the right side of ``limit``.

    ``inward`` is ``+1`` for a lower limit (need ``q + bound*dt >= limit``) and ``-1`` for an
    upper one. Bounds beyond the velocity limit ``vmax`` (the clamp replaces them) are left as
    they are, and so are infinite ones (``+-inf`` never exceeds ``vmax`` in the inward
    direction), whose ``limit`` is given as 0.
    """
    for attempt in range(60):
        crossed = ((q + bound * dt - limit) * inward < 0.0) & (bound * inward > -vmax)
        if not crossed.any():
            return bound
        if attempt == 0:
            bound = bound.copy()
        step = np.spacing(np.maximum(np.abs(limit[crossed]), np.abs(q[crossed]))) / dt
        bound[crossed] += inward[crossed] * step * 2.0**attempt
    return bound
