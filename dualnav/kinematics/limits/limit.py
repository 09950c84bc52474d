r"""The base of every limit and constraint of the QP (EQUATIONS.md §D.3).

A limit contributes joint-velocity bounds ``(lb, ub)`` (:meth:`Limit.compute_qp_bounds`),
inequality rows ``G\dot q \le h`` (:meth:`Limit.compute_qp_inequalities`), or both, and
reports its *margins*: the quantities that must stay ``>= 0`` on every configuration the
robot reaches, used by :func:`dualnav.kinematics.safe_step`.

:class:`BarrierLimit` builds the discrete-time barrier rows of §D.3 from constraint
functions ``c(q) \ge 0`` and their gradients:

.. math::  -\nabla_q c\,\dot q \;\le\; \alpha\,\big(c(q) - m\big)/\Delta t,
    \qquad 0<\alpha\le 1 ,

with a safety offset ``m \ge 0`` (§D.3: "choose α and a safety margin so that linearization
error cannot cross the bound"). To first order the rows keep ``c`` above ``m``; the
second-order (curvature) error of one step, of order ``|\Delta p|^2``, then eats into
``m`` instead of crossing ``c = 0``. Whatever remains is caught exactly by the safety step
(:func:`dualnav.kinematics.safe_step`).

Each row is divided by ``\|\nabla_q c\|`` (the same half-space, better conditioned for the
solver, and the slack of the relaxed problem is then a velocity [m/s or rad/s] for every
row). A row whose gradient vanishes (the constraint does not depend on ``q`` locally) is
written as ``0 \le \max(\alpha c/\Delta t, 0)``, which always holds.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.configuration import Configuration
from dualnav.kinematics.term_plan import number

if TYPE_CHECKING:
    from dualnav.kinematics.term_plan import CompiledTerm

FloatArray = NDArray[np.float64]

#: Gradient norms below this make a barrier row vacuous (see :class:`BarrierLimit`).
MIN_GRADIENT_NORM = 1e-12


@njit(cache=True)
def barrier_rows(
    gradients: FloatArray,
    values: FloatArray,
    offsets: FloatArray,
    rate: float,
    G: FloatArray,
    h: FloatArray,
) -> None:
    r"""The normalized rows ``-\hat g\,\dot q \le \alpha (c - m)/(\Delta t\,\|g\|)``, in place.

    Args:
        gradients: ``g = \nabla_q c``, ``(p, nv)``.
        values: ``c``, ``(p,)``.
        offsets: ``m``, ``(p,)``, or ``(1,)`` for one offset for every row.
        rate: ``\alpha / \Delta t`` [1/s].
        G: output, ``(p, nv)``.
        h: output, ``(p,)``; a row whose ``\|g\|`` is below :data:`MIN_GRADIENT_NORM`
            is ``0 \le \max(\alpha (c - m)/\Delta t, 0)``.
    """
    p, nv = gradients.shape
    shared = offsets.shape[0] == 1
    for k in range(p):
        total = 0.0
        for j in range(nv):
            total += gradients[k, j] * gradients[k, j]
        norm = math.sqrt(total)
        bound = rate * (values[k] - (offsets[0] if shared else offsets[k]))
        scale = 0.0 if norm < MIN_GRADIENT_NORM else 1.0 / norm
        for j in range(nv):
            G[k, j] = gradients[k, j] * -scale
        h[k] = max(bound, 0.0) if norm < MIN_GRADIENT_NORM else bound * scale


class Limit(ABC):
    """A limit of the QP.

    Attributes:
        name: a short name used in reports (``"joint_limits"``, ``"fingers"``).
        hard: ``True`` when the limit is kept exactly even in the slack-relaxed problem.
        exact_bounds: ``True`` when any velocity inside this limit's bounds (and any
            scaled-down copy of it) keeps its margins acceptable after integration, so the
            safety step of :func:`~dualnav.kinematics.solve_ik` need not check them.
    """

    name: str = "limit"
    hard: bool = False
    exact_bounds: bool = False

    def compute_qp_bounds(
        self, configuration: Configuration, dt: float
    ) -> tuple[FloatArray, FloatArray] | None:
        """Joint-velocity bounds ``(lb, ub)``, each ``(nv,)``, or ``None`` (no bounds)."""
        return None

    def compute_qp_inequalities(
        self, configuration: Configuration, dt: float
    ) -> tuple[FloatArray, FloatArray] | None:
        r"""Rows ``(G, h)`` of ``G\dot q \le h``, shapes ``(m, nv)`` and ``(m,)``, or ``None``."""
        return None

    def row_names(self) -> tuple[str, ...]:
        """One name per row of :meth:`compute_qp_inequalities`."""
        return ()

    def compiled_term(self, configuration: Configuration) -> CompiledTerm | None:
        """This limit for the QP's compiled assembly (:mod:`~dualnav.kinematics.term_plan`).

        ``None`` (this default): the QP calls :meth:`compute_qp_bounds` and
        :meth:`compute_qp_inequalities` at every tick. A built-in limit returns its term
        (bounds, or a fixed number of rows), for its own class only, once per model.
        """
        return None

    def compiled_margins(self, configuration: Configuration) -> tuple[Any, tuple] | None:
        """:meth:`compute_margins` as a compiled function, for the safety step's candidates.

        ``None`` (this default): the safety step calls :meth:`compute_margins`. A built-in
        limit returns ``(function, arguments)`` for its own class only, once per model:
        ``function(placements, *arguments, out)`` writes its margins at a configuration's
        frame placements (:meth:`~dualnav.kinematics.Configuration.placements`) into
        ``out`` ``(p,)``, the values :meth:`compute_margins` returns there.
        """
        return None

    @abstractmethod
    def compute_margins(self, configuration: Configuration) -> FloatArray:
        """Quantities that must stay ``>= 0``, shape ``(p,)``."""

    @abstractmethod
    def margin_names(self) -> tuple[str, ...]:
        """One name per margin, naming the constraint (finger, bound, hand pair)."""


def _checked_alpha(alpha: float) -> float:
    value = number(alpha)
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise InvalidParameter(f"barrier alpha = {alpha!r}: expected a value in (0, 1]")
    return value


class BarrierLimit(Limit):
    r"""Constraints ``c(q) \ge 0`` entered as discrete-time barrier rows.

    Subclasses supply :meth:`compute_margins` (the values ``c``),
    :meth:`compute_margin_jacobian` (``\nabla_q c``) and may set :attr:`offsets` (``m``, in
    the units of ``c``); the rows are those of the module docstring, one per margin.

    Args:
        alpha: barrier rate ``\alpha`` in (0, 1]: the fraction of the margin that may be
            consumed in one step (to first order).

    Attributes:
        offsets: the safety offsets ``m``, shape ``(p,)`` or scalar, >= 0.
    """

    hard = False

    def __init__(self, alpha: float = 0.5) -> None:
        self._alpha = np.array([_checked_alpha(alpha)])
        self.offsets: FloatArray | float = 0.0

    @property
    def alpha(self) -> float:
        r"""The barrier rate ``\alpha`` in (0, 1]."""
        return float(self._alpha[0])

    @alpha.setter
    def alpha(self, alpha: float) -> None:
        if "_alpha" in self.__dict__:
            self._alpha[0] = _checked_alpha(alpha)
        else:  # set by a subclass before BarrierLimit.__init__
            self._alpha = np.array([_checked_alpha(alpha)])

    @abstractmethod
    def compute_margin_jacobian(self, configuration: Configuration) -> FloatArray:
        r"""``\nabla_q c``, shape ``(p, nv)``: the rate of the margins is ``\nabla_q c\,\dot q``."""

    def compute_margins_and_jacobian(
        self, configuration: Configuration
    ) -> tuple[FloatArray, FloatArray]:
        """``(c, grad_q c)`` at once; override when one evaluation serves both."""
        return self.compute_margins(configuration), self.compute_margin_jacobian(configuration)

    def row_names(self) -> tuple[str, ...]:
        """The barrier rows are the margins, in order."""
        return self.margin_names()

    def compute_qp_inequalities(
        self, configuration: Configuration, dt: float
    ) -> tuple[FloatArray, FloatArray] | None:
        r"""Rows ``-\hat g\,\dot q \le \alpha (c - m) / (\Delta t\,\|g\|)``, ``\hat g = g/\|g\|``.

        ``g = \nabla_q c``; shapes ``(p, nv)`` and ``(p,)``.
        """
        values, gradients = self.compute_margins_and_jacobian(configuration)
        values = np.asarray(values, dtype=float)
        gradients = np.asarray(gradients, dtype=float)
        if values.size == 0:
            return None
        offsets = np.asarray(self.offsets, dtype=float).reshape(-1)
        if (
            values.ndim != 1
            or gradients.ndim != 2
            or gradients.shape[0] != values.size
            or offsets.size not in (1, values.size)
        ):  # the compiled loop below indexes without bounds checks
            raise InvalidParameter(
                f"limit {self.name!r}: margins of shape {values.shape}, gradients "
                f"{gradients.shape} and offsets {offsets.shape}: expected (p,), (p, nv) and "
                "() or (p,)"
            )
        G = np.empty(gradients.shape)
        h = np.empty(values.shape)
        barrier_rows(gradients, values, offsets, self.alpha / dt, G, h)
        return G, h
