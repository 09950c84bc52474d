"""What dualnav needs to know about a robot beyond its URDF: hands, fingers, axes, plane.

A :class:`RobotDescription` is a frozen value object. It is written as a TOML file beside
the URDF (see the README, "Robot descriptions") and checked against the Pinocchio model
when the robot is loaded (:func:`dualnav.robot_models.load_robot`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import RobotDescriptionError

FloatArray = NDArray[np.float64]


def _unit(vector: object, what: str) -> FloatArray:
    try:
        array = np.asarray(vector, dtype=float)
    except (TypeError, ValueError) as error:
        raise RobotDescriptionError(f"{what} = {vector!r}: expected 3 finite numbers") from error
    shown = array.tolist()  # a list reads better than numpy's repr in a message
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise RobotDescriptionError(f"{what} = {shown}: expected 3 finite numbers")
    norm = float(np.linalg.norm(array))
    if norm < 1e-9:
        raise RobotDescriptionError(f"{what} = {shown}: expected a non-zero vector")
    return array / norm


def _optional_offset(
    parent: str | None, offset: object, owner: str, parent_key: str, offset_key: str
) -> FloatArray | None:
    """Check that ``parent`` and ``offset`` come together; return the offset as an array."""
    if (parent is None) != (offset is None):
        raise RobotDescriptionError(
            f"{owner}: {parent_key} = {parent!r}, {offset_key} = {offset!r}: "
            "expected both or neither"
        )
    if offset is None:
        return None
    array = np.asarray(offset, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise RobotDescriptionError(
            f"{owner}: {offset_key} = {offset!r}: expected 3 finite numbers"
        )
    return array


@dataclass(frozen=True)
class SectorDescription:
    """A fingertip's default allowed set, relative to its hand (EQUATIONS.md §B.3, §D.4).

    Attributes:
        center_deg: sector centre in the finger plane [deg] (planar fingers).
        half_angle_deg: half opening angle [deg], in (0, 180).
        d_min: minimum fingertip distance from the hand origin [m].
        d_max: maximum fingertip distance from the hand origin [m].
    """

    center_deg: float
    half_angle_deg: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        if not 0.0 < self.half_angle_deg < 180.0:
            raise RobotDescriptionError(
                f"half_angle_deg = {self.half_angle_deg!r}: expected a value in (0, 180)"
            )
        if not 0.0 <= self.d_min < self.d_max:
            raise RobotDescriptionError(
                f"d_min = {self.d_min!r}, d_max = {self.d_max!r}: expected 0 <= d_min < d_max"
            )


@dataclass(frozen=True)
class FingerDescription:
    """One finger chain of a hand.

    Attributes:
        name: short name, unique within the hand (``"index"``).
        tip_frame: the fingertip frame in the URDF, or (with ``tip_parent``) the name of the
            operational frame the loader adds to the model.
        joints: the finger's joints, base to tip.
        sector: its default allowed set.
        direction: nominal direction ``n_j`` in the hand frame (3-D fingers, §D.4);
            for planar fingers it is derived from ``sector.center_deg`` and the plane axes.
        tip_parent: optional frame the fingertip point is attached to (for URDFs without
            fingertip frames); the loader adds the frame ``tip_frame`` there.
        tip_offset: the fingertip point in ``tip_parent``'s frame [m], shape ``(3,)``;
            given exactly when ``tip_parent`` is.
    """

    name: str
    tip_frame: str
    joints: tuple[str, ...]
    sector: SectorDescription
    direction: FloatArray | None = None
    tip_parent: str | None = None
    tip_offset: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.direction is not None:
            object.__setattr__(
                self, "direction", _unit(self.direction, f"finger {self.name}: direction")
            )
        offset = _optional_offset(
            self.tip_parent, self.tip_offset, f"finger {self.name}", "tip_parent", "tip_offset"
        )
        object.__setattr__(self, "tip_offset", offset)


@dataclass(frozen=True)
class HandDescription:
    """One end effector (a nonholonomic agent, §D.1) and its fingers.

    Attributes:
        name: ``"left"`` or ``"right"`` (any unique name).
        frame: the hand frame in the URDF.
        arm_joints: the arm's joints, base to hand.
        heading_axis: the axis ``a_i`` of the hand frame whose projection on the work plane
            gives the agent's heading, in the hand frame, shape ``(3,)``.
        finger_plane_x: axis ``f_x`` of the finger plane in the hand frame, shape ``(3,)``.
        finger_plane_y: axis ``f_y`` of the finger plane in the hand frame, shape ``(3,)``.
        fingers: the hand's fingers.
        finger_model: ``"planar"`` (fingertips move in the finger plane, §B) or ``"3d"``
            (§D.4).
        frame_parent: optional frame the hand frame is attached to (for URDFs without a
            palm frame); the loader adds the operational frame ``frame`` there, with the
            parent's orientation (the axes above are then the parent's axes).
        frame_offset: the hand frame origin in ``frame_parent``'s frame [m], shape ``(3,)``;
            given exactly when ``frame_parent`` is.
    """

    name: str
    frame: str
    arm_joints: tuple[str, ...]
    heading_axis: FloatArray
    finger_plane_x: FloatArray
    finger_plane_y: FloatArray
    fingers: tuple[FingerDescription, ...] = ()
    finger_model: str = "planar"
    frame_parent: str | None = None
    frame_offset: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "heading_axis", _unit(self.heading_axis, f"{self.name}: heading_axis")
        )
        offset = _optional_offset(
            self.frame_parent,
            self.frame_offset,
            f"hand {self.name}",
            "frame_parent",
            "frame_offset",
        )
        object.__setattr__(self, "frame_offset", offset)
        fx = _unit(self.finger_plane_x, f"{self.name}: finger_plane_x")
        fy = _unit(self.finger_plane_y, f"{self.name}: finger_plane_y")
        if abs(float(fx @ fy)) > 1e-6:
            raise RobotDescriptionError(
                f"hand {self.name}: finger_plane_x and finger_plane_y must be orthogonal "
                f"(their dot product is {float(fx @ fy):.3g})"
            )
        object.__setattr__(self, "finger_plane_x", fx)
        object.__setattr__(self, "finger_plane_y", fy)
        if self.finger_model not in ("planar", "3d"):
            raise RobotDescriptionError(
                f"hand {self.name}: finger_model = {self.finger_model!r}: expected 'planar' or '3d'"
            )
        names = [f.name for f in self.fingers]
        if len(set(names)) != len(names):
            raise RobotDescriptionError(f"hand {self.name}: duplicate finger names in {names}")

    @property
    def finger_plane_normal(self) -> FloatArray:
        """Normal ``f_x x f_y`` of the finger plane in the hand frame, shape ``(3,)``."""
        return np.cross(self.finger_plane_x, self.finger_plane_y)


@dataclass(frozen=True)
class WorkPlane:
    """The plane the hands move in (EQUATIONS.md §D.1), in the world frame.

    Attributes:
        origin: ``o_w`` [m], shape ``(3,)``; ``None``: on the normal through the world
            origin, at the hands' mean start height along it (§D.1: the horizontal plane
            at the hands' start height, ``(0, 0, mean z)`` for the default axes).
        x_axis: ``e_x``, shape ``(3,)``.
        y_axis: ``e_y``, shape ``(3,)``, orthogonal to ``e_x``.
    """

    origin: FloatArray | None = None
    x_axis: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    y_axis: FloatArray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))

    def __post_init__(self) -> None:
        # The callers prefix these messages with "work_plane: " (the file's key).
        ex = _unit(self.x_axis, "x_axis")
        ey = _unit(self.y_axis, "y_axis")
        if abs(float(ex @ ey)) > 1e-6:
            raise RobotDescriptionError(
                f"x_axis = {np.asarray(self.x_axis, dtype=float).tolist()} and y_axis = "
                f"{np.asarray(self.y_axis, dtype=float).tolist()} must be orthogonal "
                f"(dot product of the unit vectors {float(ex @ ey):.3g})"
            )
        object.__setattr__(self, "x_axis", ex)
        object.__setattr__(self, "y_axis", ey)
        if self.origin is not None:
            origin = np.asarray(self.origin, dtype=float)
            if origin.shape != (3,) or not np.all(np.isfinite(origin)):
                raise RobotDescriptionError(
                    f"origin = {origin.tolist()}: expected 3 finite numbers"
                )
            object.__setattr__(self, "origin", origin)

    @property
    def normal(self) -> FloatArray:
        """``e_z = e_x x e_y``, shape ``(3,)``."""
        return np.cross(self.x_axis, self.y_axis)


@dataclass(frozen=True)
class RobotDescription:
    """A dual-arm robot as dualnav sees it.

    Attributes:
        name: robot name (``"dualnav-bimanual"``).
        urdf: path of the URDF file.
        package_dirs: directories searched for ``package://`` URIs.
        hands: the end effectors, usually ``(left, right)``.
        neutral: joint name -> start position [rad or m]; joints not named start at 0
            (clipped into their limits).
        work_plane: the default work plane.
        srdf: optional SRDF path (reference postures).
        reference_posture: optional SRDF posture name used for ``neutral``.
        independent_mimic_joints: the URDF's mimic joints are meant to move independently
            (they do in any case; without it loading them draws a ``DualnavWarning``).
    """

    name: str
    urdf: Path
    package_dirs: tuple[Path, ...]
    hands: tuple[HandDescription, ...]
    neutral: dict[str, float] = field(default_factory=dict)
    work_plane: WorkPlane = field(default_factory=WorkPlane)
    srdf: Path | None = None
    reference_posture: str | None = None
    independent_mimic_joints: bool = False

    def hand(self, name: str) -> HandDescription:
        """The hand called ``name``; lists the hands that exist if there is none."""
        for hand in self.hands:
            if hand.name == name:
                return hand
        raise RobotDescriptionError(
            f"robot {self.name} has no hand {name!r}; its hands are: "
            + ", ".join(h.name for h in self.hands)
        )
