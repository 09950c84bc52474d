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

import math
from typing import NamedTuple, Protocol

import numpy as np
from numba import njit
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

    @property
    def origin(self) -> FloatArray | None: ...  # noqa: D102 - read-only members

    @property
    def x_axis(self) -> FloatArray: ...  # noqa: D102

    @property
    def y_axis(self) -> FloatArray: ...  # noqa: D102


class PlaneAxes(NamedTuple):
    """A validated work plane: ``origin`` [m] and orthonormal ``x``, ``y``, ``z``, each ``(3,)``."""

    origin: FloatArray
    x: FloatArray
    y: FloatArray
    z: FloatArray


class WorkPlaneAxes(NamedTuple):
    """A work plane given as its ``origin`` [m], ``x_axis`` and ``y_axis`` (to validate)."""

    origin: FloatArray | None
    x_axis: FloatArray
    y_axis: FloatArray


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


def plane_axes(plane: Plane, validate: bool = False) -> PlaneAxes:
    """``(o_w, e_x, e_y, e_z)`` of a work plane, each of shape ``(3,)``.

    A :class:`PlaneAxes` is returned as it is (already validated), so tasks validate their
    plane once and pass the result on every tick; ``validate=True`` checks it again (and
    recomputes ``e_z``), for planes given by users.

    Raises:
        InvalidParameter: the origin is unset (``None``) or the axes are not orthonormal.
    """
    if isinstance(plane, PlaneAxes):
        if not validate:
            return plane
        plane = WorkPlaneAxes(plane.origin, plane.x, plane.y)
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


@njit(cache=True)
def _hand_state_into(
    position: FloatArray,
    rotation: FloatArray,
    heading_axis: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    origin: FloatArray,
    state: FloatArray,
    rows: FloatArray,
) -> float:
    """Write ``[x, y, theta]`` and ``M`` ``(3, 6)``; return the projected axis' squared norm.

    Nothing is written when that norm is below ``MIN_HEADING_PROJECTION**2``.
    """
    a = np.empty(3)
    for k in range(3):
        a[k] = rotation[k, 0] * heading_axis[0] + rotation[k, 1] * heading_axis[1]
        a[k] += rotation[k, 2] * heading_axis[2]
    ax = a[0] * ex[0] + a[1] * ex[1] + a[2] * ex[2]
    ay = a[0] * ey[0] + a[1] * ey[1] + a[2] * ey[2]
    norm2 = ax * ax + ay * ay
    if norm2 < MIN_HEADING_PROJECTION * MIN_HEADING_PROJECTION:
        return norm2
    ox, oy, oz = position[0] - origin[0], position[1] - origin[1], position[2] - origin[2]
    state[0] = ox * ex[0] + oy * ex[1] + oz * ex[2]
    state[1] = ox * ey[0] + oy * ey[1] + oz * ey[2]
    state[2] = math.atan2(ay, ax)
    r0 = (ax * ey[0] - ay * ex[0]) / norm2
    r1 = (ax * ey[1] - ay * ex[1]) / norm2
    r2 = (ax * ey[2] - ay * ex[2]) / norm2
    rows[:] = 0.0
    for k in range(3):
        rows[0, k] = ex[k]
        rows[1, k] = ey[k]
    rows[2, 3] = a[1] * r2 - a[2] * r1  # a x r
    rows[2, 4] = a[2] * r0 - a[0] * r2
    rows[2, 5] = a[0] * r1 - a[1] * r0
    return norm2


@njit(cache=True)
def _out_of_plane_into(
    position: FloatArray,
    rotation: FloatArray,
    reference: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    ez: FloatArray,
    origin: FloatArray,
    state: FloatArray,
    rows: FloatArray,
) -> None:
    """Write ``[z, tau_x, tau_y]`` and ``M`` ``(3, 6)`` (see :func:`out_of_plane_rows`)."""
    c = np.empty(3)
    for k in range(3):
        c[k] = rotation[k, 0] * reference[0] + rotation[k, 1] * reference[1]
        c[k] += rotation[k, 2] * reference[2]
    tx = ez[1] * c[2] - ez[2] * c[1]  # tilt = e_z x c
    ty = ez[2] * c[0] - ez[0] * c[2]
    tz = ez[0] * c[1] - ez[1] * c[0]
    ox, oy, oz = position[0] - origin[0], position[1] - origin[1], position[2] - origin[2]
    state[0] = ox * ez[0] + oy * ez[1] + oz * ez[2]
    state[1] = tx * ex[0] + ty * ex[1] + tz * ex[2]
    state[2] = tx * ey[0] + ty * ey[1] + tz * ey[2]
    rows[:] = 0.0
    for k in range(3):
        rows[0, k] = ez[k]
    rows[1, 3] = ey[1] * c[2] - ey[2] * c[1]  # e_y x c
    rows[1, 4] = ey[2] * c[0] - ey[0] * c[2]
    rows[1, 5] = ey[0] * c[1] - ey[1] * c[0]
    rows[2, 3] = c[1] * ex[2] - c[2] * ex[1]  # c x e_x
    rows[2, 4] = c[2] * ex[0] - c[0] * ex[2]
    rows[2, 5] = c[0] * ex[1] - c[1] * ex[0]


def hand_state_rows(
    configuration: Configuration, hand_frame: Frame, heading_axis: FloatArray, axes: PlaneAxes
) -> tuple[FloatArray, FloatArray]:
    r"""``[x, y, \theta]`` and the map ``M`` ``(3, 6)`` of its rate from the hand's twist.

    The Jacobian is ``M [J^v_H; J^\omega_H]``. The shared implementation of
    :func:`hand_state` and :func:`hand_state_jacobian` for a unit ``heading_axis`` and a
    validated plane (callers validate them once), compiled. The rate row of ``\theta`` is
    ``(a\times r)^T J^\omega_H`` with ``r`` the fraction of :func:`hand_state_jacobian`
    (``r^T [a]_\times^T = (a\times r)^T``).

    Raises:
        InvalidParameter: the projected heading axis vanishes (``theta`` undefined).
    """
    position, rotation = configuration.frame_views(hand_frame)
    state, rows = np.empty(3), np.empty((3, 6))
    norm2 = _hand_state_into(
        position, rotation, heading_axis, axes.x, axes.y, axes.origin, state, rows
    )
    if norm2 < MIN_HEADING_PROJECTION**2:
        raise InvalidParameter(
            f"heading axis of {hand_frame!r} is normal to the work plane (its projection has "
            f"norm {math.sqrt(norm2):.3g} < {MIN_HEADING_PROJECTION:g}): theta is undefined; "
            "choose another heading axis or work plane"
        )
    return state, rows


def hand_state(
    configuration: Configuration, hand_frame: Frame, heading_axis: FloatArray, plane: Plane
) -> FloatArray:
    r"""Unicycle state ``[x, y, \theta]`` [m, m, rad] of a hand in the work plane, shape ``(3,)``.

    Raises:
        InvalidParameter: the projected heading axis vanishes (``theta`` undefined).
    """
    axis = unit_vector(heading_axis, "heading_axis")
    return hand_state_rows(configuration, hand_frame, axis, plane_axes(plane))[0]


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
    axis = unit_vector(heading_axis, "heading_axis")
    rows = hand_state_rows(configuration, hand_frame, axis, plane_axes(plane))[1]
    return rows @ configuration.frame_jacobian(hand_frame)


def plane_normal_in_hand(
    configuration: Configuration, hand_frame: Frame, plane: Plane
) -> FloatArray:
    """The work-plane normal seen from the hand, ``b = R_H^T e_z``, shape ``(3,)``.

    Store it at the start as the tilt reference ``b_ref`` of :func:`out_of_plane_state`.
    """
    _, _, _, ez = plane_axes(plane)
    return configuration.get_frame_rotation(hand_frame).T @ ez


def out_of_plane_rows(
    configuration: Configuration, hand_frame: Frame, axes: PlaneAxes, reference: FloatArray
) -> tuple[FloatArray, FloatArray]:
    r"""``[z, \tau_x, \tau_y]`` and the map ``M`` ``(3, 6)`` of its rate from the hand's twist.

    The shared implementation of :func:`out_of_plane_state` and :func:`out_of_plane_jacobian`
    for a validated plane and a unit ``reference``, compiled. With ``c = R_H b_{ref}``, the
    tilt rows ``e_x^T M``, ``e_y^T M`` of ``M = -[e_z]_\times[c]_\times`` are
    ``(e_y\times c)^T`` and ``(c\times e_x)^T`` (``e_z\times e_x = e_y``,
    ``w^T[c]_\times = (w\times c)^T``).
    """
    position, rotation = configuration.frame_views(hand_frame)
    state, rows = np.empty(3), np.empty((3, 6))
    _out_of_plane_into(
        position, rotation, reference, axes.x, axes.y, axes.z, axes.origin, state, rows
    )
    return state, rows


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
    reference = unit_vector(normal_in_hand_reference, "normal_in_hand_reference")
    return out_of_plane_rows(configuration, hand_frame, plane_axes(plane), reference)[0]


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
    reference = unit_vector(normal_in_hand_reference, "normal_in_hand_reference")
    rows = out_of_plane_rows(configuration, hand_frame, plane_axes(plane), reference)[1]
    return rows @ configuration.frame_jacobian(hand_frame)
