"""The compiled laws' shared numerics give the Python functions' bits (navigation.kernel_math)."""

from __future__ import annotations

import math

import numpy as np

from dualnav.navigation import kernel_math
from dualnav.navigation.core import wrap_angle


def test_exact_sum_is_math_fsum_bit_for_bit():
    rng = np.random.default_rng(11)
    cases = [[1e-16, 1.0, 1e16], [2.0**53, 1.0, 2.0**-60], [0.1] * 10, [1.5, -1.5], [math.inf, 1.0]]
    cases += [list(rng.normal(0.0, 1.0, 6) * 10.0 ** rng.integers(-20, 20, 6)) for _ in range(2000)]
    for values in cases:
        array = np.array(values)
        got = kernel_math.exact_sum(array, len(values), np.empty(len(values)))
        assert got == math.fsum(values), values


def test_wrap_angle_is_the_core_remainder_bit_for_bit():
    rng = np.random.default_rng(5)
    angles = list(rng.uniform(-50.0, 50.0, 20000)) + list(rng.normal(0.0, 1e6, 2000))
    angles += [k * math.pi for k in range(-7, 8)] + [0.0, -0.0, 1e12, -1e12, 2.0 * math.pi]
    for angle in angles:
        assert kernel_math.wrap_angle(angle) == wrap_angle(angle), angle
    assert kernel_math.wrap_angle(-math.pi) == math.pi
