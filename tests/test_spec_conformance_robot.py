"""Robot-side details where an audit against EQUATIONS.md §D / SCENARIOS.md §2 found us off."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest

from dualnav import Controller, load_robot, load_robot_scenario
from dualnav.cli import main
from dualnav.control.builtin import builtin_text
from dualnav.robot_models.loader import BUNDLED

SHORT = builtin_text("robot", "grasp").replace("duration = 12.0", "duration = 0.2")


def test_the_default_work_plane_is_horizontal_at_the_hands_start_height(tmp_path):
    """§D.1: "default: the world's horizontal plane at the start height of the hands"."""
    folder = BUNDLED["dualnav-bimanual"].parent
    for item in folder.iterdir():
        shutil.copy(item, tmp_path / item.name)
    path = tmp_path / BUNDLED["dualnav-bimanual"].name
    text = path.read_text()
    start = text.index("[work_plane]")
    end = text.find("\n[", start + 1)
    path.write_text(text[:start] + (text[end + 1 :] if end >= 0 else ""))
    robot = load_robot(path)
    assert robot.description.work_plane.origin is None
    scenario = load_robot_scenario("plane", SHORT.replace('"dualnav-bimanual"', f'"{path}"'))
    ctrl = Controller(robot, scenario)
    hands = [ctrl.configuration.get_frame_position(h.frame) for h in ctrl.hands]
    height = float(np.mean([p[2] for p in hands]))
    np.testing.assert_allclose(ctrl.plane.origin, [0.0, 0.0, height], atol=1e-15)
    np.testing.assert_allclose(ctrl.plane.normal, [0.0, 0.0, 1.0])
    # so a hand's (x, y) are its world x, y
    np.testing.assert_allclose(ctrl.hand_states0[:, :2], [p[:2] for p in hands], atol=1e-15)


def test_min_joint_limit_margin_is_the_one_of_the_trajectory_rows(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    model = load_robot("dualnav-bimanual").model
    rows = list(csv.DictReader(open(tmp_path / "o" / "trajectory.csv")))
    margins = []
    for j in range(1, model.njoints):
        idx = model.joints[j].idx_q
        q = np.array([float(r[model.names[j]]) for r in rows])
        lower, upper = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        margins.append(np.minimum(q - lower, upper - q).min())
    assert metrics["min_joint_limit_margin"] == pytest.approx(min(margins), abs=0, rel=1e-15)


def test_a_folder_named_like_a_builtin_does_not_shadow_it(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "grasp").mkdir()  # e.g. left by an earlier `--out grasp`
    assert main(["run", "grasp", "--print"]) == 0
    assert capsys.readouterr().out == builtin_text("robot", "grasp")
    scenario = load_robot_scenario("grasp")
    assert scenario.name == "grasp"


def test_stiff_finger_gains_keep_the_spacing_through_the_qp_rows(tmp_path):
    """Stiff finger gains used to break the spacing (§B.6) between QP ticks, and the law,
    which could not be evaluated, held the fingertips; the spacing rows now keep it."""
    text = SHORT.replace(
        'params = { k = 2.0, K = 0.01, angle = "abs" }',
        'params = { k = 50.0, K = 10.0, angle = "abs", spacing = 0.045 }',
    )
    assert "spacing = 0.045" in text
    path = tmp_path / "stiff.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["constraint_violation"] is False
    assert "could not be evaluated" not in metrics["message"]


def test_a_held_agent_is_reported_and_writes_no_nan(tmp_path):
    """The §C law with Kv = 1e6, 50 m/s allowed and dt = 0.05 drives the hands (disks of
    radius 0.09) into each other between two ticks: the law cannot be evaluated and holds
    them. The outputs say so and contain no NaN."""
    text = builtin_text("robot", "dynamic-hands")
    for old, new in [
        ("duration = 16.0", "duration = 1.0"),
        ("dt = 0.002", "dt = 0.05"),
        ("Kv = 300.0", "Kv = 1e6"),
        ("max_speed = 0.5", "max_speed = 50.0"),
        ("radius = 0.04", "radius = 0.09"),
    ]:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "stiff.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"]) == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["collision"] is True
    assert metrics["message"].startswith("a law could not be evaluated at ")
    assert "collision left-right is violated" in metrics["message"]
    cells = [c for row in csv.reader(open(tmp_path / "o" / "trajectory.csv")) for c in row[1:]]
    assert not any(c in ("nan", "inf", "-inf") for c in cells[1:])
