r"""Numerics shared by the compiled laws (numba): what ``math`` offers Python but not numba.

:func:`wrap_angle` is ``math.remainder`` by :math:`2\pi` with :math:`-\pi` sent to
:math:`\pi` (:func:`dualnav.navigation.core.wrap_angle`, EQUATIONS.md §0), and
:func:`exact_sum` is ``math.fsum``: both give the Python functions' bits, so the compiled
laws (``finger_kernel``, ``nonholonomic_kernel``) reproduce the former Python code exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["exact_sum", "wrap_angle"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def wrap_angle(angle: float) -> float:
    r"""``angle`` wrapped to :math:`(-\pi, \pi]` [rad]: ``math.remainder`` by :math:`2\pi`.

    ``fmod`` is exact, and so is the one correction by :math:`2\pi` (Sterbenz), so the
    result is the IEEE remainder of :func:`dualnav.navigation.core.wrap_angle` bit for bit.
    """
    r = np.fmod(angle, _TWO_PI)
    if r > _PI:
        r -= _TWO_PI
    elif r < -_PI:
        r += _TWO_PI
    return _PI if r == -_PI else r


@njit(cache=True)
def exact_sum(values: np.ndarray, m: int, partials: np.ndarray) -> float:
    """``math.fsum(values[:m])``: CPython's algorithm, correctly rounded, the same bits.

    Shewchuk's exact partial sums, then their sum from the top with CPython's half-even
    correction across partials. An infinite term gives that infinity (NaN for ``inf`` and
    ``-inf``, or a NaN term); CPython's ``OverflowError`` for a finite intermediate
    overflow is NaN here (unreachable for the logs of this module: they are below 746 in
    magnitude).

    Args:
        values: the terms (at least ``m``).
        m: how many of them to sum.
        partials: scratch space of ``m`` floats.
    """
    count = 0
    special = 0.0
    inf_sum = 0.0
    for idx in range(m):
        x = values[idx]
        x_save = x
        kept = 0
        for j in range(count):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[kept] = lo
                kept += 1
            x = hi
        count = kept
        if x != 0.0:
            if not math.isfinite(x):
                if math.isfinite(x_save):
                    return math.nan  # CPython: "intermediate overflow in fsum"
                if math.isinf(x_save):
                    inf_sum += x_save
                special += x_save
                count = 0
            else:
                partials[count] = x
                count += 1
    if special != 0.0:
        return math.nan if math.isnan(inf_sum) else special
    hi = 0.0
    if count > 0:
        count -= 1
        hi = partials[count]
        lo = 0.0
        while count > 0:
            x = hi
            count -= 1
            y = partials[count]
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                break
        if count > 0 and (
            (lo < 0.0 and partials[count - 1] < 0.0) or (lo > 0.0 and partials[count - 1] > 0.0)
        ):
            y = lo * 2.0
            x = hi + y
            if y == x - hi:
                hi = x
    return hi
