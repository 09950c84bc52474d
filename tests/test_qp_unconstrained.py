"""The QP's unconstrained minimizer, taken when feasible (qp_unconstrained, the daqp backend)."""

from __future__ import annotations

import numpy as np
import pytest

from dualnav.kinematics.qp_backends import DaqpBackend
from dualnav.kinematics.qp_unconstrained import (
    MAX_FIXED_BOUNDS,
    bounded_minimizer,
    unconstrained_minimizer,
)


def block_spd(rng: np.random.Generator, sizes: list[int], coupled: bool) -> np.ndarray:
    """A symmetric positive definite matrix of diagonal blocks (+ a sparse coupling)."""
    n = sum(sizes)
    A = np.zeros((n, n))
    start = 0
    for size in sizes:
        J = rng.normal(size=(size + 2, size))
        A[start : start + size, start : start + size] = J.T @ J
        start += size
    if coupled:  # a row touching the first and the last joint, as a torso would
        row = np.zeros(n)
        row[[0, n - 1]] = rng.normal(size=2)
        A += np.outer(row, row)
    return A + 1e-6 * np.eye(n)


def minimize(P, c, G, h, lb, ub):
    n = c.size
    U, last, x = np.empty((n, n)), np.empty(n, dtype=np.int64), np.empty(n)
    return unconstrained_minimizer(P, c, G, h, lb, ub, U, last, x), x


@pytest.mark.parametrize("coupled", [False, True])
@pytest.mark.parametrize("sizes", [[1], [3], [7, 2, 3, 1, 4], [5, 5, 5, 5]])
def test_feasible_minimizer_is_numpys_solve(sizes, coupled):
    rng = np.random.default_rng(len(sizes) + 10 * coupled)
    for _ in range(20):
        P = block_spd(rng, sizes, coupled)
        n = P.shape[0]
        c = rng.normal(size=n)
        expected = np.linalg.solve(P, -c)
        G = rng.normal(size=(4, n))
        h = G @ expected + 0.1  # every row inactive
        lb, ub = expected - 1.0, expected + 1.0
        feasible, x = minimize(P, c, G, h, lb, ub)
        assert feasible
        np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)


def test_a_violated_bound_or_row_is_refused():
    rng = np.random.default_rng(3)
    P = block_spd(rng, [4, 3], coupled=True)
    n = P.shape[0]
    c = rng.normal(size=n)
    expected = np.linalg.solve(P, -c)
    G = rng.normal(size=(3, n))
    h = G @ expected + 0.1
    lb, ub = expected - 1.0, expected + 1.0
    for j in range(n):  # each bound, just violated
        for low, high in ((lb.copy(), ub.copy()), (lb.copy(), ub.copy())):
            tight_lb, tight_ub = low, high
            tight_lb[j] = expected[j] + 1e-9
            assert not minimize(P, c, G, h, tight_lb, ub)[0]
            tight_ub[j] = expected[j] - 1e-9
            assert not minimize(P, c, G, h, lb, tight_ub)[0]
    for i in range(3):  # each row, just violated
        tight = h.copy()
        tight[i] = G[i] @ expected - 1e-9
        assert not minimize(P, c, G, tight, lb, ub)[0]
    no_rows = minimize(P, c, np.zeros((0, n)), np.zeros(0), lb, ub)
    assert no_rows[0]
    np.testing.assert_allclose(no_rows[1], expected, rtol=1e-9)


@pytest.mark.parametrize("case", ["indefinite", "singular", "nan P", "nan c", "nan h", "nan lb"])
def test_not_positive_definite_or_nan_is_refused(case):
    n = 4
    P, c = np.eye(n), np.ones(n)
    G, h = np.ones((1, n)), np.array([10.0])
    lb, ub = np.full(n, -10.0), np.full(n, 10.0)
    if case == "indefinite":
        P[2, 2] = -1.0
    elif case == "singular":
        P[3, 3] = 0.0
    elif case == "nan P":
        P[1, 2] = P[2, 1] = np.nan
    elif case == "nan c":
        c[0] = np.nan
    elif case == "nan h":
        h[0] = np.nan
    else:
        lb[1] = np.nan
    assert not minimize(P, c, G, h, lb, ub)[0]


def test_unbounded_joints_and_infinite_bounds():
    P, c = np.diag([2.0, 4.0]), np.array([-2.0, 4.0])
    feasible, x = minimize(
        P, c, np.zeros((0, 2)), np.zeros(0), np.full(2, -np.inf), np.full(2, np.inf)
    )
    assert feasible
    np.testing.assert_allclose(x, [1.0, -1.0], rtol=1e-15)


def test_daqp_backend_takes_the_bounded_minimizer_only_when_it_is_the_solution():
    """Taken: DAQP's answer to rounding; refused: DAQP's own answer, untouched."""
    import daqp

    rng = np.random.default_rng(7)
    backend = DaqpBackend("daqp", {})
    taken = held = called = 0
    for trial in range(120):
        P = block_spd(rng, [3, 2, 4], coupled=bool(trial % 2))
        n = P.shape[0]
        c = rng.normal(size=n)
        G = rng.normal(size=(5, n))
        h = rng.uniform(0.0, 2.0, size=5) + (trial % 3)
        lb, ub = -rng.uniform(0.3, 2.0, n), rng.uniform(0.3, 2.0, n)
        x, reason = backend.solve(P, c, G, h, lb, ub, structure=0)
        assert reason == "" and x is not None
        upper = np.concatenate([ub, h])
        lower = np.concatenate([lb, np.full(5, -1e30)])
        expected, _, flag, _ = daqp.solve(P, c, G, upper, lower, np.zeros(n + 5, dtype=np.intc))
        assert flag == 1
        mine = np.empty(n)
        if bounded_minimizer(P, c, G, h, lb, ub, np.empty((n, n)), np.empty(n, np.int64), mine):
            taken += 1
            held += int(np.any((mine == lb) | (mine == ub)))
            np.testing.assert_allclose(x, expected, rtol=1e-8, atol=1e-10)
            assert np.array_equal(x, mine)
        else:
            called += 1
            assert np.array_equal(x, expected)  # DAQP's own solution, untouched
    assert held >= 5 and taken - held >= 5 and called >= 5  # every branch exercised


def solve_bounded(P, c, G, h, lb, ub):
    n = c.size
    x = np.empty(n)
    return bounded_minimizer(P, c, G, h, lb, ub, np.empty((n, n)), np.empty(n, np.int64), x), x


def test_the_bounded_minimizer_is_the_solution_with_its_bounds_held():
    """KKT: x on the held bounds exactly, the free coordinates stationary, multipliers >= 0."""
    import daqp

    rng = np.random.default_rng(21)
    seen = 0
    for trial in range(400):
        P = block_spd(rng, [4, 3, 5, 2], coupled=bool(trial % 2))
        n = P.shape[0]
        c = 3.0 * rng.normal(size=n)
        G, h = rng.normal(size=(3, n)), rng.uniform(5.0, 20.0, size=3)
        lb, ub = -rng.uniform(0.5, 4.0, n), rng.uniform(0.5, 4.0, n)
        ok, x = solve_bounded(P, c, G, h, lb, ub)
        if not ok:
            continue
        gradient = P @ x + c
        at_lower, at_upper = x == lb, x == ub
        free = ~(at_lower | at_upper)
        assert np.all(lb <= x) and np.all(x <= ub) and np.all(G @ x <= h)
        assert np.max(np.abs(gradient[free]), initial=0.0) <= 1e-9 * (1 + np.abs(c).max())
        assert np.all(gradient[at_lower] >= -1e-12) and np.all(gradient[at_upper] <= 1e-12)
        upper = np.concatenate([ub, h])
        lower = np.concatenate([lb, np.full(3, -1e30)])
        expected, *_ = daqp.solve(P, c, G, upper, lower, np.zeros(n + 3, dtype=np.intc))
        np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)
        seen += int((at_lower | at_upper).sum() >= 2)
    assert seen >= 10  # several bounds held at once, many times


def test_the_bounded_minimizer_leaves_the_other_cases_to_the_solver():
    P, c = np.diag([1.0, 1.0]), np.array([-3.0, 0.0])  # x0 = (3, 0)
    none = np.zeros((0, 2)), np.zeros(0)
    wide = np.full(2, -10.0), np.full(2, 10.0)
    assert solve_bounded(P, c, *none, *wide)[0]
    ok, x = solve_bounded(P, c, *none, np.full(2, -1.0), np.full(2, 1.0))  # x1 held at 1
    assert ok and np.array_equal(x, [1.0, 0.0])
    # a row that the held solution violates: the solver's problem (rows are never held)
    assert not solve_bounded(P, c, np.array([[0.0, -1.0]]), np.array([-0.5]), *wide)[0]
    assert not solve_bounded(P, c, np.array([[1.0, 0.0]]), np.array([0.5]), *wide)[0]
    # both bounds violated at x0, but held together one multiplier is < 0 (that bound
    # should not be held): the active-set step would have to release it, the solver does
    Q = np.array([[1.0, -0.9], [-0.9, 1.0]])
    start = np.array([2.0, 1.05])
    assert not solve_bounded(Q, -Q @ start, *none, np.full(2, -10.0), np.ones(2))[0]
    # more bounds violated than MAX_FIXED_BOUNDS
    n = MAX_FIXED_BOUNDS + 1
    many = solve_bounded(
        np.eye(n), -np.full(n, 2.0), np.zeros((0, n)), np.zeros(0), -np.ones(n), np.ones(n)
    )
    assert not many[0]
    fewer = solve_bounded(
        np.eye(n - 1),
        -np.full(n - 1, 2.0),
        np.zeros((0, n - 1)),
        np.zeros(0),
        -np.ones(n - 1),
        np.ones(n - 1),
    )
    assert fewer[0] and np.array_equal(fewer[1], np.ones(n - 1))
    # NaN bounds, inconsistent bounds
    assert not solve_bounded(P, c, *none, np.array([np.nan, -1.0]), np.full(2, 1.0))[0]
    assert not solve_bounded(P, c, *none, np.array([2.0, -1.0]), np.full(2, 1.0))[0]


def test_daqp_backend_returns_its_own_copy():
    backend = DaqpBackend("daqp", {})
    P, c = np.eye(2), np.array([1.0, -1.0])
    args = (np.zeros((0, 2)), np.zeros(0), np.full(2, -5.0), np.full(2, 5.0))
    first, _ = backend.solve(P, c, *args, structure=0)
    kept = first.copy()
    backend.solve(P, -c, *args, structure=0)
    assert np.array_equal(first, kept)


def test_daqp_backend_leaves_inconsistent_shapes_to_daqp_instead_of_reading_past_them(
    monkeypatch,
):
    """The compiled pass reads without bounds checks: arrays not of the set-up shapes skip it."""
    import dualnav.kinematics.qp_backends as backends

    calls = []

    def spy(*args):
        calls.append(args)
        return bounded_minimizer(*args)

    monkeypatch.setattr(backends, "bounded_minimizer", spy)
    backend = DaqpBackend("daqp", {})
    P, c = np.eye(3), np.ones(3)
    G, h = np.ones((2, 3)), np.full(2, 10.0)
    lb, ub = -np.ones(3), np.ones(3)
    x, _ = backend.solve(P, c, G, h, lb, ub, structure=0)
    np.testing.assert_allclose(x, -c)  # feasible: the minimizer
    assert len(calls) == 1
    for bad in (
        (P, c, np.ones((2, 2)), h, lb, ub),  # G too narrow
        (P, c, G, np.ones(1), lb, ub),  # h too short
        (P, c, G, h, -np.ones(2), ub),  # lb too short
        (P, c, G, h, lb, np.ones(4)),  # ub too long
        (np.eye(2), c, G, h, lb, ub),  # P too small
    ):
        backend.solve(*bad, structure=0)  # DAQP's answer or its error, as a reason
        assert len(calls) == 1


def test_numerically_singular_cost_is_left_to_the_solver():
    """No damping and no posture: P = J^T J is singular, its pivots lost to rounding."""
    rng = np.random.default_rng(12)
    J = rng.normal(size=(2, 5))
    P, c = J.T @ J, -J.T @ rng.normal(size=2)
    bounds = np.full(5, -10.0), np.full(5, 10.0)
    assert not minimize(P, c, np.zeros((0, 5)), np.zeros(0), *bounds)[0]
    # and the daqp backend's answer is DAQP's own (a small velocity, not a null-space one)
    import daqp

    x, _ = DaqpBackend("daqp", {}).solve(P, c, np.zeros((0, 5)), np.zeros(0), *bounds, 0)
    expected, *_ = daqp.solve(P, c, np.zeros((0, 5)), bounds[1], bounds[0], np.zeros(5, np.intc))
    assert np.array_equal(x, expected)


def test_an_overflowing_minimizer_is_refused():
    P, c = np.array([[1e-300]]), np.array([1e10])
    feasible, x = minimize(
        P, c, np.zeros((0, 1)), np.zeros(0), np.full(1, -np.inf), np.full(1, np.inf)
    )
    assert not feasible and not np.isfinite(x).all()


@pytest.mark.parametrize("kind", ["float32", "fortran", "strided", "readonly", "list"])
def test_other_array_kinds_go_to_daqp_without_another_compilation(kind, monkeypatch):
    """Not C-contiguous float64: DAQP reads them as before (its answer or its error)."""
    n = 4
    P, c = np.diag([1.0, 2.0, 3.0, 4.0]), np.array([1.0, -1.0, 0.5, 0.0])
    G, h = np.ones((1, n)), np.array([10.0])
    lb, ub = np.full(n, -5.0), np.full(n, 5.0)
    if kind == "float32":
        P = P.astype(np.float32)
    elif kind == "fortran":
        P = np.asfortranarray(P + 0.1 * (np.eye(n, k=1) + np.eye(n, k=-1)))
    elif kind == "strided":
        c = np.repeat(c, 2)[::2]
    elif kind == "readonly":
        P.flags.writeable = False
    args = (P.tolist(), c, G, h, lb, ub) if kind == "list" else (P, c, G, h, lb, ub)
    x, reason = DaqpBackend("daqp", {}).solve(*args, structure=0)
    assert len(bounded_minimizer.signatures) == 1  # its one signature, no other

    import dualnav.kinematics.qp_backends as backends

    monkeypatch.setattr(backends, "bounded_minimizer", lambda *a: False)
    daqp_x, daqp_reason = DaqpBackend("daqp", {}).solve(*args, structure=0)
    assert reason == daqp_reason
    assert (x is None and daqp_x is None) or np.array_equal(x, daqp_x)
