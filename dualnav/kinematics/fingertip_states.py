r"""Fingertip agent states relative to their hand, and their Jacobians (EQUATIONS.md §D.1, §D.4).

A fingertip ``j`` of hand ``H`` is a holonomic agent of §B whose state is its position
relative to the hand, expressed in the hand frame:

.. math::  r_H = R_H^T\,(p_j - p_H),\qquad
    \dot r_H = R_H^T\big(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H\big)\dot q .

The arm's joints drop out of this Jacobian exactly when the hand is rigid, as law (12)
assumes. For planar fingers (§B) the state is the pair of finger-plane coordinates
``q_{j0} = [r_H\cdot f_x,\ r_H\cdot f_y]`` with ``f_x, f_y`` axes of the hand frame.

:class:`FingertipSet` evaluates many fingertips at once, each in its own basis ``B`` (rows
``f_x, f_y, f_n`` of a finger plane, or the identity for the hand frame): positions
``B\,r_H`` and Jacobians ``B\,\dot r_H/\dot q``, each in one compiled loop
(:func:`relative_states`, :func:`relative_jacobians`) over the frame placements of the
:class:`~dualnav.kinematics.Configuration`, computed once per update.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.agent_states import unit_vector
from dualnav.kinematics.configuration import Configuration, Frame
from dualnav.kinematics.tracking import VersionCache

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


@njit(cache=True)
def relative_states(
    placements: FloatArray,
    tips: NDArray[np.int64],
    hands: NDArray[np.int64],
    bases: FloatArray,
    local: FloatArray,
    to_local: FloatArray,
    offsets: FloatArray,
) -> None:
    r"""``B R_H^T (p_j - p_H)``, ``B R_H^T`` and ``p_j - p_H`` of every fingertip, in place.

    Args:
        placements: every frame's ``[R (column-major), p]``, ``(nframes, 12)``
            (:meth:`~dualnav.kinematics.Configuration.placements`).
        tips: each fingertip's frame index, ``(N,)``.
        hands: each fingertip's hand frame index, ``(N,)``.
        bases: each fingertip's basis ``B``, ``(N, 3, 3)``.
        local: output, ``(N, 3)`` [m].
        to_local: output, ``(N, 3, 3)``.
        offsets: output, ``(N, 3)`` [m], in the world frame.
    """
    for i in range(tips.shape[0]):
        tip, hand = placements[tips[i]], placements[hands[i]]
        for c in range(3):
            offsets[i, c] = tip[9 + c] - hand[9 + c]
        for r in range(3):
            for c in range(3):  # (B R^T)[r, c] = sum_k B[r, k] R[c, k], R[c, k] at 3 k + c
                to_local[i, r, c] = (
                    bases[i, r, 0] * hand[c] + bases[i, r, 1] * hand[3 + c]
                ) + bases[i, r, 2] * hand[6 + c]
        for r in range(3):
            local[i, r] = (
                to_local[i, r, 0] * offsets[i, 0]
                + to_local[i, r, 1] * offsets[i, 1]
                + to_local[i, r, 2] * offsets[i, 2]
            )


@njit(cache=True)
def relative_jacobians(
    joint: FloatArray,
    placements: FloatArray,
    tips: NDArray[np.int64],
    to_local: FloatArray,
    mask: FloatArray,
    out: FloatArray,
) -> None:
    r"""``B R_H^T (J^v_O - [p_j]_\times J^\omega)(S_j - S_H)`` of every fingertip, into ``out``.

    Args:
        joint: the joint Jacobians ``[J^v_O; J^\omega]`` in the world frame, ``(6, nv)``.
        placements: every frame's ``[R (column-major), p]``, ``(nframes, 12)``: the
            fingertips' world positions ``p_j`` [m] are read from it.
        tips: each fingertip's frame index, ``(N,)``.
        to_local: ``B R_H^T`` of each fingertip, ``(N, 3, 3)``.
        mask: ``S_j - S_H``, 1 on the joints between the hand and the fingertip, ``(N, nv)``.
        out: output, ``(N, 3, nv)``.
    """
    n, nv = mask.shape
    for i in range(n):
        tip = tips[i]
        px, py, pz = placements[tip, 9], placements[tip, 10], placements[tip, 11]
        a, b = to_local[i, 0], to_local[i, 1]
        c = to_local[i, 2]
        for j in range(nv):
            m = mask[i, j]
            if m == 0.0:
                out[i, 0, j] = out[i, 1, j] = out[i, 2, j] = 0.0
                continue
            wx, wy, wz = joint[3, j], joint[4, j], joint[5, j]
            vx = (joint[0, j] - (py * wz - pz * wy)) * m
            vy = (joint[1, j] - (pz * wx - px * wz)) * m
            vz = (joint[2, j] - (px * wy - py * wx)) * m
            out[i, 0, j] = a[0] * vx + a[1] * vy + a[2] * vz
            out[i, 1, j] = b[0] * vx + b[1] * vy + b[2] * vz
            out[i, 2, j] = c[0] * vx + c[1] * vy + c[2] * vz


class _Binding:
    """A fingertip set's frame indices in a model, and the joints that move them."""

    def __init__(
        self,
        configuration: Configuration,
        hand_frames: Sequence[Frame],
        tip_frames: Sequence[Frame],
    ) -> None:
        self.model = configuration.model
        self.hands = np.array([configuration.get_frame_id(f) for f in hand_frames], dtype=np.int64)
        self.tips = np.array([configuration.get_frame_id(f) for f in tip_frames], dtype=np.int64)
        # S_j - S_H: the joints between each hand and its fingertip, (N, nv)
        self.mask = np.array(
            [
                configuration.support_mask(tip) - configuration.support_mask(hand)
                for hand, tip in zip(hand_frames, tip_frames, strict=True)
            ]
        ).reshape(len(tip_frames), configuration.nv)


class FingertipSet:
    r"""Fingertips relative to their hands, evaluated together (EQUATIONS.md §D.1).

    Args:
        hand_frames: the hand frame of each fingertip.
        tip_frames: the fingertip frames, same length.
        bases: rotation ``B`` of each fingertip from the hand frame to the coordinates
            used, shape ``(N, 3, 3)``; ``None``: the hand frame itself.

    Values are cached per configuration update: asking twice in one tick costs nothing,
    and :meth:`shared` hands the same set to every task and limit naming the same
    fingertips in the same bases, so they share that work too.
    """

    _registry: ClassVar[weakref.WeakValueDictionary[tuple, FingertipSet]] = (
        weakref.WeakValueDictionary()
    )

    @classmethod
    def shared(
        cls,
        hand_frames: Sequence[Frame],
        tip_frames: Sequence[Frame],
        bases: FloatArray | None = None,
    ) -> FingertipSet:
        """The live set with these frames and bases, or a new one (same arguments)."""
        key = (
            tuple(hand_frames),
            tuple(tip_frames),
            None if bases is None else np.asarray(bases, dtype=float).tobytes(),
        )
        found = cls._registry.get(key)
        if found is None:
            found = cls._registry[key] = cls(hand_frames, tip_frames, bases)
        return found

    def __init__(
        self,
        hand_frames: Sequence[Frame],
        tip_frames: Sequence[Frame],
        bases: FloatArray | None = None,
    ) -> None:
        if len(hand_frames) != len(tip_frames):
            raise InvalidParameter(
                f"{len(hand_frames)} hand frames for {len(tip_frames)} fingertips: expected "
                "one hand frame per fingertip"
            )
        count = len(tip_frames)
        self.hand_frames = tuple(hand_frames)
        self.tip_frames = tuple(tip_frames)
        self.bases = np.tile(np.eye(3), (count, 1, 1)) if bases is None else np.array(bases)
        if self.bases.shape != (count, 3, 3):
            raise InvalidParameter(
                f"fingertip bases have shape {self.bases.shape}: expected ({count}, 3, 3)"
            )
        self.bases = np.ascontiguousarray(self.bases, dtype=float)
        self._binding: _Binding | None = None
        self._states = VersionCache()
        self._jacobians = VersionCache()

    def __len__(self) -> int:
        return len(self.tip_frames)

    def _bind(self, configuration: Configuration) -> _Binding:
        """The fingertips' frame indices in ``configuration``'s model (looked up once).

        Keyed on the model: a reference to the configuration would keep the QP's cache
        entry for it (weakly keyed on it) alive.
        """
        binding = self._binding
        if binding is None or binding.model is not configuration.model:
            binding = self._binding = _Binding(configuration, self.hand_frames, self.tip_frames)
        return binding

    def indices(
        self, configuration: Configuration
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]:
        """The fingertips' and hands' frame indices ``(N,)`` and ``S_j - S_H`` ``(N, nv)``."""
        binding = self._bind(configuration)
        return binding.tips, binding.hands, binding.mask

    def states(self, configuration: Configuration) -> tuple[FloatArray, FloatArray, FloatArray]:
        r"""``(positions, to_local, offsets)`` of every fingertip.

        ``B r_H`` ``(N, 3)``, ``B R_H^T`` ``(N, 3, 3)`` and ``p_j - p_H`` in the world frame
        ``(N, 3)``.
        """
        state = self._states.get(configuration)
        if state is None:
            binding = self._bind(configuration)
            count = len(self.tip_frames)
            state = (np.empty((count, 3)), np.empty((count, 3, 3)), np.empty((count, 3)))
            relative_states(
                configuration.placements(), binding.tips, binding.hands, self.bases, *state
            )
            self._states.put(configuration, state)
        return state  # type: ignore[return-value]

    def positions(self, configuration: Configuration) -> FloatArray:
        """Fingertip positions ``B R_H^T (p_j - p_H)`` [m], shape ``(N, 3)``."""
        return self.states(configuration)[0]

    def jacobians(self, configuration: Configuration) -> FloatArray:
        r"""Jacobians of :meth:`positions`, shape ``(N, 3, nv)``.

        .. math::  B\,R_H^T\big(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H\big)
            = B\,R_H^T\big(J^v_O - [p_j]_\times J^\omega\big)(S_j - S_H)

        (the hand's terms cancel on the joints that move both: see
        :mod:`~dualnav.kinematics.configuration` for ``J^v_O``, ``J^\omega``, ``S``).
        """
        jacobian = self._jacobians.get(configuration)
        if jacobian is None:
            binding = self._bind(configuration)
            _, to_local, _ = self.states(configuration)
            joint = configuration.joint_jacobians()
            jacobian = np.empty((len(self.tip_frames), 3, joint.shape[1]))
            relative_jacobians(
                joint, configuration.placements(), binding.tips, to_local, binding.mask, jacobian
            )
            self._jacobians.put(configuration, jacobian)
        return jacobian  # type: ignore[return-value]


def fingertip_position(
    configuration: Configuration, hand_frame: Frame, tip_frame: Frame
) -> FloatArray:
    r"""Fingertip position in the hand frame, ``R_H^T (p_j - p_H)`` [m], shape ``(3,)``."""
    return FingertipSet([hand_frame], [tip_frame]).positions(configuration)[0]


def fingertip_jacobian(
    configuration: Configuration, hand_frame: Frame, tip_frame: Frame
) -> FloatArray:
    r"""Jacobian of :func:`fingertip_position`, shape ``(3, nv)`` (EQUATIONS.md §D.1).

    .. math::  R_H^T\big(J^v_j - J^v_H + [p_j - p_H]_\times J^\omega_H\big).
    """
    return FingertipSet([hand_frame], [tip_frame]).jacobians(configuration)[0]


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
