"""Per-configuration bookkeeping of batched consumers: frame rows and cached values.

Objects that evaluate many frames at once (limits) look up their frames' indices in the
model once (:class:`FrameIndices`) and read them from
:meth:`~dualnav.kinematics.Configuration.placements`, and keep what they computed at the
last few configuration states (:class:`VersionCache`), so that a tick's tasks, limits and
safety check share one evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dualnav.kinematics.configuration import Configuration, FloatArray, Frame, IndexArray


class FrameIndices:
    """A fixed list of frames and their indices in the model, looked up once per model.

    Keyed on the model, not on a configuration: the QP's cache holds its problems weakly
    keyed on the configuration, which a reference from a task or limit would keep alive.

    Args:
        frames: frame names or indices.
    """

    def __init__(self, frames: Sequence[Frame]) -> None:
        self.frames = tuple(frames)
        self._model: object = None
        self._ids = np.zeros(0, dtype=np.intp)
        self._masks: FloatArray | None = None

    def ids(self, configuration: Configuration) -> IndexArray:
        """Indices of the frames in ``configuration``'s model, shape ``(len(frames),)``.

        Raises:
            FrameNotFound: a frame does not exist (the message lists those that do).
        """
        if self._model is not configuration.model:
            self._ids = np.array(
                [configuration.get_frame_id(frame) for frame in self.frames], dtype=np.intp
            )
            self._masks = None
            self._model = configuration.model
        return self._ids

    def support_masks(self, configuration: Configuration) -> FloatArray:
        """Each frame's :meth:`~dualnav.kinematics.Configuration.support_mask`, ``(n, nv)``."""
        ids = self.ids(configuration)
        if self._masks is None:
            self._masks = np.array([configuration.support_mask(i) for i in ids]).reshape(
                len(ids), configuration.nv
            )
        return self._masks


class VersionCache:
    """Values computed at the last few configuration states, keyed by their ``version``.

    A tick evaluates at its configuration and at the safety step's candidate (another
    configuration): keeping both means neither evaluation pushes out the other.

    Args:
        size: how many states to keep.
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._entries: dict[int, object] = {}

    def get(self, configuration: Configuration) -> object | None:
        """The value stored at this state of ``configuration``, or ``None``."""
        return self._entries.get(configuration.version)

    def put(self, configuration: Configuration, value: object) -> None:
        """Store ``value`` for this state of ``configuration``, dropping the oldest."""
        entries = self._entries
        if len(entries) >= self.size:
            entries.pop(next(iter(entries)))
        entries[configuration.version] = value
