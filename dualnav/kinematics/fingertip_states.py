r"""Fingertip agent states relative to their hand, and their Jacobians (EQUATIONS.md §D.1, §D.4).

A fingertip ``j`` of hand ``H`` is a holonomic agent of §B whose state is its position
relative to the hand, expressed in the hand frame:

.. math::  r_H = R_H^T\,(p_j - p_H),\qquad
    \dot r_H = R_H^T\big(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H\big)\dot q .

The arm's joints drop out of this Jacobian exactly when the hand is rigid, as law (12)
assumes. For planar fingers (§B) the state is the pair of finger-plane coordinates
``q_{j0} = [r_H\cdot f_x,\ r_H\cdot f_y]`` with ``f_x, f_y`` axes of the hand frame.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import skew, unit_vector
from dualnav.kinematics.configuration import Configuration, Frame

FloatArray = NDArray[np.float64]


def finger_plane_basis(plane_x: FloatArray, plane_y: FloatArray) -> FloatArray:
    r"""Rows ``[f_x; f_y; f_n]`` of a finger plane in the hand frame, shape ``(3, 3)``.

    ``f_n = f_x \times f_y`` is the plane normal.

    Raises:
        InvalidParameter: an axis is zero or the two axes are not orthogonal.
    """
    fx = unit_vector(plane_x, "finger plane x axis")
    fy = unit_vector(plane_y, "finger plane y axis")
    if abs(float(fx @ fy)) > 1e-6:
        raise InvalidParameter(
            f"finger plane axes are not orthogonal: f_x . f_y = {float(fx @ fy):.3g}"
        )
    return np.stack([fx, fy, np.cross(fx, fy)])


def fingertip_position(
    configuration: Configuration, hand_frame: Frame, tip_frame: Frame
) -> FloatArray:
    r"""Fingertip position in the hand frame, ``R_H^T (p_j - p_H)`` [m], shape ``(3,)``."""
    hand_position, hand_rotation = configuration.get_frame_placement(hand_frame)
    return hand_rotation.T @ (configuration.get_frame_position(tip_frame) - hand_position)


def fingertip_jacobian(
    configuration: Configuration, hand_frame: Frame, tip_frame: Frame
) -> FloatArray:
    r"""Jacobian of :func:`fingertip_position`, shape ``(3, nv)`` (EQUATIONS.md §D.1).

    .. math::  R_H^T\big(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H\big).
    """
    hand_position, hand_rotation = configuration.get_frame_placement(hand_frame)
    jacobian_hand = configuration.get_frame_jacobian(hand_frame)
    jacobian_tip = configuration.get_frame_jacobian(tip_frame)
    offset = configuration.get_frame_position(tip_frame) - hand_position
    in_world = jacobian_tip[:3] - jacobian_hand[:3] + skew(offset) @ jacobian_hand[3:]
    return hand_rotation.T @ in_world


def finger_plane_position(
    configuration: Configuration,
    hand_frame: Frame,
    tip_frame: Frame,
    plane_x: FloatArray,
    plane_y: FloatArray,
) -> FloatArray:
    r"""Finger-plane coordinates ``q_{j0} = [r_H\cdot f_x,\ r_H\cdot f_y]`` [m], shape ``(2,)``."""
    basis = finger_plane_basis(plane_x, plane_y)
    return basis[:2] @ fingertip_position(configuration, hand_frame, tip_frame)


def finger_plane_jacobian(
    configuration: Configuration,
    hand_frame: Frame,
    tip_frame: Frame,
    plane_x: FloatArray,
    plane_y: FloatArray,
) -> FloatArray:
    """Jacobian of :func:`finger_plane_position`: rows ``f_x, f_y`` of the relative one, (2, nv)."""
    basis = finger_plane_basis(plane_x, plane_y)
    return basis[:2] @ fingertip_jacobian(configuration, hand_frame, tip_frame)
