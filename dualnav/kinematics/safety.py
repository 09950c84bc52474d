r"""The safety step: every constraint holds on the integrated configuration (EQUATIONS.md §D.3).

The barrier rows of §D.3 are linearizations: a step that satisfies
``-\nabla_q c\,\dot q \le \alpha c/\Delta t`` can still cross ``c = 0`` through the curvature
of ``c(q)`` (e.g. ``c_1 = d_{\max}^2-\rho^2`` is concave in the fingertip position, and the
fingertip position is nonlinear in ``q``). :func:`safe_step` therefore integrates the
command, evaluates every margin of every limit **exactly** on the integrated configuration
and, if one would go negative, halves the velocity and tries again, a few times; as a last
resort the step is refused (scale 0, the robot stays where it is).

The barrier rows keep a small safety offset inside each constraint (see
:class:`~dualnav.kinematics.BarrierLimit`), so in practice the step is rarely scaled: in our
random closed loops (EQUATIONS.md §D.3 tests) no tick needed it with a 1 % offset, against a
third of the ticks, and fingers frozen on their boundary, without the offset.

Acceptance rule: a margin that is ``>= 0`` now must stay ``>= 0``; a margin that is already
negative (a start outside the allowed set) must not decrease. Hence, from a feasible start,
every finger constraint stays ``>= 0`` along the closed loop by construction, and the joint
limits, whose bounds are exact after integration (see
:class:`~dualnav.kinematics.JointLimits`), hold exactly, since a scaled-down velocity stays
inside bounds that contain 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.limits.limit import Limit

FloatArray = NDArray[np.float64]


def checked_limits(limits: Sequence[Limit]) -> list[Limit]:
    """The limits :func:`safe_step` must check after a command clipped to the QP's bounds.

    A limit with ``exact_bounds`` holds exactly for any velocity inside its bounds (the
    joint limits, see :class:`~dualnav.kinematics.JointLimits`): checking it again is
    wasted work.
    """
    return [limit for limit in limits if not limit.exact_bounds]


def collect_margins(configuration: Configuration, limits: Sequence[Limit]) -> FloatArray:
    """Every limit's margins at ``configuration``, concatenated, shape ``(p,)``."""
    if not limits:
        return np.zeros(0)
    if len(limits) == 1:  # as concatenate would give it: a new 1-D float array
        margins = limits[0].compute_margins(configuration)
        if type(margins) is np.ndarray and margins.ndim == 1 and margins.dtype == np.float64:
            return margins
    margins = np.concatenate([limit.compute_margins(configuration) for limit in limits])
    return np.asarray(margins, dtype=float).reshape(-1)  # what the compiled checks read


@njit(cache=True)
def _all_nonnegative(margins: FloatArray) -> bool:
    """``(margins >= 0).all()`` (a NaN margin fails), compiled."""
    for k in range(margins.shape[0]):
        if not margins[k] >= 0.0:
            return False
    return True


@njit(cache=True)
def _all_at_least(margins: FloatArray, floor: FloatArray) -> bool:
    """``(margins >= floor).all()`` (a NaN margin fails), compiled: 5x cheaper on 12."""
    for k in range(margins.shape[0]):
        if not margins[k] >= floor[k]:
            return False
    return True


class SafetyCheck:
    """The safety step of one list of limits, kept between ticks (:func:`safe_step`).

    The first candidate of a tick is checked, when every limit has compiled margins
    (:meth:`~dualnav.kinematics.Limit.compiled_margins`, asked once per model), by calling
    those functions on the candidate's frame placements: the values
    :meth:`~dualnav.kinematics.Limit.compute_margins` would return, without its Python
    work per call. Otherwise, and for every halving, through ``compute_margins``.

    Args:
        limits: the limits whose margins must stay acceptable.
    """

    def __init__(self, limits: Sequence[Limit]) -> None:
        self.limits = list(limits)
        self._model: object = None
        self._functions: list[tuple[Any, tuple, slice]] | None = None
        self._size = 0
        self._first: FloatArray | None = None  # the first candidate's margins, reused

    def _bind(self, configuration: Configuration) -> None:
        functions: list[tuple[Any, tuple, slice]] = []
        start = 0
        for limit in self.limits:
            compiled = limit.compiled_margins(configuration)
            if compiled is None:
                break
            size = len(limit.margin_names())
            functions.append((compiled[0], compiled[1], slice(start, start + size)))
            start += size
        complete = len(functions) == len(self.limits)
        self._functions, self._size = (functions if complete else None), start
        self._first = np.empty(start)
        self._model = configuration.model

    def candidate_margins(self, candidate: Configuration) -> FloatArray:
        """Every limit's margins at ``candidate``, concatenated, shape ``(p,)`` (a new array)."""
        return self._margins_into(candidate, None)

    def _margins_into(self, candidate: Configuration, out: FloatArray | None) -> FloatArray:
        """:meth:`candidate_margins`, into ``out`` (this object's own scratch) if it fits."""
        if candidate.model is not self._model:
            self._bind(candidate)
        functions = self._functions
        if functions is None:
            return collect_margins(candidate, self.limits)
        margins = out if out is not None and out.shape == (self._size,) else np.empty(self._size)
        placements = candidate.placements()
        if len(functions) == 1:
            function, arguments, _ = functions[0]
            function(placements, *arguments, margins)
        else:
            for function, arguments, rows in functions:
                function(placements, *arguments, margins[rows])
        return margins

    def step(
        self, configuration: Configuration, velocity: FloatArray, dt: float, max_halvings: int = 8
    ) -> tuple[FloatArray, float]:
        """:func:`safe_step` with these limits."""
        if not (isinstance(max_halvings, (int, np.integer)) and max_halvings >= 0):
            raise InvalidParameter(
                f"max_halvings = {max_halvings!r}: expected a whole number >= 0 (how many "
                "times the safety step may halve the velocity)"
            )
        velocity = np.asarray(velocity, dtype=float)
        if not self.limits:  # nothing to check: the step as commanded
            return configuration.integrate(velocity, dt), 1.0
        floor = None  # min(margins now, 0): needed only when a candidate's margin is negative
        candidate = configuration.scratch()
        q_next = configuration.integrate(velocity, dt)
        candidate.update_placements(q_next)
        margins = self._margins_into(candidate, self._first)  # read in this call only
        if _all_nonnegative(margins):  # >= floor, which is <= 0 (a NaN margin is neither)
            return q_next, 1.0
        scale = 1.0
        for _ in range(max_halvings + 1):
            if scale != 1.0:  # the velocity halved
                q_next = configuration.integrate(scale * velocity, dt)
                candidate.update_placements(q_next)
                margins = collect_margins(candidate, self.limits)
            if floor is None:
                floor = np.minimum(collect_margins(configuration, self.limits), 0.0)
                if floor.shape != margins.shape:
                    raise InvalidParameter(
                        f"the limits' margins: {floor.size} at the configuration, "
                        f"{margins.size} at the candidate: expected the same number "
                        "(compute_margins)"
                    )
            if _all_at_least(margins, floor):
                return q_next, scale
            scale *= 0.5
        return np.array(configuration.q), 0.0


def safe_step(
    configuration: Configuration,
    velocity: FloatArray,
    dt: float,
    limits: Sequence[Limit],
    max_halvings: int = 8,
) -> tuple[FloatArray, float]:
    r"""Integrate ``velocity`` for ``dt``, scaled back until every margin is acceptable.

    Args:
        configuration: the current configuration (not modified).
        velocity: the commanded joint velocity, shape ``(nv,)``.
        dt: step [s].
        limits: the limits whose margins must stay acceptable.
        max_halvings: how many times the velocity may be halved before the step is refused.

    Returns:
        ``(q_next, scale)``: the accepted configuration ``q \oplus s\,\dot q\,\Delta t``,
        shape ``(nq,)``, and the scale ``s`` in ``{1, 1/2, ..., 2^{-max_halvings}, 0}``.
    """
    return SafetyCheck(limits).step(configuration, velocity, dt, max_halvings)
