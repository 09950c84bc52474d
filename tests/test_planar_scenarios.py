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
        assert agent["final_heading_error"] < 0.05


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


def test_dynamic_logged_controls_equal_the_law(runs):
    from dualnav.navigation.dynamic import ThetaNhRate

    _, out = runs("s1-pass")
    scenario = load_planar_scenario("s1-pass", builtin_text("planar", "s1-pass"))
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
