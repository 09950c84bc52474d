r"""Fresh kinematics for one joint configuration, computed once per tick (EQUATIONS.md §D.1).

A :class:`Configuration` is the one object every task, limit and agent-state extraction
takes (modelled on pink's ``Configuration``): it owns a copy of the Pinocchio data, keeps
``q`` read-only, and runs forward kinematics and the joint Jacobians once in
:meth:`Configuration.update`. Frame Jacobians are read in the world-aligned frame
(``pin.LOCAL_WORLD_ALIGNED``): the rows are ``[linear; angular]`` with

.. math::  v_F = J^v_F\,\dot q,\qquad \omega_F = J^\omega_F\,\dot q ,

where ``v_F`` is the velocity of the frame origin and ``omega_F`` its angular velocity, both
expressed in the world frame.

**Frame placements.** After each update, the first request computes every frame's
placement once (``pin.updateFramePlacements``); :meth:`Configuration.placements` is then
an ``(nframes, 12)`` array of them, ``[R (column-major), p]`` per frame: a view of
Pinocchio's own frame placements (no copy) when their memory has that layout (it has, for
``SE3`` of doubles; checked frame by frame at construction), else a copy refreshed per
update. Compiled consumers (the fingertips, the hand-frame tasks) read any frame from it
by index without a Python call per frame. Every frame asked for
once (by name, index or :meth:`track_frames`) is also *tracked*:
:meth:`Configuration.tracked_positions` gathers the positions ``(T, 3)`` of all tracked
frames at once. Frame Jacobians are computed once per update and frame
(``pin.getFrameJacobian``); batched consumers (the fingertips, the hand-frame tasks) use
the joint Jacobians ``J = [J^v_O; J^\omega]`` of ``pin.computeJointJacobians`` directly
(world frame, ``J^v_O`` the velocity of the point at the world origin), with

.. math::  J^v_F = \big(J^v_O - [p_F]_\times J^\omega\big)\,S_F,\qquad J^\omega_F = J^\omega S_F ,

``S_F`` the 0/1 diagonal of :meth:`Configuration.support_mask` selecting the joints that
move the frame (what ``pin.getFrameJacobian`` does frame by frame).
"""

from __future__ import annotations

import ctypes
import itertools
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import FrameNotFound, InvalidParameter, format_names

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.intp]
Frame = str | int

#: ``p @ SKEW_BASIS`` reshaped to ``(3, 3)`` is the cross-product matrix ``[p]_x``.
SKEW_BASIS = np.zeros((3, 9))
SKEW_BASIS[2, 1] = SKEW_BASIS[0, 5] = SKEW_BASIS[1, 6] = -1.0
SKEW_BASIS[1, 2] = SKEW_BASIS[2, 3] = SKEW_BASIS[0, 7] = 1.0


#: Versions are unique over all configurations: a version names one state of one of them.
_VERSIONS = itertools.count(1)
#: Bytes of one ``pin.SE3``: a 3x3 rotation (column-major) then a translation, in doubles.
_SE3_BYTES = 12 * 8


@njit(cache=True)
def all_finite(values: FloatArray) -> bool:
    """``np.isfinite(values).all()`` for a 1-D array, compiled (5x cheaper on a tick's q)."""
    for k in range(values.shape[0]):
        if not math.isfinite(values[k]):
            return False
    return True


@njit(cache=True)
def all_within(values: FloatArray, bound: float) -> bool:
    """``(np.abs(values) <= bound).all()`` for a 1-D array (a NaN fails), compiled."""
    for k in range(values.shape[0]):
        if not abs(values[k]) <= bound:
            return False
    return True


@njit(cache=True)
def vector_step(q: FloatArray, velocity: FloatArray, dt: float, out: FloatArray) -> bool:
    """``out = q + velocity * dt``, as numpy evaluates it, if every velocity is finite.

    One compiled pass for the check and the sum (a model whose joints all have one
    coordinate: Pinocchio's integration is this sum).
    """
    for k in range(velocity.shape[0]):
        if not math.isfinite(velocity[k]):
            return False
    for k in range(q.shape[0]):
        out[k] = q[k] + velocity[k] * dt
    return True


def placement_view(data: pin.Data, nframes: int) -> FloatArray | None:
    """A read-only ``(nframes, 12)`` view of ``data.oMf``, or ``None`` if its layout differs.

    Row ``f`` is ``[R (column-major, 9), p (3)]`` of frame ``f``. The view is taken only
    after checking, frame by frame, that Pinocchio's placements are contiguous ``SE3`` of
    that layout; it keeps ``data`` alive and stays valid as long as ``data.oMf`` is not
    resized (Pinocchio's algorithms never resize it).
    """
    if nframes == 0:
        return None
    base = data.oMf[0].rotation.ctypes.data
    for frame in range(nframes):
        placement = data.oMf[frame]
        rotation, translation = placement.rotation, placement.translation
        start = base + frame * _SE3_BYTES
        if not (
            rotation.dtype == np.float64
            and translation.dtype == np.float64
            and rotation.ctypes.data == start
            and rotation.strides == (8, 24)
            and translation.ctypes.data == start + 72
            and translation.strides == (8,)
        ):
            return None
    buffer = (ctypes.c_double * (12 * nframes)).from_address(base)
    buffer.owner = data  # type: ignore[attr-defined]  # the view's base keeps data alive
    # a read-only base: the view cannot be made writeable into Pinocchio's memory
    return np.frombuffer(memoryview(buffer).toreadonly(), dtype=np.float64).reshape(nframes, 12)


def jacobian_view(data: pin.Data) -> FloatArray | None:
    """A read-only ``(6, nv)`` view of ``data.J`` (column-major, as Pinocchio stores it).

    ``None`` if its memory is not laid out so (or it is empty).

    Like :func:`placement_view`'s, its base keeps ``data`` alive; it stays valid as long as
    ``data.J`` is not resized (Pinocchio's algorithms never resize it).
    """
    jacobians = data.J  # eigenpy's view of the Eigen matrix: it would not keep data alive
    rows, cols = jacobians.shape
    if jacobians.size == 0 or jacobians.strides != (8, 8 * rows):
        return None  # pragma: no cover - not Pinocchio's layout: the caller copies
    buffer = (ctypes.c_double * jacobians.size).from_address(jacobians.ctypes.data)
    buffer.owner = data
    flat = np.frombuffer(memoryview(buffer).toreadonly(), dtype=np.float64)
    return flat.reshape(cols, rows).T


class Configuration:
    """Joint configuration of a robot with its forward kinematics and Jacobians.

    Args:
        model: the Pinocchio model (shared, never modified).
        data: Pinocchio data to copy (a fresh one is created when ``None``).
        q: joint configuration, shape ``(nq,)``; ``pin.neutral(model)`` when ``None``.

    Attributes:
        version: a new number at every update, unique over all configurations: objects
            caching values computed at a configuration store it and compare.

    Raises:
        InvalidParameter: ``q`` has the wrong shape or is not finite.
    """

    def __init__(
        self, model: pin.Model, data: pin.Data | None = None, q: FloatArray | None = None
    ) -> None:
        self.model = model
        self._data = model.createData() if data is None else data.copy()
        self.version = 0
        self._frame_ids: dict[str, int] = {}
        self._rows: dict[int, int] = {}  # frame id -> row of the tracked arrays
        self._tracked: list[int] = []
        # views of the tracked frames' translations and rotations in self.data.oMf
        self._translation_views: list[FloatArray] = []
        self._rotation_views: list[FloatArray] = []
        self._views: dict[Frame, tuple[FloatArray, FloatArray]] = {}  # frame_views, by frame
        self._tracked_ids = np.zeros(0, dtype=np.intp)
        self._positions: FloatArray | None = None
        self._frame_jacobians: dict[int, FloatArray] = {}
        self._joint_jacobians: FloatArray | None = None
        self._supports: dict[int, FloatArray] = {}
        self._placements_fresh = self._joints_fresh = False
        self._q = np.empty(model.nq)
        self._q_view = self._q.view()  # what q returns: read-only, updated in place with _q
        self._q_view.flags.writeable = False
        self._nv = int(model.nv)  # read a few times a tick: the model does not change
        # every joint one coordinate (revolute, prismatic): q (+) v = q + v, as pin.integrate
        self._vector_space = all(n == 1 for n in list(model.nqs)[1:]) and all(
            n == 1 for n in list(model.nvs)[1:]
        )
        self._scratch: Configuration | None = None
        self._velocity_names: tuple[str, ...] | None = None
        view = placement_view(self._data, model.nframes)
        # without a view of Pinocchio's placements, a copy refreshed from per-frame views
        self._placement_copy: FloatArray | None = None
        if view is None:
            self._placement_copy = np.zeros((model.nframes, 12))
            view = self._placement_copy.view()
            view.flags.writeable = False
        self._placements = view
        self.update(pin.neutral(model) if q is None else q)

    @property
    def data(self) -> pin.Data:
        """This configuration's own Pinocchio data (read its fields; do not replace it).

        Fixed for the configuration's life: :meth:`placements` is a view of its frame
        placements.
        """
        return self._data

    def __deepcopy__(self, memo: dict) -> Configuration:
        """:meth:`copy` (the same model, its own data and placement view)."""
        return self.copy()

    def __reduce__(self) -> tuple:
        """Pickled as its model, data and ``q``; rebuilt through the constructor."""
        return (Configuration, (self.model, self._data, self._q.copy()))

    @property
    def q(self) -> FloatArray:
        """Joint configuration, shape ``(nq,)`` (a read-only view)."""
        return self._q_view

    @property
    def nq(self) -> int:
        """Dimension of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector (the QP variable)."""
        return self._nv

    def _set_q(self, q: FloatArray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != self._q.shape or not all_finite(q):
            raise InvalidParameter(
                f"q has shape {q.shape} (finite: {bool(np.all(np.isfinite(q)))}): expected "
                f"{self.model.nq} finite numbers (the model's nq)"
            )
        self._q[:] = q
        self.version = next(_VERSIONS)
        self._placements_fresh = False
        self._frame_jacobians.clear()

    def update(self, q: FloatArray | None = None) -> None:
        """Set ``q`` (if given) and run forward kinematics and the joint Jacobians once.

        Frame placements and Jacobians are then read on demand (see the module docstring).

        Args:
            q: new configuration, shape ``(nq,)``; ``None`` recomputes at the current one.
        """
        self._set_q(self._q if q is None else q)
        pin.computeJointJacobians(self.model, self._data, self._q)
        self._joints_fresh = True

    def update_placements(self, q: FloatArray) -> None:
        """Set ``q`` and compute the frame placements only; Jacobians follow lazily when asked.

        Cheaper than :meth:`update` when only positions are needed (the safety step of
        :func:`dualnav.kinematics.safe_step` checks constraints this way).
        """
        self._set_q(q)
        pin.framesForwardKinematics(self.model, self._data, self._q)  # one call, not two
        self._joints_fresh = False
        if self._placement_copy is None:  # the view reads them: up to date
            self._positions = None
            self._placements_fresh = True

    # ------------------------------------------------------------------ frames
    def get_frame_id(self, frame: Frame) -> int:
        """Index of ``frame`` (a name or an index) in the model.

        Raises:
            FrameNotFound: no frame has this name; the message lists the frames that exist.
        """
        if isinstance(frame, (int, np.integer)):
            if not 0 <= int(frame) < self.model.nframes:
                raise FrameNotFound(
                    f"frame index {frame} is out of range: the model has "
                    f"{self.model.nframes} frames"
                )
            return int(frame)
        frame_id = self._frame_ids.get(frame)
        if frame_id is None:
            if not self.model.existFrame(frame):
                names = [f.name for f in self.model.frames]
                raise FrameNotFound(
                    f"frame {frame!r} not found in the model; existing frames: "
                    f"{format_names(names)}"
                )
            frame_id = int(self.model.getFrameId(frame))
            self._frame_ids[frame] = frame_id
        return frame_id

    def track_frames(self, frames: Sequence[Frame]) -> IndexArray:
        """Rows of ``frames`` in the tracked arrays, shape ``(len(frames),)``.

        Frames not tracked yet are added; their data are then computed at every update
        (when asked for), together with the other tracked frames.

        Raises:
            FrameNotFound: a frame does not exist (the message lists those that do).
        """
        return np.array([self.track_frame(frame) for frame in frames], dtype=np.intp)

    def track_frame(self, frame: Frame) -> int:
        """Row of one frame in the tracked arrays (see :meth:`track_frames`)."""
        frame_id = frame if type(frame) is int else self.get_frame_id(frame)
        row = self._rows.get(frame_id)
        if row is None:
            frame_id = self.get_frame_id(frame_id)  # checks an integer's range
            row = self._rows[frame_id] = len(self._tracked)
            self._tracked.append(frame_id)
            self._tracked_ids = np.array(self._tracked, dtype=np.intp)
            placement = self.data.oMf[frame_id]  # a reference: its arrays are views
            self._translation_views.append(placement.translation)
            self._rotation_views.append(placement.rotation)
            self._positions = None
        return row

    def placements(self) -> FloatArray:
        """Every frame's placement in the world frame, ``(nframes, 12)``, read-only.

        Row ``f`` is ``[R (column-major, 9), p (3)]`` of frame ``f`` (``R[r, c]`` at
        ``3 c + r``) [m]; up to date. Overwritten in place at the next update (a view of
        Pinocchio's data, see the module docstring): for compiled readers within a tick,
        do not keep it.
        """
        if not self._placements_fresh:
            self._refresh_placements()
        return self._placements

    def _refresh_placements(self) -> None:
        pin.updateFramePlacements(self.model, self._data)
        placements = self._placement_copy
        if placements is not None:  # Pinocchio's layout is not ours: copy frame by frame
            for frame, placement in enumerate(self.data.oMf):
                placements[frame, :9] = placement.rotation.ravel(order="F")
                placements[frame, 9:] = placement.translation
        self._positions = None
        self._placements_fresh = True

    def tracked_positions(self) -> FloatArray:
        """Positions of the tracked frames in the world frame [m], ``(T, 3)``.

        Read-only, replaced (not overwritten) at the next update.
        """
        placements = self.placements()
        if self._positions is None:
            positions = placements[self._tracked_ids, 9:]
            positions.flags.writeable = False
            self._positions = positions
        return self._positions

    def frame_views(self, frame: Frame) -> tuple[FloatArray, FloatArray]:
        """Position ``(3,)`` and rotation ``(3, 3)`` of ``frame``: views of Pinocchio's data.

        Up to date, valid until the next update; for compiled per-frame arithmetic. Do not
        write to them.
        """
        cacheable = type(frame) is str or type(frame) is int  # not 5.0, which == 5
        views = self._views.get(frame) if cacheable else None
        if views is None:
            row = self.track_frame(frame)  # checks the frame
            views = (self._translation_views[row], self._rotation_views[row])
            if cacheable:
                self._views[frame] = views
        self.placements()  # brings the placements up to date
        return views

    def tracked_rotations(self, rows: Sequence[int] | IndexArray) -> FloatArray:
        """Rotations to the world frame of the tracked frames in ``rows``, ``(k, 3, 3)``.

        Gathered for these rows only (most tracked frames are points whose rotation nobody
        reads); a new array.
        """
        self.placements()  # brings the placements up to date
        views = self._rotation_views
        return np.array([views[row] for row in rows]).reshape(-1, 3, 3)

    def _joints_ready(self) -> None:
        if not self._joints_fresh:
            pin.computeJointJacobians(self.model, self._data, self._q)
            self._joints_fresh = True

    def joint_jacobians(self) -> FloatArray:
        r"""The joint Jacobians ``[J^v_O; J^\omega]`` in the world frame, ``(6, nv)`` (read-only).

        ``J^v_O`` is the velocity of the point at the world origin. A view of Pinocchio's
        ``data.J`` (column-major, no copy): up to date, overwritten in place at the next
        update (as :meth:`placements`); copy it to keep it. (NumPy products with it may
        differ in the last bits from a C-ordered copy's: another BLAS routine runs.)
        """
        self._joints_ready()
        if self._joint_jacobians is None:
            view = jacobian_view(self._data)
            if view is None:  # pragma: no cover - another layout: a read-only copy per call
                copy = np.asfortranarray(self._data.J).copy(order="F")
                copy.flags.writeable = False
                return copy
            self._joint_jacobians = view
        return self._joint_jacobians

    def support_mask(self, frame: Frame) -> FloatArray:
        """1 for the velocity coordinates of the joints moving ``frame``, else 0, ``(nv,)``."""
        frame_id = self.get_frame_id(frame)
        mask = self._supports.get(frame_id)
        if mask is None:
            mask = np.zeros(self.model.nv)
            for joint_id in self.model.supports[self.model.frames[frame_id].parentJoint]:
                joint = self.model.joints[joint_id]
                mask[joint.idx_v : joint.idx_v + joint.nv] = 1.0
            mask.flags.writeable = False
            self._supports[frame_id] = mask
        return mask

    def frame_jacobian(self, frame: Frame) -> FloatArray:
        r"""World-aligned Jacobian ``[J^v; J^\omega]`` of ``frame``, ``(6, nv)``, read-only.

        Computed once per update (``pin.getFrameJacobian``) and shared: do not keep it
        beyond the next update.
        """
        frame_id = self.get_frame_id(frame)
        jacobian = self._frame_jacobians.get(frame_id)
        if jacobian is None:
            self.placements()  # the placement the Jacobian is taken at
            self._joints_ready()
            jacobian = pin.getFrameJacobian(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            jacobian.flags.writeable = False
            self._frame_jacobians[frame_id] = jacobian
        return jacobian

    def get_transform_frame_to_world(self, frame: Frame) -> pin.SE3:
        """Placement of ``frame`` in the world frame (a copy)."""
        position, rotation = self.get_frame_placement(frame)
        return pin.SE3(np.array(rotation), np.array(position))

    def get_frame_placement(self, frame: Frame) -> tuple[FloatArray, FloatArray]:
        """Position ``(3,)`` [m] and rotation ``(3, 3)`` of ``frame`` in the world frame.

        Read-only copies.
        """
        row = self.track_frame(frame)
        position, rotation = self.tracked_positions()[row].copy(), self.tracked_rotations([row])[0]
        position.flags.writeable = rotation.flags.writeable = False
        return position, rotation

    def get_frame_position(self, frame: Frame) -> FloatArray:
        """Position of the origin of ``frame`` in the world frame [m], ``(3,)`` (read-only)."""
        return self.get_frame_placement(frame)[0]

    def get_frame_rotation(self, frame: Frame) -> FloatArray:
        """Rotation ``R`` of ``frame`` to the world frame, ``(3, 3)`` (read-only)."""
        return self.get_frame_placement(frame)[1]

    def get_frame_jacobian(self, frame: Frame) -> FloatArray:
        r"""World-aligned Jacobian of ``frame``: ``[J^v; J^\omega]``, shape ``(6, nv)`` (read-only).

        A copy of :meth:`frame_jacobian`.
        """
        jacobian = self.frame_jacobian(frame).copy()
        jacobian.flags.writeable = False
        return jacobian

    # ------------------------------------------------------------------ motion
    def integrate(self, velocity: FloatArray, dt: float) -> FloatArray:
        r"""The configuration reached by moving at ``velocity`` for ``dt``: ``q \oplus \dot q\,dt``.

        Args:
            velocity: joint velocity, shape ``(nv,)`` [rad/s or m/s].
            dt: step [s], > 0.

        Returns:
            The new configuration, shape ``(nq,)`` (``pin.integrate``; ``q`` is unchanged).
        """
        velocity = np.asarray(velocity, dtype=float)
        if (
            self._vector_space
            and velocity.shape == self._q.shape
            and isinstance(dt, float)
            and 0.0 < dt < math.inf
        ):
            q_next = np.empty(self._nv)  # the same sum as Pinocchio's, without its call
            if vector_step(self._q, velocity, dt, q_next):
                return q_next
        if velocity.shape != (self._nv,) or not all_finite(velocity):
            raise InvalidParameter(
                f"velocity has shape {velocity.shape}: expected {self._nv} finite numbers"
            )
        if not (math.isfinite(dt) and dt > 0.0):
            raise InvalidParameter(f"dt = {dt!r}: expected a finite step > 0 [s]")
        if self._vector_space:
            return self._q + velocity * dt
        return pin.integrate(self.model, self._q, velocity * dt)

    def integrate_inplace(self, velocity: FloatArray, dt: float) -> None:
        """Integrate ``velocity`` for ``dt`` and :meth:`update` at the result."""
        self.update(self.integrate(velocity, dt))

    def velocity_names(self) -> tuple[str, ...]:
        """A name per velocity coordinate: the joint name (``name[k]`` for multi-DoF joints)."""
        if self._velocity_names is None:
            names = [""] * self.model.nv
            for joint_id in range(1, self.model.njoints):
                joint = self.model.joints[joint_id]
                for k in range(joint.nv):
                    suffix = f"[{k}]" if joint.nv > 1 else ""
                    names[joint.idx_v + k] = self.model.names[joint_id] + suffix
            self._velocity_names = tuple(names)
        return self._velocity_names

    def copy(self) -> Configuration:
        """An independent configuration at the same ``q`` (same model, copied data)."""
        return Configuration(self.model, self.data, self._q)

    def scratch(self) -> Configuration:
        """A private second configuration of the same model, reused between calls.

        Used to evaluate constraints at a candidate configuration without touching this one.
        """
        if self._scratch is None:
            self._scratch = Configuration(self.model, self.data, self._q)
        return self._scratch

    def __repr__(self) -> str:
        return f"Configuration(model={self.model.name!r}, nq={self.nq}, nv={self.nv})"
