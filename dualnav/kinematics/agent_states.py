r"""End-effector agent states measured from the robot, and their Jacobians (EQUATIONS.md §D.1).

An end effector is a unicycle of §A/§C in a work plane with origin ``o_w`` and orthonormal
axes ``(e_x, e_y)``, normal ``e_z = e_x \times e_y``. With the hand position ``p_H``, its
rotation ``R_H`` and the heading axis ``a = R_H a_H`` (``a_H`` given in the hand frame):

.. math::
    x = (p_H - o_w)\cdot e_x,\quad y = (p_H - o_w)\cdot e_y,\quad
    \theta = \operatorname{atan2}(a\cdot e_y,\ a\cdot e_x).

The out-of-plane quantities held by :class:`~dualnav.kinematics.PlaneHoldTask` are the height
``z = (p_H - o_w)\cdot e_z`` and the tilt. The tilt compares the world normal seen from the
hand, ``b = R_H^T e_z`` (invariant under rotations about ``e_z``, so it ignores the heading),
with a reference ``b_ref``: with ``c = R_H b_ref`` (``= e_z`` at the reference),

.. math::  \tau = \big[(e_z\times c)\cdot e_x,\ (e_z\times c)\cdot e_y\big],

which is, to first order, the rotation [rad] about ``e_x`` and ``e_y`` away from the reference.
The fingertip states are in :mod:`dualnav.kinematics.fingertip_states`.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration, Frame

FloatArray = NDArray[np.float64]

#: Below this norm of the projected heading axis, ``theta`` is refused as undefined.
MIN_HEADING_PROJECTION = 1e-6


class PlaneLike(Protocol):
    """Anything with a work plane's ``origin``, ``x_axis`` and ``y_axis`` (world frame).

    :class:`dualnav.robot_models.description.WorkPlane` is one.
    """

    origin: FloatArray | None
    x_axis: FloatArray
    y_axis: FloatArray


class PlaneAxes(NamedTuple):
    """A validated work plane: ``origin`` [m] and orthonormal ``x``, ``y``, ``z``, each ``(3,)``."""

    origin: FloatArray
    x: FloatArray
    y: FloatArray
    z: FloatArray


#: A work plane as given by the user, or already validated.
Plane = PlaneLike | PlaneAxes


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` for two 3-vectors (``np.cross`` is ten times slower on one pair)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(vector: FloatArray) -> FloatArray:
    r"""Cross-product matrix ``[v]_\times`` with ``[v]_\times w = v \times w``, shape ``(3, 3)``."""
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unit_vector(vector: FloatArray, what: str) -> FloatArray:
    """``vector / |vector|``, shape ``(3,)``; refuses a zero or non-finite vector."""
    array = np.asarray(vector, dtype=float)
    norm = float(np.sqrt(array @ array)) if array.shape == (3,) else 0.0
    if array.shape != (3,) or not np.isfinite(norm) or norm < 1e-9:
        raise InvalidParameter(f"{what} = {vector!r}: expected a finite non-zero 3-vector")
    return array / norm


def plane_axes(plane: Plane) -> PlaneAxes:
    """``(o_w, e_x, e_y, e_z)`` of a work plane, each of shape ``(3,)``.

    A :class:`PlaneAxes` is returned as it is (already validated), so tasks validate their
    plane once and pass the result on every tick.

    Raises:
        InvalidParameter: the origin is unset (``None``) or the axes are not orthonormal.
    """
    if isinstance(plane, PlaneAxes):
        return plane
    if plane.origin is None:
        raise InvalidParameter(
            "work plane origin is None: resolve it (e.g. the hands' start height) before "
            "measuring agent states"
        )
    origin = np.asarray(plane.origin, dtype=float)
    if origin.shape != (3,) or not np.all(np.isfinite(origin)):
        raise InvalidParameter(f"work plane origin = {plane.origin!r}: expected 3 finite numbers")
    ex = unit_vector(plane.x_axis, "work plane x_axis")
    ey = unit_vector(plane.y_axis, "work plane y_axis")
    if abs(float(ex @ ey)) > 1e-6:
        raise InvalidParameter(
            f"work plane axes are not orthogonal: x_axis . y_axis = {float(ex @ ey):.3g}"
        )
    return PlaneAxes(origin, ex, ey, cross(ex, ey))


def _heading(
    configuration: Configuration, hand_frame: Frame, heading_axis: FloatArray, plane: Plane
) -> tuple[FloatArray, FloatArray, float, float, tuple[FloatArray, ...]]:
    axes = plane_axes(plane)
    _, ex, ey, _ = axes
    axis_world = configuration.get_frame_rotation(hand_frame) @ unit_vector(
        heading_axis, "heading_axis"
    )
    ax, ay = float(axis_world @ ex), float(axis_world @ ey)
    if np.hypot(ax, ay) < MIN_HEADING_PROJECTION:
        raise InvalidParameter(
            f"heading axis of {hand_frame!r} is normal to the work plane (its projection has "
            f"norm {np.hypot(ax, ay):.3g} < {MIN_HEADING_PROJECTION:g}): theta is undefined; "
            "choose another heading axis or work plane"
        )
    return axis_world, configuration.get_frame_position(hand_frame), ax, ay, axes


def hand_state(
    configuration: Configuration, hand_frame: Frame, heading_axis: FloatArray, plane: Plane
) -> FloatArray:
    r"""Unicycle state ``[x, y, \theta]`` [m, m, rad] of a hand in the work plane, shape ``(3,)``.

    Raises:
        InvalidParameter: the projected heading axis vanishes (``theta`` undefined).
    """
    _, position, ax, ay, (origin, ex, ey, _) = _heading(
        configuration, hand_frame, heading_axis, plane
    )
    offset = position - origin
    return np.array([offset @ ex, offset @ ey, np.arctan2(ay, ax)])


def hand_state_jacobian(
    configuration: Configuration, hand_frame: Frame, heading_axis: FloatArray, plane: Plane
) -> FloatArray:
    r"""Jacobian of :func:`hand_state`, shape ``(3, nv)`` (EQUATIONS.md §D.1).

    .. math::
        \dot x = e_x^T J^v_H\dot q,\quad \dot y = e_y^T J^v_H\dot q,\quad
        \dot\theta = \frac{(\bar a\cdot e_x)\,e_y^T-(\bar a\cdot e_y)\,e_x^T}{\|\bar a\|^2}
        \,[a]_\times^T J^\omega_H\,\dot q ,

    with ``\bar a`` the heading axis projected on the plane (``\dot a = \omega\times a``).

    Raises:
        InvalidParameter: the projected heading axis vanishes (``theta`` undefined).
    """
    axis_world, _, ax, ay, (_, ex, ey, _) = _heading(
        configuration, hand_frame, heading_axis, plane
    )
    jacobian = configuration.get_frame_jacobian(hand_frame)
    row_theta = (ax * ey - ay * ex) / (ax * ax + ay * ay)
    result = np.empty((3, configuration.nv))
    result[0] = ex @ jacobian[:3]
    result[1] = ey @ jacobian[:3]
    result[2] = (row_theta @ skew(axis_world).T) @ jacobian[3:]
    return result


def plane_normal_in_hand(
    configuration: Configuration, hand_frame: Frame, plane: Plane
) -> FloatArray:
    """The work-plane normal seen from the hand, ``b = R_H^T e_z``, shape ``(3,)``.

    Store it at the start as the tilt reference ``b_ref`` of :func:`out_of_plane_state`.
    """
    _, _, _, ez = plane_axes(plane)
    return configuration.get_frame_rotation(hand_frame).T @ ez


def out_of_plane_state(
    configuration: Configuration,
    hand_frame: Frame,
    plane: Plane,
    normal_in_hand_reference: FloatArray,
) -> FloatArray:
    r"""Height and tilt ``[z, \tau_x, \tau_y]`` [m, rad, rad] of a hand, shape ``(3,)``.

    ``z = (p_H - o_w)\cdot e_z``; ``\tau`` as in the module docstring, zero when the hand's
    tilt equals the one at which ``normal_in_hand_reference`` was taken.
    """
    origin, ex, ey, ez = plane_axes(plane)
    reference = unit_vector(normal_in_hand_reference, "normal_in_hand_reference")
    c = configuration.get_frame_rotation(hand_frame) @ reference
    tilt = cross(ez, c)
    height = (configuration.get_frame_position(hand_frame) - origin) @ ez
    return np.array([height, tilt @ ex, tilt @ ey])


def out_of_plane_jacobian(
    configuration: Configuration,
    hand_frame: Frame,
    plane: Plane,
    normal_in_hand_reference: FloatArray,
) -> FloatArray:
    r"""Jacobian of :func:`out_of_plane_state`, shape ``(3, nv)``.

    .. math::
        \dot z = e_z^T J^v_H\dot q,\qquad
        \frac{d}{dt}(e_z\times c) = -[e_z]_\times [c]_\times J^\omega_H\,\dot q
        \quad(\dot c = \omega\times c),

    projected on ``e_x`` and ``e_y``; at the reference (``c = e_z``) the tilt rows are
    ``e_x^T J^\omega_H`` and ``e_y^T J^\omega_H``.
    """
    _, ex, ey, ez = plane_axes(plane)
    reference = unit_vector(normal_in_hand_reference, "normal_in_hand_reference")
    c = configuration.get_frame_rotation(hand_frame) @ reference
    jacobian = configuration.get_frame_jacobian(hand_frame)
    tilt_map = -skew(ez) @ skew(c)
    result = np.empty((3, configuration.nv))
    result[0] = ez @ jacobian[:3]
    result[1] = (ex @ tilt_map) @ jacobian[3:]
    result[2] = (ey @ tilt_map) @ jacobian[3:]
    return result
