"""Law (6) of [S1]: dynamic dipolar navigation with the RVF obstacle function (EQUATIONS.md §C)."""

from __future__ import annotations

import dataclasses
import math
import sys
from decimal import Decimal, localcontext
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from helpers import assert_gradient_matches, central_difference  # noqa: E402

from dualnav.errors import ConstraintViolation, InvalidParameter  # noqa: E402
from dualnav.navigation.core import navigation_function, wrap_angle  # noqa: E402
from dualnav.navigation.dynamic import (  # noqa: E402
    DynamicControl,
    DynamicNavigation,
    DynamicParams,
    ThetaNhRate,
    cooperation,
)
from dualnav.navigation.rvf import RelationVerification  # noqa: E402

PI = math.pi
# SCENARIOS.md §1: s1-pass and s1-cross.
PASS_GOALS = [(0, 0.05, PI / 2), (0, -0.05, -PI / 2), (0.5, 0.05, 0), (-0.5, -0.05, PI)]
PASS_STARTS = [
    (0, 0.05, PI / 2, 0),
    (0, -0.05, -PI / 2, 0),
    (-0.5, 0.054, 0, 0),
    (0.5, -0.054, PI, 0),
]
CROSS_GOALS = [(-0.5, 0.01, PI), (0.5, -0.01, 0), (0.01, 0.5, PI / 2), (-0.01, -0.5, -PI / 2)]
RADII = [0.01] * 4


# -- an independent reference: the direct formulas of §C.2 in 120-digit decimal arithmetic --


def _reference_phi(params, goals, radii, i, pos):
    """phi_i by the direct formula of eq. (1), positions as Decimal pairs."""
    dec = Decimal
    n = len(pos)
    xi, yi = pos[i]
    xd, yd, td = (dec(v) for v in goals[i])
    cd, sd = dec(math.cos(float(td))), dec(math.sin(float(td)))
    others = [j for j in range(n) if j != i]
    beta = [
        (xi - pos[j][0]) ** 2 + (yi - pos[j][1]) ** 2 - (dec(radii[i]) + dec(radii[j])) ** 2
        for j in others
    ]
    if params.obstacle_function == "product":
        big_g = math.prod(beta, start=dec(1))
    else:
        lam, h = dec(params.lam), dec(params.h)
        big_g = dec(1)
        for level in range(1, len(others) + 1):
            rels = list(combinations(range(len(others)), level))
            b = [sum((beta[m] for m in r), dec(0)) for r in rels]
            for r in range(len(rels)):
                comp = math.prod((b[m] for m in range(len(rels)) if m != r), start=dec(1))
                c = (comp.ln() / h).exp()
                big_g *= b[r] + lam * b[r] / (b[r] + c)
    x_, y_ = dec(params.X), dec(params.Y)
    f = dec(0)
    if big_g <= x_:
        t = big_g / x_
        f = y_ * (1 - 3 * t * t + 2 * t * t * t)
    big_n = (xi - xd) ** 2 + (yi - yd) ** 2 + f
    big_h = dec(params.eps_nh) + ((xi - xd) * cd + (yi - yd) * sd) ** 2
    beta0 = dec(params.workspace_radius) ** 2 - xi * xi - yi * yi
    k = dec(params.k)
    return big_n / (big_n**k + big_h * big_g * beta0) ** (1 / k), big_g


def reference_gradient(params, goals, radii, i, positions):
    """Central difference of the 120-digit reference with a 1e-30 step (error ~1e-50)."""
    with localcontext() as ctx:
        ctx.prec = 120  # phi ~ 1 - 1e-60 far away with k = 90: keep 60 digits of the change
        step = Decimal("1e-30")
        pos = [[Decimal(float(v)) for v in row[:2]] for row in positions]
        grad = []
        for axis in range(2):
            values = []
            for sign in (1, -1):
                moved = [list(p) for p in pos]
                moved[i][axis] += sign * step
                values.append(_reference_phi(params, goals, radii, i, moved)[0])
            grad.append(float((values[0] - values[1]) / (2 * step)))
        phi, big_g = _reference_phi(params, goals, radii, i, pos)
        return float(phi), np.array(grad), float(big_g)


def random_states(rng, kind, n=4, radius=0.01):
    """Free-space positions (n, 2) of one kind, for agent 0."""
    while True:
        if kind == "generic":
            pos = rng.uniform(-0.65, 0.65, (n, 2))
        elif kind == "cluster":  # f active needs several close neighbours
            pos = rng.uniform(-0.04, 0.04, (n, 2)) + rng.uniform(-0.5, 0.5, 2)
        elif kind == "near-agent":
            pos = rng.uniform(-0.65, 0.65, (n, 2))
            a = rng.uniform(0, 2 * PI)
            pos[0] = pos[1] + (2 * radius + rng.uniform(1e-4, 5e-3)) * np.array(
                [math.cos(a), math.sin(a)]
            )
        else:  # near the workspace boundary
            pos = rng.uniform(-0.6, 0.6, (n, 2))
            a = rng.uniform(0, 2 * PI)
            pos[0] = (1.0 - rng.uniform(1e-3, 2e-2)) * np.array([math.cos(a), math.sin(a)])
        d = [np.hypot(*(pos[a] - pos[b])) for a, b in combinations(range(n), 2)]
        if min(d) > 2 * radius + 5e-5 and np.all(np.hypot(*pos.T) < 0.999):
            return pos


@pytest.mark.parametrize("k", [4.0, 90.0])
# random goals close together: eq. (3) fails on purpose, to test the region where f is on
@pytest.mark.filterwarnings("ignore:dynamic law. X = .* is not below G_i")
def test_phi_gradient_matches_central_differences_in_all_regions(k):
    rng = np.random.default_rng(int(k))
    params = DynamicParams(k=k)
    counts = {"f active": 0, "f inactive": 0}
    kinds = ["generic"] * 60 + ["cluster"] * 80 + ["near-agent"] * 40 + ["boundary"] * 40
    for m, kind in enumerate(kinds):
        pos = random_states(rng, kind)
        goals = np.column_stack([rng.uniform(-0.6, 0.6, (4, 2)), rng.uniform(-PI, PI, 4)])
        if m % 10 == 0:  # near the goal and its pseudo-obstacle line
            goals[0, :2] = pos[0] + rng.uniform(-2e-3, 2e-3, 2)
        nav = DynamicNavigation(params, goals, RADII)
        value = nav.evaluate(0, pos)
        phi_ref, grad_ref, g_ref = reference_gradient(params, goals, RADII, 0, pos)
        counts["f active" if g_ref <= params.X else "f inactive"] += 1
        assert math.isfinite(value.phi) and abs(value.phi - phi_ref) <= 1e-12 * phi_ref
        assert_gradient_matches(
            value.gradient, grad_ref, rtol=1e-6, atol=0.0, context=f"k={k} {kind} state {m}"
        )
    assert counts["f active"] >= 40 and counts["f inactive"] >= 100, counts


def test_product_obstacle_function_gradient_matches_reference():
    rng = np.random.default_rng(7)
    params = DynamicParams(obstacle_function="product")
    for kind in ["generic", "cluster", "near-agent", "boundary"] * 10:
        pos = random_states(rng, kind)
        nav = DynamicNavigation(params, PASS_GOALS, RADII)
        _, grad_ref, _ = reference_gradient(params, PASS_GOALS, RADII, 0, pos)
        assert_gradient_matches(nav.evaluate(0, pos).gradient, grad_ref, rtol=1e-6, atol=0.0)


def test_rvf_gradient_matches_finite_differences_and_reference_value():
    rng = np.random.default_rng(3)
    params = DynamicParams()
    nav = DynamicNavigation(params, PASS_GOALS, RADII)
    for kind in ["generic", "cluster", "near-agent"] * 20:
        pos = random_states(rng, kind)

        def g_of(q, pos=pos):
            moved = pos.copy()
            moved[0] = q
            return nav.obstacle_value(0, moved)[0]

        big_g, grad = nav.obstacle_value(0, pos)
        assert_gradient_matches(grad, central_difference(g_of, pos[0], step=1e-7), rtol=1e-6)
        with localcontext() as ctx:
            ctx.prec = 60
            exact = _reference_phi(
                params, PASS_GOALS, RADII, 0, [[Decimal(float(v)) for v in p] for p in pos]
            )[1]
        assert abs(big_g - float(exact)) <= 1e-12 * float(exact)
        rvf_g, rvf_grad = RelationVerification(4, 0, 1.0, 5.0).value_and_gradient(pos, RADII)
        assert rvf_g == pytest.approx(big_g, rel=1e-14)
        np.testing.assert_allclose(rvf_grad, grad, rtol=1e-12, atol=0)


def test_rvf_has_seven_relations_per_agent_for_four_agents():
    rvf = RelationVerification(4, 2, 1.0, 5.0, names=["a", "b", "c", "d"])
    assert rvf.n_relations == 7 and rvf.others == (0, 1, 3)
    assert rvf.names[0] == "relation c:{a}" and rvf.names[-1] == "relation c:{a,b,d}"


def test_phi_equals_core_navigation_function_on_the_individual_factors():
    rng = np.random.default_rng(11)
    params = DynamicParams()
    nav = DynamicNavigation(params, PASS_GOALS, RADII)
    rvf = RelationVerification(4, 0, params.lam, params.h)
    xd, yd, td = PASS_GOALS[0]
    n_d = np.array([math.cos(td), math.sin(td)])
    for kind in ["generic", "cluster"] * 10:
        pos = random_states(rng, kind)
        q = pos[0]
        d = q - pos[1:]
        beta = (d**2).sum(axis=1) - 0.02**2
        g, _, gx, gy = rvf.relation_factors(beta, 2 * d[:, 0], 2 * d[:, 1])
        big_g, grad_g = rvf.value_and_gradient(pos, RADII)
        f, df = cooperation(big_g, params.X, params.Y)
        e = q - np.array([xd, yd])
        factors = [1.0 - q @ q, params.eps_nh + (e @ n_d) ** 2, *g]
        grads = [-2 * q, 2 * (e @ n_d) * n_d, *(np.array(v) for v in zip(gx, gy, strict=True))]
        ref = navigation_function(e @ e + f, 2 * e + df * grad_g, factors, grads, params.k)
        names = [name for name, _ in nav.factors(0, pos)]
        np.testing.assert_allclose([v for _, v in nav.factors(0, pos)], factors, rtol=1e-14)
        assert names[:3] == [
            "workspace boundary (agent1)",
            "pseudo-obstacle (agent1)",
            "relation agent1:{agent2}",
        ]
        value = nav.evaluate(0, pos)
        assert value.phi == pytest.approx(ref.phi, rel=1e-13)
        np.testing.assert_allclose(value.gradient, ref.gradient, rtol=1e-9, atol=0)


def test_cooperation_function_is_c1_with_the_given_end_values():
    x, y = 1e-4, 1e-3
    assert cooperation(0.0, x, y) == (y, 0.0)
    assert cooperation(x, x, y) == (0.0, 0.0)
    assert cooperation(2 * x, x, y) == (0.0, 0.0)
    for big_g in np.linspace(1e-6, x - 1e-6, 40):
        numeric = central_difference(
            lambda v: cooperation(float(v[0]), x, y)[0], np.array([big_g]), step=1e-10
        )
        assert cooperation(big_g, x, y)[1] == pytest.approx(float(numeric[0]), rel=1e-6)
    delta = 1e-9 * x  # the value and slope meet continuously at X
    assert abs(cooperation(x - delta, x, y)[0]) < 1e-12 * y
    assert abs(cooperation(x - delta, x, y)[1]) < 1e-6 * y / x


def test_phi_is_zero_at_the_goal_and_tends_to_one_at_collision_and_boundary():
    nav = DynamicNavigation(DynamicParams(), PASS_GOALS, RADII)
    at_goals = np.array(PASS_GOALS)[:, :2]
    for i in range(4):
        value = nav.evaluate(i, at_goals)
        assert value.phi == 0.0 and np.all(value.gradient == 0.0)
        assert nav.theta_nh(i, at_goals) == PASS_GOALS[i][2]
    nav4 = DynamicNavigation(DynamicParams(k=4.0), PASS_GOALS, RADII)
    pos = np.array(PASS_STARTS)[:, :2]
    previous = 0.0
    for gap in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10]:  # agent 3 touches agent 1 from the left
        pos[2] = [-(0.02 + gap), 0.05]
        phi = nav4.evaluate(2, pos).phi
        assert previous < phi < 1.0
        previous = phi
    assert previous > 1.0 - 1e-6
    previous = 0.0
    for gap in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10]:  # agent 3 at the workspace boundary
        pos[2] = [-(1.0 - gap), 0.0]
        phi = nav4.evaluate(2, pos).phi
        assert previous < phi < 1.0
        previous = phi
    assert previous > 1.0 - 1e-6
    pos[2] = [-(0.02 + 1e-12), 0.05]  # k = 90: finite, below 1, no NaN
    value = nav.evaluate(2, pos)
    assert 0.0 < value.phi < 1.0 and np.all(np.isfinite(value.gradient))


def test_a_collision_raises_constraint_violation_naming_the_pair():
    nav = DynamicNavigation(DynamicParams(), PASS_GOALS, RADII, names=["n1", "n2", "e3", "w4"])
    pos = np.array(PASS_STARTS)[:, :2]
    pos[2] = [0.005, 0.05]
    with pytest.raises(ConstraintViolation) as err:
        nav.evaluate(2, pos)
    assert err.value.factor == "collision e3-n1" and err.value.value < 0
    assert "collision e3-n1 is violated" in str(err.value)
    with pytest.raises(ConstraintViolation, match="collision n1-e3"):
        nav.control(0, np.column_stack([pos, np.zeros((4, 2))]), 0.0)
    pos[2] = [-1.0, 0.5]
    with pytest.raises(ConstraintViolation, match=r"workspace boundary \(e3\)"):
        nav.factors(2, pos)


def test_g_at_destinations_matches_section_c4():
    params = DynamicParams()
    g_pass = DynamicNavigation(params, PASS_GOALS, RADII).g_at_goals()
    g_cross = DynamicNavigation(params, CROSS_GOALS, RADII).g_at_goals()
    np.testing.assert_allclose(g_pass, [3.3e-3, 3.3e-3, 2.5, 2.5], rtol=0.015)
    np.testing.assert_allclose(g_cross, [19.7] * 4, rtol=0.0025)
    assert np.all(g_pass > params.X) and np.all(g_cross > params.X)  # eq. (3)


def test_control_law_terms_and_decentralization():
    for reading in ["R1", "R0"]:
        nav = DynamicNavigation(DynamicParams(reading=reading), PASS_GOALS, RADII)
        states = np.array(PASS_STARTS, dtype=float)
        states[2, 3] = -0.3
        c = nav.control(2, states, theta_nh_rate=0.25)
        grad = nav.evaluate(2, states[:, :2]).gradient
        s_val = grad @ [math.cos(states[2, 2]), math.sin(states[2, 2])]
        kz = grad @ grad + (states[2, 0] - 0.5) ** 2 + (states[2, 1] - 0.05) ** 2
        sign = math.copysign(1.0, s_val if reading == "R1" else states[2, 3])
        assert c.S == pytest.approx(s_val) and c.Kz == pytest.approx(kz)
        assert c.damping == pytest.approx(abs(s_val) + 200.0)
        assert c.drive == pytest.approx(-100.0 * kz * sign)
        assert c.u == pytest.approx(-c.damping * states[2, 3] + c.drive)
        assert c.omega == pytest.approx(-wrap_angle(states[2, 2] - c.theta_nh) + 0.25)
        assert c.theta_nh == nav.theta_nh(2, states[:, :2])
        others = states.copy()
        others[[0, 1, 3], 2:] = [[1.0, 2.0], [-2.0, 0.1], [0.3, -0.7]]
        moved = nav.control(2, others, 0.25)  # others' headings and speeds are not read
        assert (moved.u, moved.omega, moved.phi) == (c.u, c.omega, c.phi)
        np.testing.assert_array_equal(moved.gradient, c.gradient)


def test_control_is_a_plain_dynamic_control():
    # make_control skips the frozen dataclass's __init__: the same object as the constructor's
    nav = DynamicNavigation(DynamicParams(), PASS_GOALS, RADII)
    control = nav.control(2, np.array(PASS_STARTS, dtype=float), 0.25)
    assert type(control) is DynamicControl
    fields = [f.name for f in dataclasses.fields(DynamicControl)]
    assert list(vars(control)) == fields
    rebuilt = DynamicControl(*(getattr(control, f) for f in fields))
    assert control == rebuilt and repr(control) == repr(rebuilt)
    with pytest.raises(dataclasses.FrozenInstanceError):
        control.u = 0.0
    assert control.gradient.shape == (2,) and control.gradient.dtype == np.float64


def test_relation_factors_match_the_formulas_of_section_c2():
    # the compiled RVF (rvf_kernel) against eq. (2) of §C.2 written out, in floats
    rng = np.random.default_rng(5)
    lam, h = 1.0, 5.0
    rvf = RelationVerification(5, 3, lam, h)
    for _ in range(20):
        beta = rng.uniform(1e-4, 0.5, 4)
        bx, by = rng.normal(size=4), rng.normal(size=4)
        g, log_g, gx, gy = rvf.relation_factors(beta, bx, by)
        for r, comp in enumerate(rvf.complements):
            b = [sum(beta[m] for m in rvf.members[q]) for q in range(rvf.n_relations)]
            grad_b = [
                np.array([sum(bx[m] for m in rvf.members[q]), sum(by[m] for m in rvf.members[q])])
                for q in range(rvf.n_relations)
            ]
            c = math.prod(b[q] for q in comp) ** (1.0 / h)
            expected = b[r] + lam * b[r] / (b[r] + c)
            grad = (1.0 + lam * c / (b[r] + c) ** 2) * grad_b[r] - lam * b[r] * c / (
                h * (b[r] + c) ** 2
            ) * sum((grad_b[q] / b[q] for q in comp), np.zeros(2))
            assert g[r] == pytest.approx(expected, rel=1e-13)
            assert log_g[r] == pytest.approx(math.log(expected), rel=1e-13, abs=1e-14)
            np.testing.assert_allclose([gx[r], gy[r]], grad, rtol=1e-12, atol=1e-14)
        assert len(g) == 15


def test_theta_nh_rate_is_a_backward_difference_that_skips_jumps():
    rate = ThetaNhRate()
    assert rate.update(0.1, 0.01) == 0.0
    assert rate.update(0.12, 0.01) == pytest.approx(2.0)
    rate.reset()
    assert rate.update(PI - 0.01, 0.01) == 0.0
    assert rate.update(-PI + 0.01, 0.01) == pytest.approx(2.0)  # wrapped across ±π
    assert rate.update(0.0, 0.01) == 0.0  # a flip of s: skipped
    assert rate.update(0.4, 0.01) == pytest.approx(40.0)  # 0.4 <= 0.5 is kept
    assert rate.update(0.95, 0.01) == 0.0  # 0.55 > 0.5 is skipped
    with pytest.raises(InvalidParameter, match="dt"):
        rate.update(0.9, 0.0)


def test_parameters_are_validated_with_named_messages():
    with pytest.raises(InvalidParameter, match=r"DynamicParams\.k = 1\.0: expected .*> 1"):
        DynamicParams(k=1.0)
    with pytest.raises(InvalidParameter, match=r"DynamicParams\.X = 0"):
        DynamicParams(X=0)
    with pytest.raises(InvalidParameter, match="reading = 'R2'"):
        DynamicParams(reading="R2")
    with pytest.raises(InvalidParameter, match="obstacle_function"):
        DynamicParams(obstacle_function="sum")
    assert DynamicParams.from_mapping({"lambda": 2.0, "k": 4}).lam == 2.0
    with pytest.raises(InvalidParameter, match="'lam'"):
        DynamicParams.from_mapping({"lam": 2.0})
    nav = DynamicNavigation(DynamicParams(), PASS_GOALS, RADII)
    bad = np.array(PASS_STARTS, dtype=float)
    bad[2, 3] = np.nan
    with pytest.raises(InvalidParameter, match="v = nan"):
        nav.control(2, bad, 0.0)
    bad[2, :2] = np.nan  # a NaN position is refused, never propagated
    with pytest.raises(InvalidParameter, match="position of agent agent3"):
        nav.evaluate(2, bad[:, :2])
    with pytest.raises(InvalidParameter, match=r"goals shape"):
        DynamicNavigation(DynamicParams(), [[0, 0]], [0.01])


# -- closed loop: sample-and-hold, exact speed, substepped position ---------------------------


def _hold_speed(v0, a, d, t, set_valued):
    """v(t) of v' = -a v + d with a > 0 held; R0's set-valued sgn stops v at 0."""
    v_inf = d / a
    if set_valued:
        if v0 == 0.0:
            return 0.0
        if v_inf != 0.0 and (v_inf > 0) != (v0 > 0):
            if math.log((v0 - v_inf) / -v_inf) / a <= t:
                return 0.0
    return v_inf + (v0 - v_inf) * math.exp(-a * t)


def simulate(nav, states, duration, dt, substeps=5):
    """Return final states, min pair centre distance, path lengths, history of speeds."""
    states = np.array(states, dtype=float)
    rates = [ThetaNhRate() for _ in range(nav.n_agents)]
    set_valued = nav.params.reading == "R0"
    min_dist, path, speeds = np.inf, np.zeros(nav.n_agents), []
    h = dt / substeps
    for _ in range(int(round(duration / dt))):
        controls = [
            nav.control(i, states, rates[i].update(nav.theta_nh(i, states), dt))
            for i in range(nav.n_agents)
        ]
        for i, c in enumerate(controls):
            x, y, th, v = states[i]
            for s in range(substeps):
                tm = (s + 0.5) * h
                vm = _hold_speed(v, c.damping, c.drive, tm, set_valued)
                x += vm * math.cos(th + c.omega * tm) * h
                y += vm * math.sin(th + c.omega * tm) * h
                path[i] += abs(vm) * h
            states[i] = (
                x,
                y,
                th + c.omega * dt,
                _hold_speed(v, c.damping, c.drive, dt, set_valued),
            )
        assert np.all(np.isfinite(states))
        speeds.append(states[:, 3].copy())
        min_dist = min(
            min_dist,
            min(
                np.hypot(*(states[a, :2] - states[b, :2]))
                for a, b in combinations(range(nav.n_agents), 2)
            ),
        )
    return states, min_dist, path, np.array(speeds)


def test_r0_leaves_agents_at_rest_and_stops_moving_agents_within_milliseconds():
    nav = DynamicNavigation(DynamicParams(reading="R0"), PASS_GOALS, RADII)
    final, _, path, _ = simulate(nav, PASS_STARTS, duration=0.5, dt=2e-3)
    assert np.all(path == 0.0)
    start = np.array(PASS_STARTS, dtype=float)  # headings may turn in place, positions stay
    np.testing.assert_array_equal(final[:, [0, 1, 3]], start[:, [0, 1, 3]])
    moving = np.array(PASS_STARTS, dtype=float)
    moving[2:, 3] = 0.5
    _, _, path, speeds = simulate(nav, moving, duration=0.1, dt=1e-3)
    stopped = np.argmax(np.all(speeds == 0.0, axis=1))
    assert np.all(speeds[stopped:] == 0.0) and 1 <= stopped + 1 <= 5  # stopped within 5 ms
    assert np.all(path[2:] > 0.0) and np.all(path[2:] < 2e-3) and np.all(path[:2] == 0.0)


def test_r1_pass_avoids_collisions_and_approaches_the_goals():
    nav = DynamicNavigation(DynamicParams(), PASS_GOALS, RADII)
    goals = np.array(PASS_GOALS)[:, :2]
    start_error = np.hypot(*(np.array(PASS_STARTS)[:, :2] - goals).T)
    final, min_dist, path, _ = simulate(nav, PASS_STARTS, duration=6.0, dt=5e-3)
    error = np.hypot(*(final[:, :2] - goals).T)
    assert min_dist > 0.02  # centres farther apart than r_i + r_j
    assert np.all(error[2:] < 0.1 * start_error[2:])
    assert np.all(error[:2] < 1e-3)
    assert np.all(path[2:] > 0.9)


def test_x_not_below_g_at_the_destinations_is_warned():
    """§C.2 eq. (3): X < G_i(q_d1, ..., q_dN), else f stays active at the goals."""
    import warnings

    from dualnav.errors import DualnavWarning

    base = DynamicParams.from_mapping({"workspace_radius": 1.0})
    g = DynamicNavigation(base, PASS_GOALS, RADII).g_at_goals()
    too_large = DynamicParams.from_mapping({"workspace_radius": 1.0, "X": float(g.min()) * 2})
    with pytest.warns(DualnavWarning, match=r"X = .* is not below G_i at the destinations"):
        DynamicNavigation(too_large, PASS_GOALS, RADII)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DualnavWarning)
        DynamicNavigation(base, PASS_GOALS, RADII)  # the paper's X = 1e-4 meets eq. (3)


def test_progress_is_reported_within_a_long_output_interval(monkeypatch):
    from dualnav.control import load_planar_scenario, planar_simulator, simulate_planar
    from dualnav.control.builtin import builtin_text

    # every chance to report is taken: the run may be shorter than the 0.5 s interval
    monkeypatch.setattr(planar_simulator, "PROGRESS_INTERVAL", 0.0)

    # dt = duration: one row at the end, 5000 control periods of 2 ms before it
    text = builtin_text("planar", "s1-pass")
    text = text.replace("duration = 200.0", "duration = 10.0").replace("dt = 0.01", "dt = 10.0")
    calls: list[tuple[float, float]] = []
    simulate_planar(
        load_planar_scenario("long-dt", text), progress=lambda t, d: calls.append((t, d))
    )
    assert any(0.0 < t < 10.0 for t, _ in calls), "no progress within the row"
    assert all(0.0 <= t <= 10.0 and d == 10.0 for t, d in calls)
