r"""QP solvers behind :func:`~dualnav.kinematics.solve_ik`, each kept alive between ticks.

Every backend solves

.. math::  \min_x\ \tfrac12 x^T P x + c^T x \quad\text{s.t.}\quad G x \le h,\quad
    lb \le x \le ub

from dense arrays that the caller overwrites in place every tick, and reports ``(x, "")``
or ``(None, reason)``; it never raises. A backend is told when the problem's dimensions
change (``structure``), which is when a persistent solver is set up again.

* ``daqp``: the minimizer with its violated bounds held first, when it is the solution
  (KKT conditions met, found in one compiled pass:
  :func:`~dualnav.kinematics.qp_unconstrained.bounded_minimizer`); else
  ``daqp.solve`` on preallocated bound and sense arrays (a dual active-set method: exact,
  and on these problems cheaper than its ``daqp.Model`` with updates, whose
  refactorization costs more than a fresh setup).
* ``proxqp``: one ``proxsuite.proxqp.dense.QP`` with box constraints, updated in place and
  warm-started from the previous tick's result.
* ``osqp``: one ``osqp.OSQP`` set up once with a fixed dense sparsity pattern, then updated
  with ``Px``, ``Ax``, ``q``, ``l``, ``u``; OSQP warm-starts from its previous iterate.
* any other installed qpsolvers backend: ``qpsolvers.solve_problem`` each tick.
"""

from __future__ import annotations

import warnings
from ctypes import c_int
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sparse
from numpy.typing import NDArray

from dualnav.errors import InvalidParameter
from dualnav.kinematics.qp_unconstrained import bounded_minimizer

FloatArray = NDArray[np.float64]
Result = tuple[FloatArray | None, str]

#: Solvers that qpsolvers feeds sparse matrices (converted from our dense ones).
SPARSE_SOLVERS = ("osqp", "scs", "clarabel", "piqp", "highs")
#: DAQP reads bounds beyond this magnitude as absent.
DAQP_INFINITY = 1e30


class Backend:
    """A QP solver used tick after tick.

    Args:
        solver: the qpsolvers name of the solver.
        options: solver settings.
    """

    #: Whether :meth:`run` first tries the minimizer with its violated bounds held
    #: (:func:`~dualnav.kinematics.qp_unconstrained.bounded_minimizer`) and returns its
    #: solution when accepted: compiled callers may then try it themselves.
    first_pass_minimizer = False

    def __init__(self, solver: str, options: dict[str, Any]) -> None:
        self.solver = solver
        self.options = dict(options)
        self.structure = -1  # the problem structure the solver is set up for

    def solve(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        structure: int,
    ) -> Result:
        """Solve; ``structure`` changes whenever the dimensions do. Never raises."""
        try:
            if structure != self.structure:
                self.setup(P, c, G, h, lb, ub)
                self.structure = structure
            return self.run(P, c, G, h, lb, ub)
        except Exception as error:  # a backend failure must not stop the control loop
            self.structure = -1
            return None, f"{self.solver} raised {type(error).__name__}: {error}"

    def setup(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> None:
        """Prepare for problems of these dimensions (the values follow in :meth:`run`)."""

    def run(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> Result:
        """Solve the current values."""
        raise NotImplementedError


class DaqpBackend(Backend):
    """DAQP's ``daqp.solve`` with bounds and senses preallocated once per structure.

    The minimizer with its violated bounds held is tried first (:func:`bounded_minimizer`):
    when it meets the KKT conditions it is the solution, and DAQP is not called (its first
    iterations would return the same point, after a set-up that costs three times more).
    """

    first_pass_minimizer = True

    def setup(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> None:
        """Set up for these dimensions (see :meth:`Backend.setup`)."""
        import daqp

        self._solve = daqp.solve
        n, m = c.size, h.size
        self._upper = np.empty(n + m)
        self._lower = np.full(n + m, -DAQP_INFINITY)
        self._sense = np.zeros(n + m, dtype=c_int)
        # the minimizer's factor, envelope and result
        self._factor, self._last, self._x = np.empty((n, n)), np.empty(n, np.int64), np.empty(n)
        self._shapes = ((n, n), (n,), (m, n), (m,), (n,), (n,))  # P, c, G, h, lb, ub

    def run(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> Result:
        """Solve the current values (see :meth:`Backend.run`)."""
        # the compiled pass reads without bounds checks: the set-up shapes only, and its one
        # signature (C-contiguous float64, as the QP's arrays are) refuses other types
        try:
            fits = (P.shape, c.shape, G.shape, h.shape, lb.shape, ub.shape) == self._shapes
            x = self._x
            if fits and bounded_minimizer(P, c, G, h, lb, ub, self._factor, self._last, x):
                return x.copy(), ""
        except (AttributeError, TypeError):  # not arrays of that kind: DAQP's to read
            pass
        n = c.size
        self._upper[:n] = ub
        self._upper[n:] = h
        self._lower[:n] = lb
        x, _, exitflag, _ = self._solve(
            P, c, G, self._upper, self._lower, self._sense, **self.options
        )
        if exitflag <= 0:
            return None, f"daqp found no solution (exit flag {exitflag})"
        return x, ""


class ProxqpBackend(Backend):
    """One ``proxqp.dense.QP`` with box constraints, warm-started tick after tick."""

    def setup(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> None:
        """Set up for these dimensions (see :meth:`Backend.setup`)."""
        from proxsuite import proxqp

        m = h.size
        qp = proxqp.dense.QP(c.size, 0, m, True)
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.settings.compute_timings = False
        for key, value in self.options.items():
            if not hasattr(qp.settings, key):
                raise InvalidParameter(f"proxqp has no setting {key!r}")
            setattr(qp.settings, key, value)
        self._lower = np.full(m, -np.inf)
        rows = (G, self._lower, h) if m else (None, None, None)
        qp.init(P, c, None, None, *rows, lb, ub)
        self._qp, self._solved, self._fresh = qp, proxqp.QPSolverOutput.PROXQP_SOLVED, True

    def run(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> Result:
        """Solve the current values (see :meth:`Backend.run`)."""
        qp = self._qp
        if not self._fresh:  # init() has just loaded these values
            if h.size:
                qp.update(H=P, g=c, C=G, l=self._lower, u=h, l_box=lb, u_box=ub)
            else:
                qp.update(H=P, g=c, l_box=lb, u_box=ub)
        self._fresh = False
        qp.solve()
        status = qp.results.info.status
        if status != self._solved:
            return None, f"proxqp found no solution (status {status!r})"
        return qp.results.x.copy(), ""


class OsqpBackend(Backend):
    """One ``osqp.OSQP`` on a fixed dense pattern: ``P`` upper triangle, ``A = [G; I]``."""

    def setup(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> None:
        """Set up for these dimensions (see :meth:`Backend.setup`)."""
        import osqp

        n, m = c.size, h.size
        # CSC order: column j holds P[0..j, j], then G[:, j] and the bound row m + j
        cols = np.repeat(np.arange(n), np.arange(1, n + 1))
        rows = np.concatenate([np.arange(j + 1) for j in range(n)])
        self._p_index = (rows, cols)
        self._stacked = np.ones((m + 1, n))  # [G; 1]: its columns are A's nonzeros
        self._lower = np.concatenate([np.full(m, -np.inf), lb])
        self._upper = np.concatenate([h, ub])
        self._stacked[:m] = G
        pattern_p = sparse.csc_matrix((P[rows, cols], (rows, cols)), shape=(n, n))
        a_rows = np.concatenate([np.arange(m + 1) + (np.arange(m + 1) == m) * j for j in range(n)])
        pattern_a = sparse.csc_matrix(
            (self._stacked.ravel(order="F"), (a_rows, np.repeat(np.arange(n), m + 1))),
            shape=(m + n, n),
        )
        solver = osqp.OSQP()
        solver.setup(
            pattern_p, c, pattern_a, self._lower, self._upper, **{"verbose": False, **self.options}
        )
        self._osqp, self._solved, self._fresh = solver, osqp.SolverStatus.OSQP_SOLVED, True

    def run(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> Result:
        """Solve the current values (see :meth:`Backend.run`)."""
        m = h.size
        if not self._fresh:  # setup() has just loaded these values
            self._stacked[:m] = G
            self._lower[m:] = lb
            self._upper[:m] = h
            self._upper[m:] = ub
            self._osqp.update(
                Px=P[self._p_index],
                Ax=self._stacked.ravel(order="F"),
                q=c,
                l=self._lower,
                u=self._upper,
            )
        self._fresh = False
        result = self._osqp.solve(raise_error=False)
        if result.info.status_val != self._solved:
            return None, f"osqp found no solution (status {result.info.status!r})"
        return np.array(result.x), ""


class QpsolversBackend(Backend):
    """Any other qpsolvers backend, through ``qpsolvers.solve_problem`` every tick."""

    def run(
        self,
        P: FloatArray,
        c: FloatArray,
        G: FloatArray,
        h: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
    ) -> Result:
        """Solve the current values (see :meth:`Backend.run`)."""
        rows: Any = G if h.size else None
        if self.solver in SPARSE_SOLVERS:
            rows = None if rows is None else sparse.csc_matrix(rows)
            problem = qpsolvers.Problem(
                sparse.csc_matrix(P), c, G=rows, h=h if h.size else None, lb=lb, ub=ub
            )
        else:
            problem = qpsolvers.Problem(P, c, G=rows, h=h if h.size else None, lb=lb, ub=ub)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(problem, solver=self.solver, **self.options)
        if not solution.found or solution.x is None:
            status = ""
            info = (solution.extras or {}).get("info")
            if info is not None and hasattr(info, "status"):
                status = f" (status {info.status!r})"
            return None, f"{self.solver} found no solution{status}"
        return np.asarray(solution.x, dtype=float), ""


NATIVE_BACKENDS: dict[str, type[Backend]] = {
    "daqp": DaqpBackend,
    "proxqp": ProxqpBackend,
    "osqp": OsqpBackend,
}


def make_backend(solver: str, options: dict[str, Any]) -> Backend:
    """The backend of an installed qpsolvers solver.

    Raises:
        InvalidParameter: the solver is not installed; the message lists those that are.
    """
    if solver not in qpsolvers.available_solvers:
        raise InvalidParameter(
            f"QP solver {solver!r} is not installed; installed solvers: "
            + ", ".join(sorted(qpsolvers.available_solvers))
        )
    return NATIVE_BACKENDS.get(solver, QpsolversBackend)(solver, options)
