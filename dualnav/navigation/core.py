r"""The common numerical core of every navigation function (EQUATIONS.md §0).

Every navigation function of dualnav has the form

.. math::

    \phi = \frac{N}{(N^k + B)^{1/k}}, \qquad B = \prod_m b_m > 0,

with ``N >= 0`` the goal term and ``b_m`` the obstacle or pseudo-obstacle factors. With the
papers' exponents (k = 80, 90) ``N**k`` under- or overflows for ordinary distances, so
:func:`navigation_function` evaluates it in the log domain (§0):

.. math::

    L = \operatorname{logaddexp}(k \ln N, \ln B), \quad c = e^{-L/k}, \quad
    1 - w = e^{\ln B - L},

    \phi = N c, \qquad
    \nabla\phi = c\Big[(1-w)\nabla N - \frac{N}{k}\sum_m e^{\ln B - \ln b_m - L}\nabla b_m\Big].

Nothing divides by a vanishing factor, and at ``N = 0`` it returns ``phi = 0`` and
``grad = B**(-1/k) grad N``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from dualnav.errors import ConstraintViolation, InvalidParameter

FloatArray = NDArray[np.float64]
T = TypeVar("T")


@dataclass(frozen=True)
class NavigationValue:
    """A navigation function's value and gradient at one state.

    Attributes:
        phi: value in [0, 1).
        gradient: gradient with respect to the agent's own coordinates, shape ``(n,)``.
        log_b: ``ln B`` of the obstacle product.
    """

    phi: float
    gradient: FloatArray
    log_b: float


_new_object = object.__new__
_set_attribute = object.__setattr__


def frozen_from_fields(cls: type[T], fields: dict[str, Any]) -> T:
    """An instance of the frozen dataclass ``cls`` holding ``fields``, without its ``__init__``.

    ``fields`` names every field, in the class's order. A frozen dataclass's ``__init__``
    sets its fields one ``object.__setattr__`` at a time, a third of a call of a compiled
    law; this sets the instance's ``__dict__`` at once. The result is the same object
    (class, fields, ``==``, ``repr``, frozen): the laws' tests compare it with the
    constructor's.
    """
    instance = _new_object(cls)
    _set_attribute(instance, "__dict__", fields)
    return instance


def wrap_angle(angle: float) -> float:
    r"""Wrap an angle to :math:`(-\pi, \pi]` (EQUATIONS.md §0) [rad]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def sgn(x: float) -> float:
    """The seed's sign: +1 for ``x >= 0``, -1 otherwise (EQUATIONS.md §0)."""
    return 1.0 if x >= 0.0 else -1.0


def check_factors(names: Sequence[str], values: Sequence[float]) -> None:
    """Raise :class:`ConstraintViolation` naming the first factor that is not > 0 or finite."""
    for name, value in zip(names, values, strict=False):
        if not value > 0.0:  # also catches NaN
            raise ConstraintViolation(name, value)


def navigation_function(
    goal_term: float,
    goal_gradient: FloatArray,
    factors: Sequence[float],
    factor_gradients: Sequence[FloatArray],
    k: float,
    factor_names: Sequence[str] | None = None,
) -> NavigationValue:
    r"""Evaluate :math:`\phi = N/(N^k+\prod b_m)^{1/k}` and its gradient stably (§0).

    Args:
        goal_term: ``N >= 0``.
        goal_gradient: :math:`\nabla N`, shape ``(n,)``.
        factors: the factors ``b_m``, each > 0.
        factor_gradients: :math:`\nabla b_m`, each shape ``(n,)``.
        k: exponent, > 1.
        factor_names: names used in the error raised for a factor <= 0.

    Returns:
        The value and the gradient.

    Raises:
        ConstraintViolation: a factor is <= 0 (collision or violated constraint) or NaN.
        InvalidParameter: the goal term is negative or not finite.
    """
    if not (math.isfinite(goal_term) and goal_term >= 0.0):
        raise InvalidParameter(f"goal term N = {goal_term!r}: expected a finite number >= 0")
    n_factors = len(factors)
    log_b_m = [0.0] * n_factors
    for m, b in enumerate(factors):
        if not b > 0.0:
            name = factor_names[m] if factor_names is not None else f"factor {m}"
            raise ConstraintViolation(name, b)
        log_b_m[m] = math.log(b)
    log_b = math.fsum(log_b_m)
    grad_n = np.asarray(goal_gradient, dtype=float)
    if goal_term <= 0.0:
        # At the goal: phi = 0, grad = B^(-1/k) grad N (§0).
        return NavigationValue(0.0, math.exp(-log_b / k) * grad_n, log_b)
    log_n = math.log(goal_term)
    big_l = float(np.logaddexp(k * log_n, log_b))
    c = math.exp(-big_l / k)
    one_minus_w = math.exp(log_b - big_l)
    gradient = one_minus_w * grad_n
    scale = goal_term / k
    for m in range(n_factors):
        weight = math.exp(log_b - log_b_m[m] - big_l)
        if weight != 0.0:
            gradient = gradient - (scale * weight) * np.asarray(factor_gradients[m], dtype=float)
    # exp(ln N - L/k) <= 1 by construction (L >= k ln N); N * c can round above 1.
    return NavigationValue(math.exp(log_n - big_l / k), c * gradient, log_b)
