"""3-D fingers, EQUATIONS.md §D.4: the §B law with the cone angle about a nominal direction."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import assert_gradient_matches, central_difference, ln_phi, richardson  # noqa: E402

from dualnav.errors import ConstraintViolation, InvalidParameter  # noqa: E402
from dualnav.navigation.fingers import FingerNavigation, FingerParams, Sector  # noqa: E402
from dualnav.navigation.fingers3d import ConeSector, FingerNavigation3D  # noqa: E402

KS = (2.0, 4.0, 20.0, 80.0)
D_MIN, D_MAX = 0.01, 0.02
N_STATES = 200


def cone_angle_squared(r: np.ndarray, n: np.ndarray) -> float:
    """theta^2 from the definition of §D.4, for finite differences of the angle constraint."""
    return math.atan2(float(np.linalg.norm(np.cross(r, n))), float(r @ n)) ** 2


def frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``n`` to an orthonormal basis."""
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def cone_point(n: np.ndarray, rho: float, theta: float, azimuth: float) -> np.ndarray:
    u, v = frame(n)
    side = math.cos(azimuth) * u + math.sin(azimuth) * v
    return rho * (math.cos(theta) * n + math.sin(theta) * side)


def random_cone(rng: np.random.Generator) -> ConeSector:
    return ConeSector(rng.normal(size=3), math.radians(rng.uniform(8.0, 80.0)), D_MIN, D_MAX)


def sample_position(rng, cone: ConeSector, kind: int) -> tuple[np.ndarray, float]:
    """Kind 0 interior, 1 near d_min, 2 near d_max, 3 near the cone (within 1e-4 m)."""
    rho = rng.uniform(D_MIN + 1e-4, D_MAX - 1e-4)
    theta = rng.uniform(0.0, 0.95 * cone.half_angle)
    delta = 10.0 ** rng.uniform(-8.0, -4.0)
    if kind == 1:
        rho = D_MIN + delta
    elif kind == 2:
        rho = D_MAX - delta
    elif kind == 3:
        theta = cone.half_angle - delta / rho
    dist = min(rho - D_MIN, D_MAX - rho, rho * (cone.half_angle - theta))
    return cone_point(cone.direction, rho, theta, rng.uniform(-math.pi, math.pi)), dist


def sample_goal(rng, cone: ConeSector) -> np.ndarray:
    theta = rng.uniform(0.0, 1.5 * cone.half_angle)
    rho = rng.uniform(0.6 * D_MIN, 1.4 * D_MAX)
    return cone_point(cone.direction, rho, theta, rng.uniform(-math.pi, math.pi))


@pytest.mark.parametrize("k", KS)
def test_phi_gradient_matches_central_differences(k: float) -> None:
    rng = np.random.default_rng(int(k))
    for n in range(N_STATES):
        cone = random_cone(rng)
        nav = FingerNavigation3D(FingerParams(k=k), [cone], [sample_goal(rng, cone)])
        x, dist = sample_position(rng, cone, n % 4)
        value = nav.evaluate(0, x[None, :])
        assert value.gradient.shape == (3,)
        step = min(1e-6, 1e-2 * dist)
        numeric = richardson(lambda q, nav=nav: ln_phi(nav, 0, q[None, :]), x, step)
        context = f"(k={k}, kind={n % 4}, x={x.tolist()}, dist={dist:.3g})"
        assert_gradient_matches(value.gradient / value.phi, numeric, 1e-6, 0.0, context)
        if n % 4 == 0:
            numeric_phi = richardson(lambda q, nav=nav: nav.evaluate(0, q[None, :]).phi, x, step)
            assert_gradient_matches(value.gradient, numeric_phi, 1e-6, 0.0, context)


def test_constraint_gradients_match_central_differences() -> None:
    rng = np.random.default_rng(11)
    for n in range(N_STATES):
        cone = random_cone(rng)
        nav = FingerNavigation3D(FingerParams(), [cone], [sample_goal(rng, cone)])
        x, dist = sample_position(rng, cone, n % 4)
        values, gradients = nav.constraints(0, x)
        assert values.shape == (3,) and gradients.shape == (3, 3) and np.all(values > 0.0)
        numeric = richardson(lambda q, nav=nav: nav.constraints(0, q)[0], x, min(1e-6, 1e-2 * dist))
        for row in range(3):
            assert_gradient_matches(gradients[row], numeric[row], 1e-6, 0.0, f"row {row}, n={n}")


@pytest.mark.parametrize("k", KS)
def test_phi_gradient_with_spacing_matches_central_differences(k: float) -> None:
    rng = np.random.default_rng(200 + int(k))
    spacing = 0.004
    axes = [np.array([math.cos(a), math.sin(a), 0.3]) for a in (0.4, 0.0, -0.4)]
    cones = [ConeSector(n, math.radians(30.0), D_MIN, D_MAX) for n in axes]
    nav = FingerNavigation3D(
        FingerParams(k=k, spacing=spacing), cones, [0.015 * c.direction for c in cones]
    )
    checked = 0
    while checked < N_STATES:
        q = np.array([sample_position(rng, c, int(rng.integers(4)))[0] for c in cones])
        if checked % 2:  # finger 1 within 1e-4 m of the spacing bound to finger 0
            direction = rng.normal(size=3)
            gap = spacing + 10.0 ** rng.uniform(-8, -4)
            q[1] = q[0] + gap * direction / np.linalg.norm(direction)
        if any(min(f[1] for f in nav.factors(i, q)) <= 0.0 for i in range(3)):
            continue
        for i in range(3):
            value = nav.evaluate(i, q)
            m = nav.margins(i, q[i])
            gaps = [np.linalg.norm(q[i] - q[j]) - spacing for j in range(3) if j != i]
            dist = min(m.d_max, m.d_min, np.linalg.norm(q[i]) * math.sin(m.angle), *gaps)

            def f(x, i=i, q=q):
                moved = q.copy()
                moved[i] = x
                return ln_phi(nav, i, moved)

            numeric = richardson(f, q[i], min(1e-6, 1e-2 * dist))
            context = f"(k={k}, finger {i}, q={q.tolist()})"
            assert_gradient_matches(value.gradient / value.phi, numeric, 1e-6, 0.0, context)
        checked += 1


@pytest.mark.parametrize("k", KS)
@pytest.mark.parametrize("offset", ["on the axis", "1e-9 m off the axis", "1e-9 rad off the axis"])
def test_gradient_near_the_axis_is_finite_and_correct(k: float, offset: str) -> None:
    rng = np.random.default_rng(300)
    for _ in range(20):
        cone = random_cone(rng)
        n = cone.direction
        u, _ = frame(n)
        rho = rng.uniform(0.012, 0.018)
        x = {
            "on the axis": rho * n,
            "1e-9 m off the axis": rho * n + 1e-9 * u,
            "1e-9 rad off the axis": cone_point(n, rho, 1e-9, rng.uniform(-3, 3)),
        }[offset]
        nav = FingerNavigation3D(FingerParams(k=k), [cone], [sample_goal(rng, cone)])
        value = nav.evaluate(0, x[None, :])
        assert np.all(np.isfinite(value.gradient))
        numeric = richardson(lambda q, nav=nav: ln_phi(nav, 0, q[None, :]), x, 1e-6)
        assert_gradient_matches(value.gradient / value.phi, numeric, 1e-6, 0.0, offset)
        _, gradients = nav.constraints(0, x)
        # |grad theta^2| ~ 2 |r_perp| / rho^2: 0 on the axis, ~1e-5 at 1e-9 m from it. The
        # difference quotient's h^2 term (~ h^2 / rho^3) must stay below that: h = 1e-10 m.
        grad_theta2 = central_difference(lambda q, n=n: cone_angle_squared(q, n), x, 1e-10)
        assert_gradient_matches(gradients[2], -grad_theta2, 1e-6, 1e-12, offset)


@pytest.mark.parametrize("spacing", [None, 0.003])
def test_planar_direction_reproduces_the_planar_abs_law(spacing: float | None) -> None:
    rng = np.random.default_rng(400)
    for trial in range(N_STATES):
        centres = rng.uniform(-math.pi, math.pi, size=3)
        half = math.radians(rng.uniform(8.0, 60.0))
        sectors = [Sector(c, half, D_MIN, D_MAX) for c in centres]
        cones = [ConeSector([math.cos(c), math.sin(c), 0.0], half, D_MIN, D_MAX) for c in centres]
        goals = rng.uniform(-0.02, 0.02, size=(3, 2))
        params = FingerParams(k=float(rng.choice(KS)), spacing=spacing)
        planar = FingerNavigation(params, sectors, goals)
        spatial = FingerNavigation3D(params, cones, np.c_[goals, np.zeros(3)])
        rho = rng.uniform(D_MIN + 1e-6, D_MAX - 1e-6, size=3)
        theta = centres + rng.uniform(-half, half, size=3) * (1.0 - 1e-6)
        q = np.c_[rho * np.cos(theta), rho * np.sin(theta)]
        q3 = np.c_[q, np.zeros(3)]
        try:
            expected = [planar.evaluate(i, q) for i in range(3)]
        except ConstraintViolation:  # fingertips closer than the spacing: not this test's case
            continue
        for i in range(3):
            value = spatial.evaluate(i, q3)
            assert value.phi == pytest.approx(expected[i].phi, rel=1e-9, abs=0.0), trial
            assert value.log_b == pytest.approx(expected[i].log_b, rel=1e-9), trial
            assert_gradient_matches(value.gradient[:2], expected[i].gradient, 1e-9, 0.0)
            assert abs(value.gradient[2]) <= 1e-12 * np.abs(value.gradient).max()
            values, gradients = spatial.constraints(i, q3[i])
            values2, gradients2 = planar.constraints(i, q[i])
            assert values == pytest.approx(values2, rel=1e-9)
            for row in range(3):
                assert_gradient_matches(gradients[row, :2], gradients2[row], 1e-9, 0.0)
                assert gradients[row, 2] == 0.0
            m3, m2 = spatial.margins(i, q3[i]), planar.margins(i, q[i])
            assert (m3.d_max, m3.d_min, m3.angle) == pytest.approx((m2.d_max, m2.d_min, m2.angle))


@pytest.mark.parametrize("k", KS)
def test_phi_is_zero_at_the_goal_and_tends_to_one_at_each_boundary(k: float) -> None:
    half = math.radians(30.0)
    n = np.array([0.0, 0.6, 0.8])
    u, _ = frame(n)
    nav = FingerNavigation3D(FingerParams(k=k), [ConeSector(n, half, 1.0, 3.0)], [2.0 * n])
    at_goal = nav.evaluate(0, [2.0 * n])
    assert at_goal.phi == 0.0 and np.array_equal(at_goal.gradient, np.zeros(3))
    boundaries = {  # each boundary point lies at distance 1 from the goal: 1 - phi ~ G / k
        "d_min": lambda d: (1.0 + d) * n,
        "d_max": lambda d: (3.0 - d) * n,
        "angle": lambda d: math.sqrt(3.0) * (math.cos(half - d) * n + math.sin(half - d) * u),
    }
    for name, point in boundaries.items():
        phis = [nav.evaluate(0, [point(d)]).phi for d in 10.0 ** -np.arange(1.0, 13.0)]
        assert np.all(np.diff(phis) >= 0.0), f"{name}: {phis}"
        assert 1.0 - phis[8] < 1e-6 and phis[-1] <= 1.0, name


def test_cone_violation_names_finger_and_constraint() -> None:
    n = np.array([0.0, 0.0, 1.0])
    cone = ConeSector(n, math.radians(15.0), D_MIN, D_MAX)
    nav = FingerNavigation3D(FingerParams(), [cone], [0.015 * n], names=["ring"])
    x = cone_point(n, 0.015, math.radians(20.0), 0.3)
    with pytest.raises(ConstraintViolation) as info:
        nav.evaluate(0, [x])
    assert info.value.factor == "finger ring: angle"
    assert str(info.value) == (
        "finger ring: angle is violated: its value is -0.053308, expected > 0 (cone angle = "
        "20 deg from the nominal direction, expected < half_angle = 15 deg)"
    )
    with pytest.raises(ConstraintViolation, match="finger ring: d_min"):
        nav.control(0, [[0.0, 0.0, 0.0]])
    with pytest.raises(ConstraintViolation, match="finger ring: d_max"):
        nav.control(0, [0.03 * n])
    assert nav.margins(0, x).angle == pytest.approx(math.radians(-5.0))


def test_cone_direction_is_normalised_and_validated() -> None:
    cone = ConeSector([0.0, 3.0, 4.0], 0.3, D_MIN, D_MAX)
    assert cone.direction == pytest.approx([0.0, 0.6, 0.8])
    for bad in ([0.0, 0.0, 0.0], [1.0, 0.0], [float("nan"), 0.0, 1.0]):
        with pytest.raises(InvalidParameter, match="cone direction"):
            ConeSector(bad, 0.3, D_MIN, D_MAX)
    with pytest.raises(InvalidParameter, match="'abs'"):
        FingerNavigation3D(FingerParams(angle="signed"), [cone], [[0.0, 0.0, 0.015]])
    nav = FingerNavigation3D(FingerParams(), [cone], [[0.0, 0.0, 0.015]])
    with pytest.raises(InvalidParameter, match=r"\(1, 3\)"):
        nav.evaluate(0, [[0.0, 0.015]])
    assert nav.control(0, [[0.0, 0.009, 0.012]]).shape == (3,)
    assert nav.controls([[0.0, 0.009, 0.012]]).shape == (1, 3)
