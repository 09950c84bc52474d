r"""A fingertip whose law is flat at its start: it would not move in the run (§B.5, §B.6).

Law (12) is :math:`u = -K\nabla\phi`. When the obstacle function :math:`B` (the product of
the sector factors and, with a spacing, of :math:`\|q_i-q_j\|^2-s^2` for every other
fingertip) is negligible against the goal term :math:`\gamma^k`, :math:`\phi` is 1 to
many digits and its gradient vanishes (EQUATIONS.md §B.5's scale note: with k = 2 and
the papers' sizes, :math:`\gamma^k \gg G` away from the goal). Nothing is wrong with the
scenario file, but the finger stands still: that deserves a warning, not silence.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

from dualnav.errors import ConstraintViolation, DualnavWarning

__all__ = ["FLAT_PHI", "warn_flat_fingers"]

#: ``phi`` above ``1 - FLAT_PHI`` counts as flat (the law then barely acts).
FLAT_PHI = 1e-6
#: A fingertip that its start speed would move less than this fraction of the way to its
#: goal over the run is reported.
FLAT_PROGRESS = 0.01


def warn_flat_fingers(
    law: Any,
    rows: list[list[float]],
    labels: Sequence[str],
    duration: float,
    stacklevel: int = 3,
) -> None:
    """Warn (one :class:`~dualnav.errors.DualnavWarning`) about the flat fingers of a hand.

    Args:
        law: the hand's :class:`~dualnav.navigation.finger_law.FingerLaw`.
        rows: the fingertips' start positions relative to the hand [m], as lists.
        labels: a name per fingertip, for the message.
        duration: the run's duration [s].
        stacklevel: as for :func:`warnings.warn`.
    """
    gain = law.params.K
    flat = []
    for j, label in enumerate(labels):
        try:
            phi, gradient, _ = law.phi_and_gradient(j, rows)
        except ConstraintViolation:  # a start outside the set is refused elsewhere
            continue
        distance = math.dist(rows[j], law.goals[j].tolist())
        speed = gain * math.sqrt(sum(g * g for g in gradient))
        if phi > 1.0 - FLAT_PHI and distance > 1e-9 and speed * duration < FLAT_PROGRESS * distance:
            flat.append(
                f"{label} (phi = {phi:.12g}, |u| = {speed:.2g} m/s: {speed * duration:.2g} m in "
                f"the run, {distance:.3g} m from its goal)"
            )
    if flat:
        spacing = law.params.spacing
        warnings.warn(
            f"law (12) is flat at the start of {', '.join(flat)}: the fingertip will barely "
            f"move in the {duration:g} s run. Its obstacle "
            f"function B is negligible against the goal term gamma^k (k = {law.params.k:g}"
            + (f", with the spacing factors of s = {spacing:g} m" if spacing else "")
            + "; EQUATIONS.md §B.5): a larger k makes B count",
            DualnavWarning,
            stacklevel=stacklevel,
        )
