"""A loaded robot: Pinocchio models, its dualnav description and its neutral configuration."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from dualnav.errors import FrameNotFound, format_names
from dualnav.robot_models.description import HandDescription, RobotDescription

FloatArray = NDArray[np.float64]


class Robot:
    """A robot as dualnav drives it (built by :func:`dualnav.robot_models.load_robot`).

    Loaded robots are cached and shared: treat the Pinocchio models as read-only and
    create your own ``pin.Data`` with ``robot.model.createData()``.

    Attributes:
        model: the kinematic model (fixed base; the description's extra frames added).
        collision_model: collision geometry.
        visual_model: visual geometry.
        description: the checked :class:`RobotDescription`.
        q_neutral: the neutral configuration, inside the joint limits, shape ``(nq,)``
            (read-only).
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        visual_model: pin.GeometryModel,
        description: RobotDescription,
        q_neutral: FloatArray,
    ) -> None:
        self.model = model
        self.collision_model = collision_model
        self.visual_model = visual_model
        self.description = description
        q = np.array(q_neutral, dtype=float)
        if q.shape != (model.nq,):
            raise ValueError(f"q_neutral has shape {q.shape}, expected ({model.nq},)")
        q.setflags(write=False)
        self._q_neutral = q

    @property
    def q_neutral(self) -> FloatArray:
        """The neutral configuration [rad or m], shape ``(nq,)``; read-only."""
        return self._q_neutral

    @property
    def name(self) -> str:
        """The robot's name (from its description)."""
        return self.description.name

    @property
    def hands(self) -> tuple[HandDescription, ...]:
        """The hands of the description, in file order."""
        return self.description.hands

    def hand(self, name: str) -> HandDescription:
        """The hand called ``name`` (see :meth:`RobotDescription.hand`)."""
        return self.description.hand(name)

    def frame_names(self) -> list[str]:
        """All frame names of the model except ``universe``, in model order."""
        return [frame.name for frame in self.model.frames][1:]

    def frame_id(self, name: str) -> int:
        """Index of frame ``name`` in ``model.frames``.

        Raises:
            FrameNotFound: no such frame; the message lists the frames that exist.
        """
        if not self.model.existFrame(name):
            raise FrameNotFound(
                f"frame {name!r} not found in robot {self.name}; its frames are: "
                + format_names(self.frame_names())
            )
        return int(self.model.getFrameId(name))

    def joint_ids(self, names: Iterable[str]) -> tuple[int, ...]:
        """Indices of the joints ``names`` in ``model.joints``.

        Raises:
            FrameNotFound: a name is not a joint; the message lists the joints that exist.
        """
        ids = []
        for name in names:
            if not self.model.existJointName(name):
                raise FrameNotFound(
                    f"joint {name!r} not found in robot {self.name}; its joints are: "
                    + format_names(list(self.model.names)[1:])
                )
            ids.append(int(self.model.getJointId(name)))
        return tuple(ids)

    def q_indices(self, names: Iterable[str]) -> NDArray[np.intp]:
        """Positions of the joints ``names`` in a configuration vector ``q``, shape ``(n,)``."""
        return np.array([self.model.joints[j].idx_q for j in self.joint_ids(names)], dtype=np.intp)

    def v_indices(self, names: Iterable[str]) -> NDArray[np.intp]:
        """Positions of the joints ``names`` in a velocity vector, shape ``(n,)``."""
        return np.array([self.model.joints[j].idx_v for j in self.joint_ids(names)], dtype=np.intp)

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, nq={self.model.nq}, hands="
            + ", ".join(f"{h.name}:{len(h.fingers)} fingers" for h in self.hands)
            + ")"
        )
