"""The checks of a controller's start: the measured ``q``, the joint limits, the work plane.

Run once when a :class:`~dualnav.control.Controller` is built (and, for ``q``, every tick);
each failure names the value and what was expected (EQUATIONS.md §D.1 for the plane).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from dualnav.control.schema import describe
from dualnav.errors import DualnavWarning, InvalidParameter, ScenarioError
from dualnav.kinematics import Configuration
from dualnav.kinematics.configuration import all_within
from dualnav.robot_models.description import HandDescription, WorkPlane
from dualnav.robot_models.model_checks import MIN_HEADING_PROJECTION

__all__ = [
    "MAX_JOINT_MAGNITUDE",
    "check_headings",
    "checked_configuration",
    "warn_outside_limits",
    "work_plane",
]

#: Largest joint position [rad or m] a measured ``q`` may hold (a continuous joint's angle
#: is not wrapped, but no arm turns 1e9 rad); beyond it ``q`` is refused as garbage. Start
#: values in files are held to :data:`~dualnav.errors.MAX_START_JOINT`, far
#: below, so that a run's own ``q`` never reaches this.
MAX_JOINT_MAGNITUDE = 1e9


def checked_configuration(q: Any, model: Any) -> np.ndarray:
    """``q`` as a fresh float array of shape ``(nq,)``, finite; else InvalidParameter."""
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (model.nq,):
        if all_within(q, MAX_JOINT_MAGNITUDE):  # every tick's case: the checks below pass
            return q.copy()
    raw = np.asarray(q)
    if raw.dtype.kind not in "iuf" or isinstance(q, np.ma.MaskedArray):
        # complex (the imaginary part would be dropped), strings, booleans, masked values
        masked = " (masked)" if isinstance(q, np.ma.MaskedArray) else ""
        raise InvalidParameter(
            f"q = {describe(q, toml=False)} of dtype {raw.dtype}{masked}: expected {model.nq} real "
            "numbers [rad or m]"
        )
    try:
        q = np.array(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidParameter(f"q = {q!r}: expected {model.nq} numbers [rad or m]") from exc
    if q.shape != (model.nq,):
        raise InvalidParameter(f"q has shape {q.shape}: expected ({model.nq},)")
    if not all_within(q, MAX_JOINT_MAGNITUDE):  # also NaN and infinities
        if not np.isfinite(q).all():
            raise InvalidParameter(
                f"q contains NaN or infinite values at indices "
                f"{np.flatnonzero(~np.isfinite(q)).tolist()}"
            )
        raise InvalidParameter(
            f"q contains values of magnitude > {MAX_JOINT_MAGNITUDE:g} at indices "
            f"{np.flatnonzero(np.abs(q) > MAX_JOINT_MAGNITUDE).tolist()}: expected joint "
            "positions [rad or m]"
        )
    return q  # np.array made it a fresh copy


def warn_outside_limits(model: Any, q: np.ndarray, stacklevel: int = 3) -> None:
    """Warn about a start beyond a joint limit.

    It is legal (a real robot starts where it is, and the bounds drive the joint back
    inside at its velocity limit), but rarely what a user meant.
    """
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for j in range(1, model.njoints):
        joint = model.joints[j]
        for k in range(joint.idx_q, joint.idx_q + joint.nq):
            below, above = lower[k] - q[k], q[k] - upper[k]
            if max(below, above) > 1e-9:
                side, limit, by = (
                    ("lower", lower[k], below) if below > 0 else ("upper", upper[k], above)
                )
                warnings.warn(
                    f"q0: joint {model.names[j]} = {q[k]:.6g} is beyond its {side} limit "
                    f"{limit:.6g} by {by:.3g} [rad or m]; the joint-limit bounds drive it "
                    "back inside at its velocity limit",
                    DualnavWarning,
                    stacklevel=stacklevel,
                )


def work_plane(
    spec: dict[str, Any] | None,
    default: WorkPlane,
    configuration: Configuration,
    hands: Sequence[HandDescription],
) -> WorkPlane:
    """The scenario's ``[work_plane]`` over the description's ``default`` (§D.1).

    Without an origin: §D.1's default, the plane through the world origin's normal line at
    the hands' mean start height along the normal (for the world's horizontal axes,
    ``o_w = (0, 0, mean z)``).
    """
    spec = spec or {}
    x_axis = spec.get("x_axis", default.x_axis)
    y_axis = spec.get("y_axis", default.y_axis)
    origin = spec.get("origin", default.origin)
    try:
        plane = WorkPlane(
            origin=None if origin is None else np.asarray(origin, float),
            x_axis=np.asarray(x_axis, float),
            y_axis=np.asarray(y_axis, float),
        )
        if origin is None:
            positions = [configuration.get_frame_position(h.frame) for h in hands]
            height = float(np.mean(positions, axis=0) @ plane.normal)
            plane = WorkPlane(height * plane.normal, plane.x_axis, plane.y_axis)
        return plane
    except InvalidParameter as exc:
        raise ScenarioError(f"work_plane: {exc}") from exc


def check_headings(
    configuration: Configuration,
    hands: Sequence[HandDescription],
    plane: WorkPlane,
    from_scenario: bool,
) -> None:
    """Each hand's heading axis at the start lies along the work plane (§D.1).

    The description's plane is checked at the neutral configuration when the robot is
    loaded; a scenario's ``[work_plane]`` (``from_scenario``) or start can differ. Same
    threshold, :data:`~dualnav.robot_models.model_checks.MIN_HEADING_PROJECTION`.
    """
    normal = plane.normal
    for hand in hands:
        rotation = configuration.get_frame_rotation(hand.frame)
        axis = rotation @ hand.heading_axis
        projected = float(np.linalg.norm(axis - (axis @ normal) * normal))
        if projected < MIN_HEADING_PROJECTION:
            where = "work_plane" if from_scenario else "the robot's work_plane"
            raise ScenarioError(
                f"{where}: hand {hand.name!r} (frame {hand.frame!r}): its heading axis "
                f"{hand.heading_axis.tolist()} is at the start {np.round(axis, 4).tolist()} "
                f"in the world, (nearly) normal to the work plane of normal "
                f"{np.round(normal, 4).tolist()} (projected length {projected:.3g}, "
                f"expected >= {MIN_HEADING_PROJECTION}): the heading angle of §D.1 is "
                "ill-defined; choose work-plane axes along the heading, or another start"
            )
