"""Planar fingers, EQUATIONS.md §B: eq. (4) with eq. (10), laws (11)/(12), spacing §B.6."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import assert_gradient_matches, ln_phi, richardson  # noqa: E402

from dualnav.errors import ConstraintViolation, InvalidParameter  # noqa: E402
from dualnav.navigation.core import navigation_function, wrap_angle  # noqa: E402
from dualnav.navigation.fingers import (  # noqa: E402
    FingerNavigation,
    FingerParams,
    Sector,
)

KS = (2.0, 4.0, 20.0, 80.0)
D_MIN, D_MAX = 0.01, 0.02
N_STATES = 200


def polar(rho: float, angle: float) -> np.ndarray:
    return np.array([rho * math.cos(angle), rho * math.sin(angle)])


def sample_sector(rng: np.random.Generator) -> Sector:
    return Sector(
        rng.uniform(-math.pi, math.pi), math.radians(rng.uniform(8.0, 60.0)), D_MIN, D_MAX
    )


def lower_angle(sector: Sector, angle: str) -> float:
    """Lowest allowed theta sampled: -d_theta (abs), further round for the signed variant."""
    if angle == "abs":
        return -sector.half_angle
    return max(-math.pi + 0.05, -3.0 * sector.half_angle)


def sample_position(
    rng: np.random.Generator, sector: Sector, angle: str, kind: int
) -> tuple[np.ndarray, float]:
    """A position of kind 0 (interior), 1 (near d_min), 2 (near d_max), 3 (near the angle edge).

    Near means within 1e-4 m of the bound (log-uniform down to 1e-8 m). Returns the position and
    its distance to the nearest bound [m].
    """
    lo = lower_angle(sector, angle)
    rho = rng.uniform(D_MIN + 1e-4, D_MAX - 1e-4)
    theta = rng.uniform(lo + 0.05 * sector.half_angle, 0.95 * sector.half_angle)
    delta = 10.0 ** rng.uniform(-8.0, -4.0)
    if kind == 1:
        rho = D_MIN + delta
    elif kind == 2:
        rho = D_MAX - delta
    elif kind == 3:
        upper = angle == "signed" or rng.random() < 0.5
        theta = sector.half_angle - delta / rho if upper else -sector.half_angle + delta / rho
    dist = min(rho - D_MIN, D_MAX - rho, rho * (sector.half_angle - theta))
    if angle == "abs":
        dist = min(dist, rho * (sector.half_angle + theta))
    return polar(rho, sector.center + theta), dist


def sample_goal(rng: np.random.Generator, sector: Sector) -> np.ndarray:
    rho = rng.uniform(0.6 * D_MIN, 1.4 * D_MAX)  # also outside, as in §V-B runs B2 and B3
    return polar(rho, sector.center + rng.uniform(-1.5, 1.5) * sector.half_angle)


def single_finger_states(angle: str, k: float, seed: int):
    rng = np.random.default_rng(seed)
    for n in range(N_STATES):
        sector = sample_sector(rng)
        nav = FingerNavigation(FingerParams(k=k, angle=angle), [sector], [sample_goal(rng, sector)])
        position, dist = sample_position(rng, sector, angle, n % 4)
        yield nav, position, dist, n % 4


@pytest.mark.parametrize("angle", ["abs", "signed"])
@pytest.mark.parametrize("k", KS)
def test_phi_gradient_matches_central_differences(angle: str, k: float) -> None:
    for nav, x, dist, kind in single_finger_states(angle, k, seed=int(k) + len(angle)):
        value = nav.evaluate(0, x[None, :])
        step = min(1e-6, 1e-2 * dist)
        numeric = richardson(lambda q, nav=nav: ln_phi(nav, 0, q[None, :]), x, step)
        context = f"({angle}, k={k}, kind={kind}, x={x.tolist()}, dist={dist:.3g})"
        assert_gradient_matches(value.gradient / value.phi, numeric, 1e-6, 0.0, context)
        if kind == 0:  # away from the bounds phi itself is well conditioned
            numeric_phi = richardson(lambda q, nav=nav: nav.evaluate(0, q[None, :]).phi, x, step)
            assert_gradient_matches(value.gradient, numeric_phi, 1e-6, 0.0, context)


@pytest.mark.parametrize("angle", ["abs", "signed"])
def test_constraint_gradients_match_central_differences(angle: str) -> None:
    for nav, x, dist, kind in single_finger_states(angle, 2.0, seed=7 + len(angle)):
        values, gradients = nav.constraints(0, x)
        assert values.shape == (3,) and gradients.shape == (3, 2)
        assert np.all(values > 0.0)
        numeric = richardson(lambda q, nav=nav: nav.constraints(0, q)[0], x, min(1e-6, 1e-2 * dist))
        for row in range(3):
            assert_gradient_matches(
                gradients[row], numeric[row], 1e-6, 0.0, f"row {row} ({angle}, kind={kind})"
            )


@pytest.mark.parametrize("k", KS)
def test_phi_gradient_with_spacing_matches_central_differences(k: float) -> None:
    rng = np.random.default_rng(100 + int(k))
    spacing = 0.004
    sectors = [Sector.from_degrees(c, 30.0, D_MIN, D_MAX) for c in (25.0, 0.0, -25.0)]
    nav = FingerNavigation(
        FingerParams(k=k, spacing=spacing),
        sectors,
        [polar(0.015, math.radians(c)) for c in (20, 0, -20)],
    )
    checked = 0
    while checked < N_STATES:
        near = checked % 2 == 1
        q = np.array([sample_position(rng, s, "abs", int(rng.integers(4)))[0] for s in sectors])
        if near:  # finger 1 within 1e-4 m of the spacing bound to finger 0
            direction = rng.normal(size=2)
            q[1] = q[0] + (spacing + 10.0 ** rng.uniform(-8, -4)) * direction / np.linalg.norm(
                direction
            )
        if any(min(f[1] for f in nav.factors(i, q)) <= 0.0 for i in range(3)):
            continue
        for i in range(3):
            value = nav.evaluate(i, q)
            margins = nav.margins(i, q[i])
            gaps = [np.linalg.norm(q[i] - q[j]) - spacing for j in range(3) if j != i]
            dist = min(margins.d_max, margins.d_min, np.linalg.norm(q[i]) * margins.angle, *gaps)

            def f(x, i=i, q=q):
                moved = q.copy()
                moved[i] = x
                return ln_phi(nav, i, moved)

            numeric = richardson(f, q[i], min(1e-6, 1e-2 * dist))
            context = f"(k={k}, finger {i}, near={near}, q={q.tolist()})"
            assert_gradient_matches(value.gradient / value.phi, numeric, 1e-6, 0.0, context)
        checked += 1


@pytest.mark.parametrize("angle", ["abs", "signed"])
@pytest.mark.parametrize("k", KS)
def test_evaluate_equals_core_navigation_function_on_the_eq10_factors(angle: str, k: float) -> None:
    for nav, x, _, _ in single_finger_states(angle, k, seed=50 + int(k)):
        sector, goal = nav.sectors[0], nav.goals[0]
        rho2 = float(x[0]) ** 2 + float(x[1]) ** 2  # the same rounding as the code: the
        # factors near a bound (b ~ 1e-10) are as sensitive as that
        theta = wrap_angle(math.atan2(x[1], x[0]) - sector.center)
        grad_theta = np.array([-x[1], x[0]]) / rho2
        if angle == "abs":
            b3, g3 = sector.half_angle**2 - theta**2, -2.0 * theta * grad_theta
        else:
            b3, g3 = sector.half_angle - theta, -grad_theta
        expected = navigation_function(
            float((x - goal) @ (x - goal)),
            2.0 * (x - goal),
            [D_MAX**2 - rho2, rho2 - D_MIN**2, b3],
            [-2.0 * x, 2.0 * x, g3],
            k,
        )
        value = nav.evaluate(0, x[None, :])
        assert value.phi == pytest.approx(expected.phi, rel=1e-12, abs=0.0)
        assert value.log_b == pytest.approx(expected.log_b, rel=1e-12, abs=0.0)
        assert_gradient_matches(value.gradient, expected.gradient, 1e-10, 0.0)


@pytest.mark.parametrize("angle", ["abs", "signed"])
@pytest.mark.parametrize("k", KS)
def test_phi_is_zero_with_zero_gradient_at_the_goal(angle: str, k: float) -> None:
    sectors = [Sector.from_degrees(c, 15.0, D_MIN, D_MAX) for c in (40.0, 0.0, -40.0)]
    goals = np.array([polar(0.015, math.radians(c + 5.0)) for c in (40.0, 0.0, -40.0)])
    nav = FingerNavigation(FingerParams(k=k, angle=angle, spacing=0.002), sectors, goals)
    for i in range(3):
        value = nav.evaluate(i, goals)
        assert value.phi == 0.0
        assert np.array_equal(value.gradient, np.zeros(2))
        assert np.array_equal(nav.control(i, goals), np.zeros(2))


@pytest.mark.parametrize("angle", ["abs", "signed"])
@pytest.mark.parametrize("k", KS)
def test_phi_tends_to_one_at_each_boundary(angle: str, k: float) -> None:
    # Unit geometry: each boundary point lies at distance 1 from the goal, so gamma^k = 1 and
    # 1 - phi ~ G / k -> 0 for every k (at the paper's scale gamma^80 ~ 1e-320 and phi -> 1
    # would need G below the smallest double).
    half = math.radians(30.0)
    nav = FingerNavigation(
        FingerParams(k=k, angle=angle), [Sector(0.0, half, 1.0, 3.0)], [[2.0, 0.0]]
    )
    boundaries = {
        "d_min": lambda d: polar(1.0 + d, 0.0),
        "d_max": lambda d: polar(3.0 - d, 0.0),
        "angle": lambda d: polar(math.sqrt(3.0), half - d),
    }
    for name, point in boundaries.items():
        phis = [nav.evaluate(0, point(d)[None, :]).phi for d in 10.0 ** -np.arange(1.0, 13.0)]
        assert np.all(np.diff(phis) >= 0.0), f"{name}: phi not increasing towards it: {phis}"
        assert 1.0 - phis[8] < 1e-6, f"{name}: phi = {phis[8]} at 1e-9 from the boundary"
        assert phis[-1] <= 1.0


def test_phi_tends_to_one_at_the_paper_scale_for_k2() -> None:
    nav = FingerNavigation(
        FingerParams(k=2.0), [Sector.from_degrees(0, 15, D_MIN, D_MAX)], [[0.015, 0]]
    )
    inside = np.nextafter(D_MAX, 0.0)
    at_edge = {
        "d_max": polar(inside, 0.1),
        "d_min": polar(np.nextafter(D_MIN, 1.0), 0.1),
        "angle": polar(0.015, np.nextafter(math.radians(15.0), 0.0)),
    }
    for name, x in at_edge.items():
        assert 1.0 - nav.evaluate(0, x[None, :]).phi < 1e-6, name


@pytest.mark.parametrize(
    ("position", "factor", "message"),
    [
        (
            polar(0.021, 0.0),
            "finger index: d_max",
            "finger index: d_max is violated: its value is -4.1e-05, expected > 0 "
            "(rho = 0.021 m, expected < d_max = 0.02 m)",
        ),
        (
            polar(0.009, 0.0),
            "finger index: d_min",
            "finger index: d_min is violated: its value is -1.9e-05, expected > 0 "
            "(rho = 0.009 m, expected > d_min = 0.01 m)",
        ),
        (
            np.zeros(2),
            "finger index: d_min",
            "finger index: d_min is violated: its value is -0.0001, expected > 0 "
            "(rho = 0 m, expected > d_min = 0.01 m)",
        ),
        (
            polar(0.015, math.radians(60.0)),
            "finger index: angle",
            "finger index: angle is violated: its value is -0.053308, expected > 0 "
            "(theta = 20 deg from the sector centre, expected |theta| < half_angle = 15 deg)",
        ),
        (
            polar(0.015, math.radians(40.0)) + [0.0005, 0.0],
            "finger index: spacing to finger thumb",
            "finger index: spacing to finger thumb is violated: its value is -3.75e-06, "
            "expected > 0 "
            "(distance = 0.0005 m, expected > spacing = 0.002 m)",
        ),
    ],
)
def test_violation_names_finger_constraint_and_value(position, factor, message) -> None:
    sectors = [
        Sector.from_degrees(40.0, 15.0, D_MIN, D_MAX),
        Sector.from_degrees(0, 15, D_MIN, D_MAX),
    ]
    nav = FingerNavigation(
        FingerParams(spacing=0.002), sectors, np.zeros((2, 2)), names=["index", "thumb"]
    )
    thumb = polar(0.015, math.radians(40.0))
    positions = np.array([position, thumb])
    with pytest.raises(ConstraintViolation) as info:
        nav.evaluate(0, positions)
    assert info.value.factor == factor
    assert str(info.value) == message
    with pytest.raises(ConstraintViolation, match=factor):
        nav.control(0, positions)


def test_signed_variant_is_one_sided() -> None:
    sector = Sector.from_degrees(0.0, 15.0, D_MIN, D_MAX)
    signed = FingerNavigation(FingerParams(angle="signed"), [sector], [[0.015, 0.0]])
    two_sided = FingerNavigation(FingerParams(angle="abs"), [sector], [[0.015, 0.0]])
    below = polar(0.015, math.radians(-40.0))[None, :]
    assert 0.0 < signed.evaluate(0, below).phi < 1.0
    assert signed.margins(0, below[0]).angle == pytest.approx(math.radians(55.0))
    with pytest.raises(ConstraintViolation, match=r"\|theta\| < half_angle = 15 deg"):
        two_sided.evaluate(0, below)
    above = polar(0.015, math.radians(16.0))[None, :]
    with pytest.raises(ConstraintViolation, match=r"expected theta < half_angle = 15 deg"):
        signed.evaluate(0, above)


def test_margins_factors_and_constraints_agree_with_their_definitions() -> None:
    sector = Sector.from_degrees(40.0, 15.0, D_MIN, D_MAX)
    nav = FingerNavigation(
        FingerParams(spacing=0.003), [sector, sector], np.zeros((2, 2)), ["a", "b"]
    )
    q = np.array([polar(0.012, math.radians(50.0)), polar(0.019, math.radians(30.0))])
    m = nav.margins(0, q[0])
    assert (m.d_max, m.d_min, m.angle) == pytest.approx((0.008, 0.002, math.radians(5.0)))
    names, values = zip(*nav.factors(0, q), strict=True)
    assert names == (
        "finger a: d_max",
        "finger a: d_min",
        "finger a: angle",
        "finger a: spacing to finger b",
    )
    expected = (
        D_MAX**2 - 0.012**2,
        0.012**2 - D_MIN**2,
        math.radians(15) ** 2 - math.radians(10) ** 2,
        float(np.sum((q[0] - q[1]) ** 2)) - 0.003**2,
    )
    assert values == pytest.approx(expected, rel=1e-12)
    assert nav.constraints(0, q[0])[0] == pytest.approx(expected[:3], rel=1e-12)
    assert math.exp(nav.evaluate(0, q).log_b) == pytest.approx(math.prod(expected), rel=1e-12)


def test_controls_are_law_12_for_every_finger() -> None:
    sectors = [Sector.from_degrees(c, 15.0, D_MIN, D_MAX) for c in (40.0, 0.0, -40.0)]
    nav = FingerNavigation(
        FingerParams(K=0.5), sectors, [polar(0.015, math.radians(c)) for c in (45, 5, -35)]
    )
    q = np.array([polar(0.013, math.radians(c)) for c in (35.0, -5.0, -45.0)])
    u = nav.controls(q)
    assert u.shape == (3, 2)
    for i in range(3):
        assert np.array_equal(u[i], nav.control(i, q))
        assert np.array_equal(u[i], -0.5 * nav.evaluate(i, q).gradient)


@pytest.mark.parametrize(
    "build",
    [
        lambda: Sector(0.0, math.pi, D_MIN, D_MAX),
        lambda: Sector(0.0, 0.0, D_MIN, D_MAX),
        lambda: Sector(0.0, 0.2, -0.001, D_MAX),
        lambda: Sector(0.0, 0.2, D_MIN, D_MIN),
        lambda: Sector(float("nan"), 0.2, D_MIN, D_MAX),
        lambda: FingerParams(k=1.0),
        lambda: FingerParams(K=0.0),
        lambda: FingerParams(angle="both"),
        lambda: FingerParams(spacing=0.0),
        lambda: FingerNavigation(FingerParams(), [Sector(0, 0.2, D_MIN, D_MAX)], [[0.0, 0.0, 0.0]]),
        lambda: FingerNavigation(
            FingerParams(), [Sector(0, 0.2, D_MIN, D_MAX)] * 2, np.zeros((2, 2)), names=["a", "a"]
        ),
        lambda: FingerNavigation(
            FingerParams(), [Sector(0, 0.2, D_MIN, D_MAX)], [[0.0, 0.0]]
        ).evaluate(0, [[float("nan"), 0.0]]),
        lambda: FingerNavigation(
            FingerParams(), [Sector(0, 0.2, D_MIN, D_MAX)], [[0.0, 0.0]]
        ).evaluate(1, [[0.015, 0.0]]),
    ],
)
def test_bad_inputs_raise_invalid_parameter(build) -> None:
    with pytest.raises(InvalidParameter):
        build()


# --- closed loop: SCENARIOS.md §1 finger scenarios, law (12) by explicit Euler ---------------

SCENARIOS = {  # name: (sector centres [deg], half angle [deg], start polar, goal polar)
    "s0-fingers-dmin": ((0.0, 120.0, -120.0), 60.0, (0.0115, -50.0), (0.0115, 50.0)),
    "s0-fingers-dmax": ((40.0, 0.0, -40.0), 15.0, (0.013, -5.0), (0.025, 5.0)),
    "s0-fingers-angle": ((40.0, 0.0, -40.0), 15.0, (0.015, -5.0), (0.015, 25.0)),
}


def simulate(name: str, k: float = 2.0, dt: float = 1e-3, duration: float = 50.0):
    """Euler on law (12); a step that would leave the allowed set is halved and retried."""
    centres, half, (rho0, a0), (rho1, a1) = SCENARIOS[name]
    sectors = [Sector.from_degrees(c, half, D_MIN, D_MAX) for c in centres]
    start = np.array([polar(rho0, math.radians(c + a0)) for c in centres])
    goals = np.array([polar(rho1, math.radians(c + a1)) for c in centres])
    nav = FingerNavigation(FingerParams(k=k, K=1e-3), sectors, goals)
    q, u = start, nav.controls(start)
    path = [q]
    for _ in range(round(duration / dt)):
        done, step = 0.0, dt
        while done < dt:
            step = min(step, dt - done)
            trial = q + step * u
            try:
                u_trial = nav.controls(trial)  # raises outside the allowed set
            except ConstraintViolation:
                step /= 2.0
                assert step > 1e-12, "the step size collapsed"
                continue
            q, u, done = trial, u_trial, done + step
        path.append(q)
    path = np.array(path)
    rho = np.hypot(path[..., 0], path[..., 1])
    theta = np.degrees(
        np.angle(np.exp(1j * (np.arctan2(path[..., 1], path[..., 0]) - np.radians(centres))))
    )
    return path, rho, theta, goals, half


def test_dmin_scenario_reaches_its_goals_with_positive_margins() -> None:
    path, rho, theta, goals, half = simulate("s0-fingers-dmin")
    assert np.all(np.linalg.norm(path[-1] - goals, axis=1) < 1e-9)
    margins = np.array([(D_MAX - rho).min(), (rho - D_MIN).min(), (half - np.abs(theta)).min()])
    assert np.all(margins > 0.0)
    # §V-B run B1 (k = 2): margins 6.4e-3, 1.5e-3 and 10 deg
    assert margins == pytest.approx([6.4e-3, 1.5e-3, 10.0], rel=0.02)
    assert rho.min() > D_MIN  # an outward arc: the straight chord would dip to rho = 0.0074


def test_dmax_scenario_stops_strictly_inside_d_max() -> None:
    path, rho, theta, _, _ = simulate("s0-fingers-dmax")
    assert np.all(rho < D_MAX) and np.all(rho > D_MIN) and np.all(np.abs(theta) < 15.0)
    assert np.abs(path[-1] - path[-5001]).max() < 1e-7  # stopped: < 0.1 µm over the last 5 s
    assert rho[-1] == pytest.approx(np.full(3, 0.01876), abs=1e-5)  # §V-B run B2, k = 2
    assert (D_MAX - rho).min() == pytest.approx(1.24e-3, rel=0.01)


def test_angle_scenario_stops_strictly_inside_the_sector() -> None:
    path, rho, theta, _, _ = simulate("s0-fingers-angle")
    assert np.all(np.abs(theta) < 15.0) and np.all(rho < D_MAX) and np.all(rho > D_MIN)
    assert np.abs(path[-1] - path[-5001]).max() < 1e-7
    assert theta[-1] == pytest.approx(np.full(3, 12.1), abs=0.05)  # §V-B run B3, k = 2
    assert (15.0 - np.abs(theta)).min() == pytest.approx(2.90, abs=0.01)


@pytest.mark.parametrize(
    ("name", "index", "expected", "tol"),
    [("s0-fingers-dmax", "rho", 0.01937, 5e-6), ("s0-fingers-angle", "theta", 13.6, 0.05)],
)
def test_k4_stops_closer_to_the_active_constraint(
    name: str, index: str, expected: float, tol: float
) -> None:
    _, rho, theta, _, _ = simulate(name, k=4.0, dt=2e-3)
    final = rho[-1] if index == "rho" else theta[-1]
    assert final == pytest.approx(np.full(3, expected), abs=tol)  # §V-B runs B2, B3 with k = 4
    assert np.all(final < (D_MAX if index == "rho" else 15.0))


@pytest.mark.parametrize("angle", ["abs", "signed"])
def test_constraints_are_positive_exactly_where_evaluate_accepts_the_state(angle: str) -> None:
    rng = np.random.default_rng(9)
    sector = Sector.from_degrees(30.0, 15.0, D_MIN, D_MAX)
    nav = FingerNavigation(FingerParams(angle=angle), [sector], [[0.015, 0.0]])
    for _ in range(300):  # points within a few ulp of a bound, on both sides
        rho = rng.choice([D_MIN, D_MAX, 0.015]) * (1.0 + rng.integers(-4, 5) * 2.0**-52)
        theta = sector.center + rng.choice([-1.0, 1.0, 0.2]) * sector.half_angle
        theta *= 1.0 + rng.integers(-4, 5) * 2.0**-52
        x = polar(rho, theta)
        feasible = bool(np.all(nav.constraints(0, x)[0] > 0.0))
        assert feasible == all(value > 0.0 for _, value in nav.factors(0, x[None, :]))
        try:
            nav.evaluate(0, x[None, :])
            accepted = True
        except ConstraintViolation:
            accepted = False
        assert accepted == feasible, (x.tolist(), nav.factors(0, x[None, :]))


def test_signed_variant_is_bounded_by_the_wrap_opposite_the_sector() -> None:
    sector = Sector.from_degrees(0.0, 15.0, D_MIN, D_MAX)
    nav = FingerNavigation(FingerParams(angle="signed"), [sector], [[0.015, 0.0]])
    just_before = nav.evaluate(0, polar(0.015, math.radians(-179.99))[None, :])
    assert 0.0 < just_before.phi < 0.99  # beta_3 = d_theta + pi there, not 0
    with pytest.raises(ConstraintViolation, match="theta = 179.99 deg"):
        nav.evaluate(0, polar(0.015, math.radians(179.99))[None, :])
