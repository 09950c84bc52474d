"""The built-in paper scenarios reproduce the spec's tables (EQUATIONS.md §V, SCENARIOS.md §1)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from dualnav.control.builtin import builtin_names, builtin_text
from dualnav.control.planar_run import run_planar
from dualnav.control.planar_scenario import load_planar_scenario

PAPER = [
    "s0-fig1",
    "s0-fig2",
    "s0-fingers-dmin",
    "s0-fingers-dmax",
    "s0-fingers-angle",
    "s1-pass",
    "s1-cross",
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each built-in scenario run once through the same path as `dualnav simulate`."""
    cache = {}

    def get(name):
        if name not in cache:
            out = tmp_path_factory.mktemp(name)
            metrics, _ = run_planar(
                f"built-in {name}", builtin_text("planar", name), out, plot=(name == "s0-fig1")
            )
            cache[name] = (metrics, out)
        return cache[name]

    return get


def test_every_paper_scenario_is_built_in():
    assert set(PAPER) <= set(builtin_names("planar"))


@pytest.mark.parametrize("name", ["s0-fig1", "s0-fig2"])
def test_dual_arm_scenarios_converge_without_collision(runs, name):
    metrics, _ = runs(name)
    assert metrics["status"] == "completed"
    assert not metrics["collision"]
    for agent in metrics["agents"].values():
        assert agent["final_position_error"] < 0.01
        assert abs(agent["final_heading_error"]) < 0.05


def test_fig2_keeps_clear_of_both_obstacles(runs):
    metrics, _ = runs("s0-fig2")
    for agent in metrics["agents"].values():
        assert agent["min_obstacle_clearance"] > 0


def test_fingers_dmin_reaches_goals_with_positive_margins(runs):
    metrics, _ = runs("s0-fingers-dmin")
    assert not metrics["constraint_violation"]
    for agent in metrics["agents"].values():
        assert agent["final_position_error"] < 1e-4
        assert min(agent["min_margin"].values()) > 0


@pytest.mark.parametrize("name, key", [("s0-fingers-dmax", "d_max"), ("s0-fingers-angle", "angle")])
def test_infeasible_finger_goals_stop_strictly_inside(runs, name, key):
    metrics, out = runs(name)
    assert not metrics["constraint_violation"]
    for agent in metrics["agents"].values():
        assert min(agent["min_margin"].values()) > 0
        assert agent["final_position_error"] > 1e-3  # the goal is outside: not reached


def test_fingers_dmax_stops_near_the_spec_radius(runs):
    """§V-B B2 (k = 2): the fingers stop at rho ~ 0.01876 inside d_max = 0.02."""
    _, out = runs("s0-fingers-dmax")
    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    last = rows[-1]
    for name in ("f1", "f2", "f3"):
        rho = math.hypot(float(last[f"{name}.x"]), float(last[f"{name}.y"]))
        assert 0.0185 < rho < 0.0195


def test_fingers_angle_stops_near_the_spec_angle(runs):
    """§V-B B3 (k = 2): the fingers stop about 12 deg past the centre (half angle 15 deg)."""
    _, out = runs("s0-fingers-angle")
    last = list(csv.DictReader(open(out / "trajectory.csv")))[-1]
    for name, centre in (("f1", 40.0), ("f2", 0.0), ("f3", -40.0)):
        bearing = math.degrees(math.atan2(float(last[f"{name}.y"]), float(last[f"{name}.x"])))
        assert 11.0 < bearing - centre < 14.5


@pytest.mark.parametrize("name", ["s1-pass", "s1-cross"])
def test_dynamic_scenarios_converge_without_collision(runs, name):
    metrics, _ = runs(name)
    assert metrics["status"] == "completed"
    assert not metrics["collision"]
    for agent in metrics["agents"].values():
        assert agent["final_position_error"] < 0.01
        assert agent["min_distance_to_agents"] > 0.0  # centre distance minus both radii


# EQUATIONS.md §V-C, C_R1 and C_R1_cross: final |q - q_d| [m], final heading error [rad]
# (wrapped theta - theta_d), per agent; min pair centre distance [m]
SPEC_V_C = {
    "s1-pass": ([8.4e-5, 8.4e-5, 1.7e-3, 1.7e-3], [-0.37, -0.37, -0.12, -0.12], 0.0301),
    "s1-cross": ([1.8e-3] * 4, [0.081] * 4, 0.0321),
}


@pytest.mark.parametrize("name", ["s1-pass", "s1-cross"])
def test_dynamic_scenarios_reproduce_the_spec_table(runs, name):
    errors, headings, distance = SPEC_V_C[name]
    metrics, _ = runs(name)
    agents = list(metrics["agents"].values())
    for agent, error, heading in zip(agents, errors, headings, strict=True):
        assert agent["final_position_error"] == pytest.approx(error, rel=0.1)
        assert agent["final_heading_error"] == pytest.approx(heading, abs=0.02)
    radius = 0.01  # every agent's (§C.4)
    closest = min(a["min_distance_to_agents"] for a in agents) + 2 * radius
    assert closest == pytest.approx(distance, abs=5e-4)


def test_dynamic_motion_does_not_depend_on_the_output_interval(tmp_path):
    """SCENARIOS.md §1: dt is the output interval; the law is held over 2 ms at most."""
    text = builtin_text("planar", "s1-cross").replace("duration = 200.0", "duration = 4.0")
    tables = {}
    for dt in ("0.01", "0.002"):
        out = tmp_path / dt
        run_planar("cross", text.replace("dt = 0.01", f"dt = {dt}"), out, plot=False)
        rows = list(csv.reader(open(out / "trajectory.csv")))[1:]
        tables[dt] = np.array(rows, dtype=float)
    coarse, fine = tables["0.01"], tables["0.002"][::5]
    assert coarse.shape == fine.shape == (401, 1 + 4 * 7)  # x y theta v phi u omega
    np.testing.assert_allclose(coarse[:, 0], fine[:, 0], atol=1e-12)
    moved = np.abs(coarse[-1, 1:] - coarse[0, 1:]).max()
    assert moved > 0.05  # the agents did move
    states = [c for c in range(1, coarse.shape[1]) if (c - 1) % 7 < 4]  # x, y, theta, v
    np.testing.assert_allclose(coarse[:, states], fine[:, states], atol=1e-9)


def test_reading_r0_leaves_every_vehicle_where_it_started(tmp_path):
    text = builtin_text("planar", "s1-pass").replace('reading = "R1"', 'reading = "R0"')
    text = text.replace("duration = 200.0", "duration = 5.0")
    metrics, _ = run_planar("r0", text, tmp_path, plot=False)
    for agent in metrics["agents"].values():
        assert agent["path_length"] == 0.0


def _recompute_rows(name, out, every=97):
    scenario = load_planar_scenario(name, builtin_text("planar", name))
    law = scenario.build_law()
    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    names = scenario.names
    return scenario, law, rows[::every], names


@pytest.mark.parametrize("name", ["s0-fig2", "s0-fingers-dmax"])
def test_logged_phi_and_controls_equal_the_law_at_the_logged_state(runs, name):
    _, out = runs(name)
    scenario, law, rows, names = _recompute_rows(name, out)
    for row in rows:
        if scenario.law == "nonholonomic":
            poses = np.array([[float(row[f"{n}.{c}"]) for c in ("x", "y", "theta")] for n in names])
            for i, n in enumerate(names):
                c = law.control(i, poses)
                assert c.phi == float(row[f"{n}.phi"])
                assert c.u == float(row[f"{n}.u"])
                assert c.omega == float(row[f"{n}.omega"])
        else:
            pos = np.array([[float(row[f"{n}.{c}"]) for c in ("x", "y")] for n in names])
            for i, n in enumerate(names):
                u = law.control(i, pos)
                assert law.evaluate(i, pos).phi == float(row[f"{n}.phi"])
                np.testing.assert_allclose(
                    u, [float(row[f"{n}.ux"]), float(row[f"{n}.uy"])], rtol=1e-15, atol=0
                )


def test_dynamic_logged_controls_equal_the_law(tmp_path):
    """With dt at the control period (2 ms), theta_nh's rate comes from consecutive rows."""
    from dualnav.navigation.dynamic import ThetaNhRate

    text = builtin_text("planar", "s1-pass").replace("dt = 0.01", "dt = 0.002")
    text = text.replace("duration = 200.0", "duration = 20.0")
    assert "dt = 0.002" in text
    run_planar("s1-pass", text, tmp_path, plot=False)
    out = tmp_path
    scenario = load_planar_scenario("s1-pass", text)
    law = scenario.build_law()
    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    names = scenario.names
    for r in range(1, len(rows), 1013):
        states = [
            np.array(
                [[float(rows[k][f"{n}.{c}"]) for c in ("x", "y", "theta", "v")] for n in names]
            )
            for k in (r - 1, r)
        ]
        for i, n in enumerate(names):
            rate = ThetaNhRate()
            rate.update(law.theta_nh(i, states[0][:, :2]), scenario.dt)
            theta_dot = rate.update(law.theta_nh(i, states[1][:, :2]), scenario.dt)
            c = law.control(i, states[1], theta_dot)
            assert c.phi == float(rows[r][f"{n}.phi"])
            assert c.u == float(rows[r][f"{n}.u"])
            assert c.omega == pytest.approx(float(rows[r][f"{n}.omega"]), rel=1e-12, abs=1e-12)


def test_metrics_json_has_the_documented_keys(runs):
    metrics, out = runs("s0-fig1")
    on_disk = json.loads((out / "metrics.json").read_text())
    for key in (
        "scenario",
        "law",
        "duration",
        "wall_time_s",
        "collision",
        "constraint_violation",
        "agents",
    ):
        assert key in on_disk
    for agent in on_disk["agents"].values():
        assert set(agent) == {
            "final_position_error",
            "final_heading_error",
            "min_distance_to_agents",
            "min_obstacle_clearance",
            "min_margin",
            "path_length",
        }
    assert (out / "plot.png").stat().st_size > 10_000


def test_trajectory_header_follows_the_spec(runs):
    _, out = runs("s0-fig1")
    header = open(out / "trajectory.csv").readline().strip().split(",")
    assert header == ["t"] + [
        f"{n}.{c}" for n in ("leader", "follower") for c in ("x", "y", "theta", "phi", "u", "omega")
    ]


@pytest.mark.parametrize("law", ["s0-fingers-dmin", "s1-cross"])
def test_rows_are_every_dt_also_when_duration_is_not_a_multiple(tmp_path, law):
    """SCENARIOS.md §1: one row per output sample, every dt from t = 0 (as `dualnav run`)."""
    text = builtin_text("planar", law)
    old_duration = next(line for line in text.splitlines() if line.startswith("duration"))
    old_dt = next(line for line in text.splitlines() if line.startswith("dt"))
    text = text.replace(old_duration, "duration = 2.0").replace(old_dt, "dt = 0.03")
    metrics, _ = run_planar(law, text, tmp_path, plot=False)
    times = np.array([float(r["t"]) for r in csv.DictReader(open(tmp_path / "trajectory.csv"))])
    assert times.size == 67  # 0, 0.03, ..., 1.98
    np.testing.assert_allclose(times, 0.03 * np.arange(67), rtol=0, atol=1e-12)
    assert metrics["simulated_time"] == pytest.approx(1.98)


def test_finger_paths_follow_a_converged_integration_of_law_12(runs):
    """§V-B's reference runs integrate law (12) accurately (LSODA, rtol 1e-10): the logged
    path of s0-fingers-dmin, which bends around the d_min disc, is within 2e-6 m of RK4 at
    1e-4 s over the first second (explicit Euler at the same displacement limit: 8e-5 m)."""
    _, out = runs("s0-fingers-dmin")
    scenario = load_planar_scenario("s0-fingers-dmin", builtin_text("planar", "s0-fingers-dmin"))
    law = scenario.build_law()
    states = scenario.start_states()
    K = law.params.K

    def velocity(q):
        positions = states.copy()
        positions[0] = q
        return -K * law.evaluate(0, positions).gradient

    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    dt, h = scenario.dt, 1e-4
    q, worst = states[0].copy(), 0.0
    per_row = round(dt / h)
    for r in range(1, round(1.0 / dt) + 1):
        for _ in range(per_row):
            k1 = velocity(q)
            k2 = velocity(q + 0.5 * h * k1)
            k3 = velocity(q + 0.5 * h * k2)
            k4 = velocity(q + h * k3)
            q = q + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        logged = np.array([float(rows[r]["f1.x"]), float(rows[r]["f1.y"])])
        worst = max(worst, float(np.linalg.norm(q - logged)))
    assert worst < 2e-6


def test_a_coarse_output_interval_is_not_read_as_divergence(tmp_path, monkeypatch):
    """The step budget grows with the simulated time a sample covers: a healthy loop with
    dt = 2 s needs many steps per sample, a diverging one covers no time at all."""
    import dualnav.control.planar_simulator as simulator

    monkeypatch.setattr(simulator, "MAX_STEPS_PER_SAMPLE", 700)
    text = builtin_text("planar", "s0-fig1")
    text = text.replace("duration = 60.0", "duration = 4.0").replace("dt = 0.01", "dt = 2.0")
    assert "dt = 2.0" in text
    metrics, _ = run_planar("coarse", text, tmp_path, plot=False)
    assert metrics["status"] == "completed", metrics["message"]
    assert metrics["steps"] > 2 * 700  # so one of its 2 samples needed more than 700
