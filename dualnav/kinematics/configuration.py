r"""Fresh kinematics for one joint configuration, computed once per tick (EQUATIONS.md §D.1).

A :class:`Configuration` is the one object every task, limit and agent-state extraction
takes (modelled on pink's ``Configuration``): it owns a copy of the Pinocchio data, keeps
``q`` read-only, and runs forward kinematics and the joint Jacobians once in
:meth:`Configuration.update`. Frame Jacobians are then read in the world-aligned frame
(``pin.LOCAL_WORLD_ALIGNED``): the rows are ``[linear; angular]`` with

.. math::  v_F = J^v_F\,\dot q,\qquad \omega_F = J^\omega_F\,\dot q ,

where ``v_F`` is the velocity of the frame origin and ``omega_F`` its angular velocity, both
expressed in the world frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dualnav.errors import FrameNotFound, InvalidParameter, format_names

FloatArray = NDArray[np.float64]
Frame = str | int


class Configuration:
    """Joint configuration of a robot with its forward kinematics and Jacobians.

    Args:
        model: the Pinocchio model (shared, never modified).
        data: Pinocchio data to copy (a fresh one is created when ``None``).
        q: joint configuration, shape ``(nq,)``; ``pin.neutral(model)`` when ``None``.

    Raises:
        InvalidParameter: ``q`` has the wrong shape or is not finite.
    """

    def __init__(
        self, model: pin.Model, data: pin.Data | None = None, q: FloatArray | None = None
    ) -> None:
        self.model = model
        self.data = model.createData() if data is None else data.copy()
        self._frame_ids: dict[str, int] = {}
        self._jacobians: dict[int, FloatArray] = {}
        self._placements: dict[int, tuple[FloatArray, FloatArray]] = {}
        self._jacobians_fresh = False
        self._q = np.empty(model.nq)
        self._scratch: Configuration | None = None
        self._velocity_names: tuple[str, ...] | None = None
        self.update(pin.neutral(model) if q is None else q)

    @property
    def q(self) -> FloatArray:
        """Joint configuration, shape ``(nq,)`` (a read-only view)."""
        view = self._q.view()
        view.flags.writeable = False
        return view

    @property
    def nq(self) -> int:
        """Dimension of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Dimension of the velocity vector (the QP variable)."""
        return int(self.model.nv)

    def _check_q(self, q: FloatArray) -> FloatArray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,) or not np.all(np.isfinite(q)):
            raise InvalidParameter(
                f"q has shape {q.shape} (finite: {bool(np.all(np.isfinite(q)))}): expected "
                f"{self.model.nq} finite numbers (the model's nq)"
            )
        return q

    def update(self, q: FloatArray | None = None) -> None:
        """Set ``q`` (if given) and run forward kinematics and the joint Jacobians once.

        Args:
            q: new configuration, shape ``(nq,)``; ``None`` recomputes at the current one.
        """
        if q is not None:
            self._q[:] = self._check_q(q)
        pin.computeJointJacobians(self.model, self.data, self._q)
        pin.updateFramePlacements(self.model, self.data)
        self._jacobians.clear()
        self._placements.clear()
        self._jacobians_fresh = True

    def update_placements(self, q: FloatArray) -> None:
        """Set ``q`` and compute frame placements only; Jacobians follow lazily when asked.

        Cheaper than :meth:`update` when only positions are needed (the safety step of
        :func:`dualnav.kinematics.safe_step` checks constraints this way).
        """
        self._q[:] = self._check_q(q)
        pin.forwardKinematics(self.model, self.data, self._q)
        pin.updateFramePlacements(self.model, self.data)
        self._jacobians.clear()
        self._placements.clear()
        self._jacobians_fresh = False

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

    def get_transform_frame_to_world(self, frame: Frame) -> pin.SE3:
        """Placement of ``frame`` in the world frame (a copy)."""
        return pin.SE3(self.data.oMf[self.get_frame_id(frame)])

    def get_frame_placement(self, frame: Frame) -> tuple[FloatArray, FloatArray]:
        """Position ``(3,)`` [m] and rotation ``(3, 3)`` of ``frame`` in the world frame.

        Read-only arrays, cached until the next update.
        """
        frame_id = self.get_frame_id(frame)
        placement = self._placements.get(frame_id)
        if placement is None:
            transform = self.data.oMf[frame_id]
            position, rotation = np.array(transform.translation), np.array(transform.rotation)
            position.flags.writeable = False
            rotation.flags.writeable = False
            placement = self._placements[frame_id] = (position, rotation)
        return placement

    def get_frame_position(self, frame: Frame) -> FloatArray:
        """Position of the origin of ``frame`` in the world frame [m], ``(3,)`` (read-only)."""
        return self.get_frame_placement(frame)[0]

    def get_frame_rotation(self, frame: Frame) -> FloatArray:
        """Rotation ``R`` of ``frame`` to the world frame, ``(3, 3)`` (read-only)."""
        return self.get_frame_placement(frame)[1]

    def get_frame_jacobian(self, frame: Frame) -> FloatArray:
        r"""World-aligned Jacobian of ``frame``: ``[J^v; J^\omega]``, shape ``(6, nv)`` (read-only).

        Computed once per :meth:`update` and cached.
        """
        frame_id = self.get_frame_id(frame)
        jacobian = self._jacobians.get(frame_id)
        if jacobian is None:
            if not self._jacobians_fresh:
                pin.computeJointJacobians(self.model, self.data, self._q)
                self._jacobians_fresh = True
            jacobian = pin.getFrameJacobian(
                self.model, self.data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            jacobian.flags.writeable = False
            self._jacobians[frame_id] = jacobian
        return jacobian

    def integrate(self, velocity: FloatArray, dt: float) -> FloatArray:
        r"""The configuration reached by moving at ``velocity`` for ``dt``: ``q \oplus \dot q\,dt``.

        Args:
            velocity: joint velocity, shape ``(nv,)`` [rad/s or m/s].
            dt: step [s], > 0.

        Returns:
            The new configuration, shape ``(nq,)`` (``pin.integrate``; ``q`` is unchanged).
        """
        velocity = np.asarray(velocity, dtype=float)
        if velocity.shape != (self.model.nv,) or not np.all(np.isfinite(velocity)):
            raise InvalidParameter(
                f"velocity has shape {velocity.shape}: expected {self.model.nv} finite numbers"
            )
        if not (np.isfinite(dt) and dt > 0.0):
            raise InvalidParameter(f"dt = {dt!r}: expected a finite step > 0 [s]")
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
