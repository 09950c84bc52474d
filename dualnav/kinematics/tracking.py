"""Per-configuration bookkeeping of batched consumers: frame rows and cached values.

Objects that evaluate many frames at once (fingertip sets, limits) look up their frames'
rows in a :class:`~dualnav.kinematics.Configuration` once (:class:`TrackedFrames`) and keep
what they computed at the last few configuration states (:class:`VersionCache`), so that
a tick's tasks, limits and safety check share one evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence

from dualnav.kinematics.configuration import Configuration, Frame, IndexArray


class TrackedFrames:
    """A fixed list of frames and their rows in each configuration's tracked arrays.

    The rows are looked up once per configuration (a few configurations at a time: the
    tick's and the safety step's scratch one), not on every tick.

    Args:
        frames: frame names or indices.
    """

    def __init__(self, frames: Sequence[Frame]) -> None:
        self.frames = tuple(frames)
        self._rows: dict[int, tuple[Configuration, IndexArray]] = {}

    def rows(self, configuration: Configuration) -> IndexArray:
        """Rows of the frames in ``configuration``, shape ``(len(frames),)``."""
        entry = self._rows.get(id(configuration))
        if entry is None or entry[0] is not configuration:
            if len(self._rows) >= 8:
                self._rows.pop(next(iter(self._rows)))
            entry = self._rows[id(configuration)] = (
                configuration,
                configuration.track_frames(self.frames),
            )
        return entry[1]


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
