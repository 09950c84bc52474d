"""Law (7) of EQUATIONS.md §A: navigation functions of N unicycles and their control."""

from __future__ import annotations

import dataclasses
import math
import sys
import warnings
from decimal import ROUND_HALF_EVEN, Decimal, localcontext
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import assert_gradient_matches, central_difference  # noqa: E402

from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter  # noqa: E402
from dualnav.navigation.core import navigation_function  # noqa: E402
from dualnav.navigation.formation import Formation  # noqa: E402
from dualnav.navigation.nonholonomic import (  # noqa: E402
    NonholonomicControl,
    NonholonomicNavigation,
    NonholonomicParams,
)
from dualnav.navigation.obstacles import CircleObstacle  # noqa: E402

# The gradient tests use k = 4 with four factors on purpose (a weak k exercises the
# formula far from the k = 80 regime); the law warns about it, tested at the end.
pytestmark = pytest.mark.filterwarnings("ignore::dualnav.errors.DualnavWarning")

R = 0.1  # §A.9: the enclosed object's radius, leader goal (r, 0, -pi)
GOAL = (R, 0.0, -math.pi)
START = np.array([[0.8, 0.8, -math.pi / 2], [-0.8, 0.8, -math.pi / 2]])
OBSTACLES = (
    CircleObstacle(np.array([-0.55, 0.2]), 0.06),
    CircleObstacle(np.array([0.35, -0.3]), 0.12),
)
NAMES = ("leader", "follower")


def make_nav(k=80.0, kc=0.1, diff=True, obstacles=OBSTACLES, **kw):
    params = NonholonomicParams(k=k, Kc=kc, diff_c_through_q=diff, **kw)
    return NonholonomicNavigation(
        params, [GOAL, None], [None, Formation.mirror_y_axis(0)], obstacles, names=NAMES
    )


def wrap(a):
    return math.remainder(a, 2 * math.pi)


def angle_errors(i, poses):
    """Wrapped angle differences that gamma_i depends on (kinks at +-pi)."""
    (x1, y1, t1), (x2, y2, t2) = poses
    mirror = wrap(t1 + t2 + math.pi)  # <theta_d2 - theta_2>, up to sign
    return [wrap(t1 + math.pi), mirror] if i == 0 else [mirror]


def random_state(rng, nav, i, near_fraction=0.35):
    """A free-space state; a share of them 1e-6..1e-2 from an obstacle boundary for agent i."""
    while True:
        poses = np.column_stack([rng.uniform(-1.0, 1.0, (2, 2)), rng.uniform(-np.pi, np.pi, 2)])
        if rng.random() < near_fraction:
            obs = OBSTACLES[rng.integers(len(OBSTACLES))]
            alpha, delta = rng.uniform(-np.pi, np.pi), 10.0 ** rng.uniform(-6, -2)
            poses[i, :2] = obs.center + (obs.radius + delta) * np.array(
                [np.cos(alpha), np.sin(alpha)]
            )
        if min(v for _, v in nav.factors(0, poses) + nav.factors(1, poses)) <= 0.0:
            continue
        if min(math.pi - abs(e) for e in angle_errors(i, poses)) < 0.05:
            continue  # the wrapped angle has a kink there; no derivative to compare
        return poses


def length_scales(nav, i, poses, k):
    """Distances over which phi_i changes: boundaries, the goal (rho/k), the dipole line."""
    p = nav.params
    gamma = nav.goal_term(i, poses)[0]
    q = poses[i, :2]
    bounds = [np.linalg.norm(q - o.center) - o.radius for o in OBSTACLES]
    bounds.append(np.linalg.norm(q - poses[1 - i, :2]))
    goal = nav.goal(i, poses)
    eta = abs((q - goal[:2]) @ [math.cos(goal[2]), math.sin(goal[2])])
    ell_q = min([1.0, math.sqrt(gamma) / k, max(eta, math.sqrt(p.eps_nh / p.h))] + bounds)
    kinks = [math.pi - abs(e) for e in angle_errors(i, poses)]
    ell_t = min([1.0, math.sqrt(gamma / p.lam) / k] + kinks)
    return np.array([ell_q, ell_q, ell_t])


def fd_gradient(nav, i, poses, scales):
    """Richardson-extrapolated central differences of phi_i in own (x, y, theta)."""

    def phi_of(z):
        moved = poses.copy()
        moved[i] = poses[i] + z * scales
        return nav.evaluate(i, moved).phi

    coarse = central_difference(phi_of, np.zeros(3), step=2e-3)
    fine = central_difference(phi_of, np.zeros(3), step=1e-3)
    return (4.0 * fine - coarse) / 3.0 / scales


# -- gradients ---------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [4.0, 80.0, 90.0])
@pytest.mark.parametrize("i", [0, 1], ids=["leader", "follower"])
def test_gradient_matches_central_differences_at_200_free_states(k, i):
    rng = np.random.default_rng(int(k) * 10 + i)
    nav = make_nav(k=k)
    checked = near = 0
    while checked < 200:
        poses = random_state(rng, nav, i)
        value = nav.evaluate(i, poses)
        if 1.0 - value.phi < 1e-5:
            continue  # phi rounds towards 1: float differences are noise (Decimal test below)
        numeric = fd_gradient(nav, i, poses, length_scales(nav, i, poses, k))
        assert_gradient_matches(
            value.gradient,
            numeric,
            rtol=1e-6,
            atol=0.0,
            context=f"k={k} agent {i} poses={poses.tolist()}",
        )
        checked += 1
        near += min(o.clearance(poses[i, :2]) for o in OBSTACLES) < 1e-2
    assert near >= 20  # the sample did cover the neighbourhood of the obstacles


# A reference written from the direct formula phi = gamma / (gamma^k + H G)^(1/k) of §A.6,
# evaluated in 160-digit decimal arithmetic, where gamma^80 neither under- nor overflows.
PI_D = Decimal(
    "3.1415926535897932384626433832795028841971693993751058209749445923078164062862"
    "089986280348253421170679821480865132823066470938446095505822317253594081284811"
)


def dec_wrap(a):
    turns = (a / (2 * PI_D)).to_integral_value(rounding=ROUND_HALF_EVEN)
    return a - 2 * PI_D * turns


def reference_phi(i, own, poses, k, p):
    """phi_i in Decimal at own pose ``own`` (Decimals); the other agent fixed at poses."""
    lam, kc = Decimal(p.lam), Decimal(p.Kc)
    x, y, t = own
    xo, yo, to = (Decimal(v) for v in poses[1 - i])
    if i == 0:
        xd, yd, td = (Decimal(v) for v in GOAL)
        theta_d = GOAL[2]
    else:  # mirror of the leader (§A.9), goal angle formed in float as the agent receives it
        theta_d = wrap(-poses[0][2] - math.pi)
        xd, yd, td = -xo, yo, Decimal(theta_d)
    ex, ey, et = x - xd, y - yd, dec_wrap(t - td)
    gamma = ex * ex + ey * ey + lam * et * et
    if i == 0:  # the follower's formation term, through p_d2(p_1) = [-x1, y1, -theta1 - pi]
        ax, ay = -x - xo, y - yo
        at = dec_wrap(dec_wrap(-t + Decimal(-math.pi)) - to)
        gamma += kc * (ax * ax + ay * ay + lam * at * at)
    eta = ex * Decimal(math.cos(theta_d)) + ey * Decimal(math.sin(theta_d))
    b = Decimal(p.eps_nh) + Decimal(p.h) * eta * eta
    b *= (x - xo) ** 2 + (y - yo) ** 2
    for o in OBSTACLES:
        cx, cy = (Decimal(v) for v in o.center)
        b *= (x - cx) ** 2 + (y - cy) ** 2 - Decimal(o.radius) ** 2
    if gamma == 0:
        return Decimal(0)
    return gamma / ((gamma ** int(k) + b).ln() / Decimal(k)).exp()


def reference_gradient(i, poses, k, p):
    with localcontext() as ctx:
        ctx.prec = 160
        step = Decimal(10) ** -60
        own = [Decimal(v) for v in poses[i]]
        grad = []
        for c in range(3):
            plus, minus = list(own), list(own)
            plus[c] += step
            minus[c] -= step
            diff = reference_phi(i, plus, poses, k, p) - reference_phi(i, minus, poses, k, p)
            grad.append(float(diff / (2 * step)))
        return np.array(grad)


def hard_states(rng, nav, i):
    """States where float differences fail: 1e-9 from a boundary, near the goal, phi ~ 1."""
    states = []
    for delta in (1e-9, 1e-7, 1e-5):
        for obs in OBSTACLES:
            poses = random_state(rng, nav, i, near_fraction=0.0)
            alpha = rng.uniform(-np.pi, np.pi)
            poses[i, :2] = obs.center + (obs.radius + delta) * np.array(
                [np.cos(alpha), np.sin(alpha)]
            )
            states.append(poses)
    for offset in (1e-12, 1e-6, 1e-3):
        poses = START.copy()
        poses[1] = [-poses[0, 0], poses[0, 1], wrap(-poses[0, 2] - math.pi)]
        if i == 0:
            poses[0] = [GOAL[0] + offset, GOAL[1] - offset, GOAL[2]]
            poses[1] = [-poses[0, 0] - offset, poses[0, 1], wrap(-poses[0, 2] - math.pi)]
        else:
            poses[1] += [offset, offset, offset]
        states.append(poses)
    for scale in (1.2, 1.6, 2.5):  # gamma > 1: 1 - phi down to 1e-30 at k = 80
        poses = random_state(rng, nav, i, near_fraction=0.0)
        poses[i, :2] *= scale
        states.append(poses)
    return states


@pytest.mark.parametrize("k", [4.0, 80.0, 90.0])
@pytest.mark.parametrize("i", [0, 1], ids=["leader", "follower"])
def test_gradient_matches_160_digit_reference_where_floats_cannot_difference(k, i):
    rng = np.random.default_rng(7 + int(k) + i)
    nav = make_nav(k=k)
    for poses in hard_states(rng, nav, i):
        value = nav.evaluate(i, poses)
        reference = reference_gradient(i, poses, k, nav.params)
        # 1e-9 from a boundary the float beta = |q-c|^2 - r^2 itself carries ~1e-8 (r^2/beta ulps)
        assert_gradient_matches(
            value.gradient,
            reference,
            rtol=5e-8,
            atol=0.0,
            context=f"k={k} agent {i} poses={poses.tolist()}",
        )


def test_compiled_law_equals_the_core_evaluation_on_its_factors():
    # an independent evaluation: core's §0 formula on the factors and the goal term the
    # law reports, with the factor gradients written out (§A.4, §A.5)
    rng = np.random.default_rng(3)
    nav = make_nav()
    for _ in range(100):
        for i in (0, 1):
            poses = random_state(rng, nav, i)
            gamma, grad_gamma = nav.goal_term(i, poses)
            names, values = zip(*nav.factors(i, poses), strict=True)
            q, goal = poses[i, :2], nav.goal(i, poses)
            normal = np.array([math.cos(goal[2]), math.sin(goal[2])])
            eta = (q - goal[:2]) @ normal
            gradients = [2.0 * nav.params.h * eta * normal, 2.0 * (q - poses[1 - i, :2])]
            gradients += [2.0 * (q - o.center) for o in OBSTACLES]
            reference = navigation_function(
                gamma, grad_gamma, values, [np.append(g, 0.0) for g in gradients], 80.0, names
            )
            value, control = nav.evaluate(i, poses), nav.control(i, poses)
            assert value.phi == control.phi and value.log_b == reference.log_b
            np.testing.assert_array_equal(value.gradient, control.gradient)
            assert value.phi == pytest.approx(reference.phi, rel=1e-13, abs=1e-300)
            np.testing.assert_allclose(
                value.gradient,
                reference.gradient,
                rtol=1e-12,
                atol=1e-14 * np.max(np.abs(reference.gradient)),
            )


def test_control_is_a_plain_nonholonomic_control():
    # make_control skips the frozen dataclass's __init__: the same object as the constructor's
    nav = make_nav()
    control = nav.control(1, START)
    assert type(control) is NonholonomicControl
    fields = [f.name for f in dataclasses.fields(NonholonomicControl)]
    assert list(vars(control)) == fields
    rebuilt = NonholonomicControl(*(getattr(control, f) for f in fields))
    assert control == rebuilt and repr(control) == repr(rebuilt)
    with pytest.raises(dataclasses.FrozenInstanceError):
        control.u = 0.0
    assert control.gradient.shape == (3,) and control.gradient.dtype == np.float64


def test_controls_stacks_each_agents_control():
    nav = make_nav()
    poses = np.array([[0.5, 0.3, 0.2], [-0.4, 0.6, -1.0]])
    rows = [[nav.control(i, poses).u, nav.control(i, poses).omega] for i in (0, 1)]
    np.testing.assert_array_equal(nav.controls(poses), rows)


def test_commands_into_is_each_agents_control_phi_and_goal_and_names_the_failures():
    nav = make_nav()
    rng = np.random.default_rng(3)
    for _ in range(200):
        poses = rng.uniform([-1.0, -1.0, -4.0], [1.0, 1.0, 4.0], size=(2, 3))
        controls, phi, goals = np.full((2, 2), 7.0), np.full(2, 7.0), np.full((2, 3), 7.0)
        failed = nav.commands_into(poses, controls, phi, goals)
        for i in range(2):
            if i in failed:  # untouched, and control() raises the reason
                assert controls[i].tolist() == [7.0, 7.0] and phi[i] == 7.0
                with pytest.raises(ConstraintViolation):
                    nav.control(i, poses)
                continue
            c = nav.control(i, poses)
            assert controls[i].tolist() == [c.u, c.omega] and phi[i] == c.phi
            assert goals[i].tolist() == nav.goal(i, poses).tolist()
    # the leader inside obstacle 1: only it fails, the follower is evaluated
    poses = np.array([[0.35, -0.25, 0.0], [-0.5, 0.5, 0.0]])
    controls, phi, goals = np.zeros((2, 2)), np.ones(2), np.zeros((2, 3))
    assert nav.commands_into(poses, controls, phi, goals) == [0]
    assert controls[1].tolist() == [nav.control(1, poses).u, nav.control(1, poses).omega]
    with pytest.raises(InvalidParameter, match="pose of agent 'follower'"):
        nav.commands_into(np.array([[0.5, 0.3, 0.2], [np.nan, 0, 0]]), controls, phi, goals)
    with pytest.raises(InvalidParameter, match=r"phi: got ndarray \(3,\).*shape \(2,\)"):
        nav.commands_into(poses, controls, np.ones(3), goals)
    read_only = np.zeros((2, 3))
    read_only.flags.writeable = False
    with pytest.raises(InvalidParameter, match="goals: .*writeable"):
        nav.commands_into(poses, controls, phi, read_only)


# -- values ------------------------------------------------------------------------------------


def test_phi_is_zero_at_the_goal_of_each_agent():
    nav = make_nav()
    at_goal = np.array([GOAL, [-GOAL[0], GOAL[1], 0.0]])
    for i in (0, 1):
        value = nav.evaluate(i, at_goal)
        assert value.phi == 0.0
        np.testing.assert_array_equal(value.gradient, 0.0)


@pytest.mark.parametrize(("k", "x_leader"), [(4.0, 0.8), (80.0, 1.5)])
def test_phi_tends_to_one_as_an_obstacle_boundary_is_approached(k, x_leader):
    # for k = 80, 1 - phi ~ B / (k gamma^k): visible only where gamma^k is not tiny
    nav = make_nav(k=k)
    obs = OBSTACLES[0]
    previous = 0.0
    for delta in (1e-1, 1e-3, 1e-5, 1e-7, 1e-9):
        poses = np.array(
            [[x_leader, 0.5, 0.0], [obs.center[0], obs.center[1] + obs.radius + delta, 0.3]]
        )
        phi = nav.evaluate(1, poses).phi
        assert previous < phi < 1.0
        previous = phi
    assert previous > 1.0 - 1e-6


@pytest.mark.parametrize("k", [4.0, 80.0, 90.0])
def test_extreme_states_give_finite_values_and_controls(k):
    nav = make_nav(k=k)
    obs = OBSTACLES[1]
    states = [
        np.array([[1e6, -1e6, 3.0], [-2e6, 5e5, -3.0]]),  # very far away
        np.array([[1e100, 1e100, 1.0], [-1e100, 1e99, 0.0]]),
        np.array([[GOAL[0] + 1e-12, 1e-12, GOAL[2]], [-GOAL[0], 0.0, 1e-12]]),  # 1e-12 from goal
        np.array([[GOAL[0] + 1e-150, 0.0, GOAL[2]], [-GOAL[0], 1e-150, 0.0]]),
        np.array(
            [
                [obs.center[0] + obs.radius + 1e-9, obs.center[1], 0.0],  # 1e-9 from boundary
                [-0.5, 0.5, 0.0],
            ]
        ),
        np.array([[0.3, 0.4, 1.0], [0.3 + 1e-9, 0.4, -1.0]]),  # 1e-9 from the other
    ]
    for poses in states:
        for i in (0, 1):
            value, control = nav.evaluate(i, poses), nav.control(i, poses)
            assert 0.0 <= control.phi <= 1.0
            # core's phi = N c may exceed 1 by |ln N| ulps where N^k >> B (reported)
            assert 0.0 <= value.phi <= 1.0 + 1e-12
            numbers = [control.u, control.omega, control.S, control.Delta, control.theta_nh]
            assert np.all(np.isfinite(value.gradient)) and np.all(np.isfinite(numbers))
        assert np.all(np.isfinite(nav.controls(poses)))


def test_goal_term_overflow_is_reported_not_returned_as_nan():
    nav = make_nav()
    with pytest.raises(InvalidParameter, match="agent 'leader': goal term gamma = inf"):
        nav.evaluate(0, np.array([[1e200, 0.0, 0.0], [0.0, 1.0, 0.0]]))


def test_phi_vanishes_like_d_to_2_minus_1_over_k_when_the_goal_is_on_a_boundary():
    # §A.8 last row: object of radius r at the origin in G, leader goal (r, 0) on its boundary
    k = 80.0
    nav = make_nav(k=k, obstacles=(CircleObstacle(np.zeros(2), R),))
    ratios = []
    for d in (1e-5, 1e-6, 1e-7):
        poses = np.array([[R + d, 0.0, GOAL[2]], [-R - d, 0.0, 0.0]])
        ratios.append(nav.evaluate(0, poses).phi / d ** (2.0 - 1.0 / k))
    assert max(ratios) / min(ratios) < 1.01
    with pytest.raises(ConstraintViolation, match=r"obstacle 0 .* for agent 'leader'"):
        nav.evaluate(0, np.array([GOAL, [-R, 0.0, 0.0]]))


# -- collisions --------------------------------------------------------------------------------


def test_inside_an_obstacle_raises_naming_the_obstacle_and_agent():
    nav = make_nav()
    poses = np.array([[0.35, -0.25, 0.0], [-0.5, 0.5, 0.0]])
    expected = "obstacle 1 (center (0.35, -0.3), radius 0.12) for agent 'leader' is violated"
    for call in (
        lambda: nav.evaluate(0, poses),
        lambda: nav.control(0, poses),
        lambda: nav.controls(poses),
    ):
        with pytest.raises(ConstraintViolation) as info:
            call()
        assert str(info.value).startswith(expected)
        assert info.value.factor.startswith("obstacle 1") and info.value.value < 0.0
    assert nav.factors(0, poses)[3][1] == pytest.approx(0.05**2 - 0.12**2)  # no raise


def test_coincident_agents_raise_naming_the_pair():
    nav = make_nav()
    poses = np.array([[0.2, 0.5, 0.0], [0.2, 0.5, 1.0]])
    with pytest.raises(ConstraintViolation, match="agent pair 'follower'-'leader' is violated"):
        nav.evaluate(1, poses)


def test_factors_are_the_pseudo_obstacle_then_agents_then_obstacles():
    nav = make_nav()
    poses = np.array([[0.5, 0.4, 0.0], [-0.2, 0.1, 0.0]])
    factors = nav.factors(0, poses)
    assert [n for n, _ in factors] == [
        "pseudo-obstacle H of agent 'leader'",
        "agent pair 'leader'-'follower'",
        "obstacle 0 (center (-0.55, 0.2), radius 0.06) for agent 'leader'",
        "obstacle 1 (center (0.35, -0.3), radius 0.12) for agent 'leader'",
    ]
    eta = (0.5 - R) * math.cos(GOAL[2]) + 0.4 * math.sin(GOAL[2])
    expected = [
        1e-5 + eta**2,
        0.7**2 + 0.3**2,
        1.05**2 + 0.2**2 - 0.06**2,
        0.15**2 + 0.7**2 - 0.12**2,
    ]
    np.testing.assert_allclose([v for _, v in factors], expected, rtol=1e-14)


# -- formation ---------------------------------------------------------------------------------


def test_follower_goal_is_the_leader_mirrored_in_the_y_axis():
    nav = make_nav()
    poses = np.array([[0.3, -0.2, 2.5], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(nav.goal(1, poses), [-0.3, -0.2, wrap(-2.5 - math.pi)])
    np.testing.assert_array_equal(nav.goal(0, poses), GOAL)


def test_frozen_formation_flips_the_sign_of_the_kc_x_and_theta_parts():
    rng = np.random.default_rng(11)
    diff, frozen = make_nav(kc=0.5, diff=True), make_nav(kc=0.5, diff=False)
    lam = diff.params.lam
    for _ in range(50):
        poses = random_state(rng, diff, 0)
        (x1, y1, t1) = poses[0]
        static = np.array([2 * (x1 - R), 2 * y1, 2 * lam * wrap(t1 + math.pi)])
        g_diff = diff.goal_term(0, poses)[1] - static
        g_frozen = frozen.goal_term(0, poses)[1] - static
        np.testing.assert_allclose(g_frozen * [-1, 1, -1], g_diff, rtol=1e-9, atol=1e-12)
        x2, y2, t2 = poses[1]  # §A.3 written out
        np.testing.assert_allclose(
            g_diff,
            2 * 0.5 * np.array([x1 + x2, y1 - y2, lam * wrap(t1 + t2 + math.pi)]),
            rtol=1e-9,
            atol=1e-12,
        )
        np.testing.assert_array_equal(diff.goal_term(1, poses)[1], frozen.goal_term(1, poses)[1])


def test_differentiated_goal_gradient_is_the_derivative_of_gamma():
    rng = np.random.default_rng(5)
    nav = make_nav(kc=0.5)
    for _ in range(50):
        poses = random_state(rng, nav, 0)

        def gamma_of(p, poses=poses):
            moved = poses.copy()
            moved[0] = p
            return nav.goal_term(0, moved)[0]

        numeric = central_difference(gamma_of, poses[0], step=1e-6)
        assert_gradient_matches(nav.goal_term(0, poses)[1], numeric, rtol=1e-7)


def test_general_formation_gradient_is_differentiated_through_the_matrix():
    # §A.3 general formation: grad_l = 2 Kc M^T Lambda <p_df(p_l) - p_f>, M not diagonal
    matrix = np.array([[0.6, -0.8, 0.1], [0.8, 0.6, -0.2], [0.3, 0.0, 1.0]])
    formation = Formation(0, matrix, np.array([-0.3, 0.2, 0.5]))
    nav = NonholonomicNavigation(
        NonholonomicParams(k=4.0, Kc=0.7), [GOAL, None], [None, formation], OBSTACLES
    )
    rng = np.random.default_rng(29)
    for _ in range(30):
        poses = random_state(rng, nav, 0, near_fraction=0.0)
        d = nav.goal(1, poses) - poses[1]
        d[2] = wrap(d[2])
        if abs(d[2]) > 3.0 or abs(wrap(poses[0, 2] - GOAL[2])) > 3.0:
            continue
        e = np.array([*(poses[0, :2] - GOAL[:2]), wrap(poses[0, 2] - GOAL[2])])
        lam_diag = np.array([1.0, 1.0, 0.01])
        expected = 2 * lam_diag * e + 2 * 0.7 * matrix.T @ (lam_diag * d)
        np.testing.assert_allclose(nav.goal_term(0, poses)[1], expected, rtol=1e-12)

        def gamma_of(p, poses=poses):
            moved = poses.copy()
            moved[0] = p
            return nav.goal_term(0, moved)[0]

        numeric = central_difference(gamma_of, poses[0], step=1e-6)
        assert_gradient_matches(expected, numeric, rtol=1e-7)


def test_an_agent_leading_two_followers_carries_both_formation_terms():
    params = NonholonomicParams(Kc=0.3)
    shift = Formation(0, np.eye(3), np.array([0.0, -0.4, 0.0]))
    nav = NonholonomicNavigation(
        params, [GOAL, None, None], [None, Formation.mirror_y_axis(0), shift]
    )
    poses = np.array([[0.4, 0.5, -2.0], [-0.3, 0.6, 0.5], [0.5, 0.0, -1.5]])
    d1 = nav.goal(1, poses) - poses[1]
    d2 = nav.goal(2, poses) - poses[2]
    e = poses[0] - GOAL
    lam = params.lam
    expected = (
        e[0] ** 2
        + e[1] ** 2
        + lam * wrap(e[2]) ** 2
        + 0.3 * (d1[0] ** 2 + d1[1] ** 2 + lam * wrap(d1[2]) ** 2)
        + 0.3 * (d2[0] ** 2 + d2[1] ** 2 + lam * wrap(d2[2]) ** 2)
    )
    assert nav.goal_term(0, poses)[0] == pytest.approx(expected, rel=1e-14)


# -- law (7) and its singular points (§A.7, §A.8) -------------------------------------------------


def single_agent(goal=(0.0, 0.0, 0.0), obstacles=()):
    return NonholonomicNavigation(NonholonomicParams(), [goal], [None], obstacles, names=["solo"])


def test_follower_starting_on_its_moving_goal_rests():
    # §A.9: p_2(0) = p_d2(0) exactly, so gamma_2 = 0, phi = 0, grad = 0
    control = make_nav().control(1, START)
    assert control.phi == 0.0 and np.all(control.gradient == 0.0)
    assert control.theta_nh == START[1, 2]  # grad_q phi = 0: theta_nh := theta
    assert (control.u, control.omega, control.Delta, control.branch) == (0.0, 0.0, 0.0, "descend")


def test_zero_position_gradient_keeps_the_heading_and_turns_down_phi_theta():
    nav = single_agent()
    control = nav.control(0, np.array([[0.0, 0.0, 0.7]]))  # at q_d, heading off by 0.7 rad
    assert control.gradient[0] == 0.0 and control.gradient[1] == 0.0
    assert control.gradient[2] > 0.0
    assert control.theta_nh == 0.7 and control.u == 0.0 and control.Delta == 0.0
    assert control.branch == "descend"
    assert control.omega == -nav.params.Komega * control.gradient[2]


def test_zero_S_takes_sgn_plus_one_so_u_is_minus_Z():
    nav = single_agent()
    p = nav.params
    control = nav.control(0, np.array([[0.0, 1.0, 0.0]]))  # heading perpendicular to grad phi
    assert control.S == 0.0 and control.gradient[0] == 0.0 and control.gradient[1] > 0.0
    z_val = p.Ku * control.gradient[1] ** 2 + p.Kz * 1.0
    assert control.u == pytest.approx(-z_val, rel=1e-15) and control.u < 0.0


def test_zero_eta_takes_s_plus_one_and_crossing_the_line_flips_theta_nh():
    nav = single_agent(obstacles=(CircleObstacle(np.array([0.5, 0.5]), 0.1),))
    on_line = nav.control(0, np.array([[0.0, 1.0, 0.3]]))  # eta = (q - q_d) . [1, 0] = 0
    gx, gy = on_line.gradient[:2]
    assert gx != 0.0 and on_line.theta_nh == math.atan2(gy, gx)
    behind = nav.control(0, np.array([[-1e-3, 1.0, 0.3]]))  # eta < 0: s = -1
    gx, gy = behind.gradient[:2]
    assert behind.theta_nh == math.atan2(-gy, -gx)
    gx, gy = on_line.gradient[:2]  # s = -1 would have pointed the other way
    assert abs(wrap(on_line.theta_nh - math.atan2(-gy, -gx))) == pytest.approx(math.pi)


@pytest.mark.parametrize("diff", [True, False], ids=["differentiated", "frozen"])
def test_switch_takes_the_branch_whose_own_phi_rate_is_negative(diff):
    rng = np.random.default_rng(17)
    nav = make_nav(diff=diff)
    p = nav.params
    tracked = 0
    for _ in range(150):
        for i in (0, 1):
            poses = random_state(rng, nav, i, near_fraction=0.1)
            c = nav.control(i, poses)
            theta = poses[i, 2]
            z_val = p.Ku * (c.gradient[0] ** 2 + c.gradient[1] ** 2) + p.Kz * float(
                np.sum((poses[i, :2] - nav.goal(i, poses)[:2]) ** 2)
            )
            omega_track = p.Komega * wrap(c.theta_nh - theta)
            own_rate = c.S * c.u + c.gradient[2] * c.omega
            assert c.S == pytest.approx(c.gradient[:2] @ [math.cos(theta), math.sin(theta)])
            assert c.u == pytest.approx(-z_val if c.S >= 0 else z_val, rel=1e-12)  # (7a)
            assert c.Delta == pytest.approx(
                c.S * c.u + c.gradient[2] * omega_track, rel=1e-12, abs=1e-300
            )
            assert c.branch == ("track" if c.Delta < 0 else "descend")
            if c.branch == "track":
                tracked += 1
                assert c.omega == omega_track and own_rate < 0.0
            else:
                assert c.omega == -p.Komega * c.gradient[2]
                assert own_rate <= 0.0 and own_rate <= c.Delta + 1e-12 * abs(c.Delta)
    assert 0 < tracked < 300  # both branches were exercised


def test_own_phi_rate_matches_a_difference_along_the_unicycle_motion():
    rng = np.random.default_rng(23)
    nav = make_nav(k=4.0)
    for _ in range(60):
        i = int(rng.integers(2))
        poses = random_state(rng, nav, i, near_fraction=0.0)
        c = nav.control(i, poses)
        theta = poses[i, 2]
        velocity = np.array([c.u * math.cos(theta), c.u * math.sin(theta), c.omega])
        tau = 1e-5 / max(1.0, float(np.max(np.abs(velocity))))

        def phi_along(s, poses=poses, i=i, velocity=velocity):
            moved = poses.copy()
            moved[i] += s[0] * velocity
            return nav.evaluate(i, moved).phi

        coarse, fine = (
            central_difference(phi_along, np.zeros(1), step=h)[0] for h in (2 * tau, tau)
        )
        rate = (4 * fine - coarse) / 3
        predicted = c.S * c.u + c.gradient[2] * c.omega
        assert rate == pytest.approx(predicted, rel=1e-5, abs=1e-9) and predicted <= 0.0


def simulate(nav, poses, duration, max_step=1e-3, max_disp=1e-3, max_rot=1e-2):
    """Explicit Euler, each step limited by displacement and rotation (§V-A)."""
    table = [list(map(float, row)) for row in poses]
    t = 0.0
    while t < duration:
        controls = nav.controls(table)
        speed = float(np.max(np.abs(controls[:, 0])))
        rate = float(np.max(np.abs(controls[:, 1])))
        dt = min(
            duration - t,
            max_step,
            max_disp / speed if speed > 0 else max_step,
            max_rot / rate if rate > 0 else max_step,
        )
        for row, (u, omega) in zip(table, controls.tolist(), strict=True):
            theta = row[2]
            row[0] += dt * u * math.cos(theta)
            row[1] += dt * u * math.sin(theta)
            row[2] = wrap(theta + dt * omega)
        t += dt
    return np.array(table)


@pytest.mark.parametrize(
    "obstacles", [(), (CircleObstacle(np.zeros(2), R),)], ids=["A1 no obstacle", "A2 object in G"]
)
def test_seed_scenario_converges_to_1cm_and_0_05rad_by_T60(obstacles):
    # §A.9 with Kc = 0.1, eps_nh = 1e-5 (§E); §V-A reports e1 = 2.6 mm (A1), 2.8 mm (A2)
    nav = make_nav(kc=0.1, obstacles=obstacles)
    final = simulate(nav, START, 60.0)
    assert np.linalg.norm(final[0, :2] - [R, 0.0]) < 0.01
    assert np.linalg.norm(final[1, :2] - [-R, 0.0]) < 0.01
    assert abs(wrap(final[0, 2] - GOAL[2])) < 0.05
    assert abs(wrap(final[1, 2])) < 0.05


# -- validation --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": 1.0}, "NonholonomicParams.k = 1.0: expected a finite number > 1"),
        ({"h": 0.0}, "NonholonomicParams.h = 0.0: expected a finite number > 0"),
        ({"lam": float("nan")}, "NonholonomicParams.lam = nan: expected a finite number > 0"),
        ({"eps_nh": -1e-5}, "NonholonomicParams.eps_nh = -1e-05: expected a finite number > 0"),
        ({"Ku": -1}, "NonholonomicParams.Ku = -1: expected a finite number >= 0"),
        (
            {"Komega": float("inf")},
            "NonholonomicParams.Komega = inf: expected a finite number >= 0",
        ),
        ({"Kc": "0.1"}, "NonholonomicParams.Kc = '0.1': expected a finite number >= 0"),
        (
            {"diff_c_through_q": 1},
            "NonholonomicParams.diff_c_through_q = 1: expected True or False",
        ),
    ],
)
def test_bad_parameters_are_named_with_value_and_expectation(kwargs, message):
    with pytest.raises(InvalidParameter) as info:
        NonholonomicParams(**kwargs)
    assert str(info.value) == message


def test_params_read_the_scenario_spelling_lambda():
    params = NonholonomicParams.from_mapping({"k": 90, "lambda": 0.02, "Kc": 0.5})
    assert (params.k, params.lam, params.Kc, params.Kz) == (90.0, 0.02, 0.5, 50.0)
    with pytest.raises(InvalidParameter, match="parameter 'kappa' = 3: unknown; expected one of"):
        NonholonomicParams.from_mapping({"kappa": 3})


@pytest.mark.parametrize(
    ("goals", "formations", "message"),
    [
        (
            [GOAL, GOAL],
            [None, Formation.mirror_y_axis(0)],
            r"agent 'follower': got both goal = \[0.1, 0.0, -3.14\d*\] and a formation: expected "
            "exactly one of a static goal",
        ),
        ([GOAL, None], [None, None], "agent 'follower': got neither a goal nor a formation"),
        (
            [GOAL, None],
            [None, Formation.mirror_y_axis(1)],
            r"agent 'follower': formation leader = 1: expected the index of another agent "
            r"\(0..1, not 1\)",
        ),
        (
            [GOAL, None],
            [None, Formation.mirror_y_axis(2)],
            "agent 'follower': formation leader = 2",
        ),
        (
            [None, None],
            [Formation.mirror_y_axis(1), Formation.mirror_y_axis(0)],
            "formations form a cycle 'leader' -> 'follower' -> 'leader'",
        ),
        (
            [[0.1, 0.0], None],
            [None, Formation.mirror_y_axis(0)],
            r"agent 'leader': goal = \[0.1, 0.0\]: expected 3 finite numbers",
        ),
    ],
)
def test_malformed_agents_are_named(goals, formations, message):
    with pytest.raises(InvalidParameter, match=message):
        NonholonomicNavigation(NonholonomicParams(), goals, formations, names=NAMES)


def test_malformed_formations_and_poses_are_rejected():
    matrix_message = r"formation matrix = \[\[1.0, 0.0\], \[0.0, 1.0\]\] \(shape \(2, 2\)\)"
    with pytest.raises(InvalidParameter, match=matrix_message):
        Formation(0, np.eye(2), np.zeros(3))
    with pytest.raises(InvalidParameter, match="formation leader = -1"):
        Formation(-1, np.eye(3), np.zeros(3))
    nav = make_nav()
    with pytest.raises(InvalidParameter, match=r"poses have shape \(3,\): expected \(2, 3\)"):
        nav.controls(np.zeros(3))
    with pytest.raises(InvalidParameter, match="pose of agent 'follower' = .*nan"):
        nav.control(0, np.array([[0.5, 0.5, 0.0], [np.nan, 0.0, 0.0]]))
    with pytest.raises(InvalidParameter, match="agent index = 2: expected an int in 0..1"):
        nav.evaluate(2, START)


@pytest.mark.parametrize(
    ("k", "obstacles", "warns"),
    [(2.0, (), True), (2.5, (), False), (4.0, OBSTACLES, True), (80.0, OBSTACLES, False)],
)
def test_a_k_not_above_the_number_of_factors_warns(k, obstacles, warns):
    # two agents: M = 1 pseudo-obstacle + 1 other agent + the obstacles (§A.6, §IV)
    params = NonholonomicParams(k=k)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        NonholonomicNavigation(params, [GOAL, None], [None, Formation.mirror_y_axis(0)], obstacles)
    messages = [str(w.message) for w in caught if issubclass(w.category, DualnavWarning)]
    assert bool(messages) == warns, messages
    if warns:
        assert f"M = {2 + len(obstacles)}" in messages[0] and "k > M" in messages[0]
