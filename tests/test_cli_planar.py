"""`dualnav simulate`: listing, printing, running, and one clear line for every bad file."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dualnav.cli import main
from dualnav.control.builtin import builtin_names, builtin_text

FIG1 = builtin_text("planar", "s0-fig1")
FINGERS = builtin_text("planar", "s0-fingers-dmin")
DYNAMIC = builtin_text("planar", "s1-pass")


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_list_prints_every_builtin(capsys):
    code, out, _ = run_cli(["simulate", "--list"], capsys)
    assert code == 0
    assert out.split() == builtin_names("planar")


def test_print_writes_the_toml_that_runs(capsys, tmp_path):
    code, out, _ = run_cli(["simulate", "s0-fingers-dmin", "--print"], capsys)
    assert code == 0 and out == FINGERS
    path = tmp_path / "copy.toml"
    path.write_text(out.replace("duration = 50.0", "duration = 1.0"))
    code, out, _ = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys
    )
    assert code == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["duration"] == 1.0 and metrics["status"] == "completed"
    assert "final_position_error" in out or "pos err" in out


def test_the_command_line_entry_point_runs_as_a_module(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "dualnav.cli", "simulate", "--list"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0 and "s0-fig1" in result.stdout


def _replace(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


BAD_FILES = [
    # (id, scenario text, substrings expected in the message)
    ("toml-syntax", FIG1 + "\n[[agents]\n", ["TOML syntax error"]),
    ("unknown-top-key", FIG1 + "\nspeed = 3\n", ["speed = 3: unknown key"]),
    (
        "unknown-param",
        _replace(FIG1, "k = 80.0", "kk = 80.0"),
        ["params.kk = 80.0: unknown parameter", "(did you mean 'k'?)"],
    ),
    (
        "unknown-agent-key",
        _replace(FIG1, 'name = "leader"', 'name = "leader"\nsize = 1'),
        ["agents[0].size = 1: unknown key"],
    ),
    ("unknown-law", _replace(FIG1, '"nonholonomic"', '"holonomic"'), ["law", "'holonomic'"]),
    ("boolean-k", _replace(FIG1, "k = 80.0", "k = true"), ["params.k = true: expected a number"]),
    ("missing-law", _replace(FIG1, 'law = "nonholonomic"', ""), ["law is missing"]),
    ("missing-duration", _replace(FIG1, "duration = 60.0", ""), ["duration is missing"]),
    ("dt-zero", _replace(FIG1, "dt = 0.01", "dt = 0.0"), ["dt = 0.0", "> 0"]),
    ("dt-negative", _replace(FIG1, "dt = 0.01", "dt = -0.01"), ["dt = -0.01"]),
    (
        "duration-negative",
        _replace(FIG1, "duration = 60.0", "duration = -1.0"),
        ["duration = -1.0"],
    ),
    ("dt-above-duration", _replace(FIG1, "dt = 0.01", "dt = 100.0"), ["dt = 100.0", "duration"]),
    (
        "duration-string",
        _replace(FIG1, "duration = 60.0", 'duration = "60"'),
        ["duration = '60'", "expected a number"],
    ),
    ("k-not-above-one", _replace(FIG1, "k = 80.0", "k = 1.0"), ["params.k = 1.0", "> 1"]),
    ("k-nan", _replace(FIG1, "k = 80.0", "k = nan"), ["params.k", "finite"]),
    ("gain-zero", _replace(FIG1, "Kz = 50.0", "Kz = 0.0"), ["params.Kz = 0.0", "> 0"]),
    ("gain-inf", _replace(FIG1, "Ku = 10.0", "Ku = inf"), ["params.Ku", "finite"]),
    ("kc-negative", _replace(FIG1, "Kc = 0.1", "Kc = -0.1"), ["params.Kc = -0.1", ">= 0"]),
    (
        "start-short",
        _replace(FIG1, "start = [0.8, 0.8, -1.5707963267948966]", "start = [0.8, 0.8]"),
        ["agents[0].start", "expected 3 numbers"],
    ),
    (
        "start-nan",
        _replace(FIG1, "start = [0.8, 0.8,", "start = [nan, 0.8,"),
        ["agents[0].start[0]", "finite"],
    ),
    (
        "start-not-list",
        _replace(FIG1, "start = [0.8, 0.8, -1.5707963267948966]", "start = 0.8"),
        ["agents[0].start = 0.8", "list"],
    ),
    (
        "goal-and-follow",
        _replace(FIG1, "follow = {", "goal = [0, 0, 0]\nfollow = {"),
        ["agents[1]", "exactly one of 'goal' or 'follow'"],
    ),
    (
        "follow-missing-agent",
        _replace(FIG1, 'agent = "leader"', 'agent = "boss"'),
        ["agents[1].follow.agent = 'boss'", "no such agent"],
    ),
    ("follow-itself", _replace(FIG1, 'agent = "leader"', 'agent = "follower"'), ["follow itself"]),
    (
        "duplicate-names",
        _replace(FIG1, 'name = "follower"', 'name = "leader"'),
        ["agents[1].name = 'leader': duplicate agent name (agents[0] has it)", "unique"],
    ),
    (
        "same-point",
        _replace(FIG1, "start = [-0.8, 0.8,", "start = [0.8, 0.8,"),
        ["agents[0].start", "outside the allowed set"],
    ),
    (
        "obstacle-radius-zero",
        FIG1 + "\n[[obstacles]]\ncenter = [0.5, 0.5]\nradius = 0.0\n",
        ["obstacles[0].radius = 0.0", "> 0"],
    ),
    (
        "goal-inside-obstacle",
        FIG1 + "\n[[obstacles]]\ncenter = [0.1, 0.0]\nradius = 0.05\n",
        ["agents[0].goal", "inside obstacles[0]"],
    ),
    (
        "start-in-obstacle",
        FIG1 + "\n[[obstacles]]\ncenter = [0.8, 0.8]\nradius = 0.05\n",
        ["agents[0].start", "(leader)", "outside the allowed set"],
    ),
    (
        "finger-half-angle-180",
        _replace(FINGERS, "half_angle_deg = 60.0", "half_angle_deg = 180.0"),
        ["half_angle_deg = 180.0", "< 180"],
    ),
    (
        "finger-half-angle-zero",
        _replace(FINGERS, "half_angle_deg = 60.0", "half_angle_deg = 0.0"),
        ["half_angle_deg = 0.0", "> 0"],
    ),
    (
        "finger-dmin-above-dmax",
        _replace(FINGERS, "d_min = 0.01, d_max = 0.02", "d_min = 0.03, d_max = 0.02"),
        ["d_min = 0.03", "d_min < d_max"],
    ),
    (
        "finger-start-outside-sector",
        _replace(FINGERS, "start = [", "start = [-0.5, 0.0]\nxstart = ["),
        ["agents[0]"],
    ),
    (
        "finger-unknown-angle",
        _replace(FINGERS, 'angle = "abs"', 'angle = "both"'),
        ["params.angle = 'both'", "'abs'"],
    ),
    (
        "finger-obstacles",
        FINGERS + "\n[[obstacles]]\ncenter = [0.5, 0.5]\nradius = 0.1\n",
        ["obstacles", "nonholonomic"],
    ),
    (
        "dynamic-reading",
        _replace(DYNAMIC, 'reading = "R1"', 'reading = "R2"'),
        ["params.reading = 'R2'"],
    ),
    (
        "dynamic-start-length",
        _replace(
            DYNAMIC,
            "start = [0, 0.05, 1.5707963267948966, 0.0]",
            "start = [0, 0.05, 1.5707963267948966]",
        ),
        ["agents[0].start", "expected 4 numbers"],
    ),
    (
        "dynamic-radius-negative",
        _replace(DYNAMIC, "radius = 0.01", "radius = -0.01"),
        ["agents[0].radius = -0.01"],
    ),
    (
        "dynamic-goal-outside-workspace",
        _replace(DYNAMIC, "goal = [0.5, 0.05, 0]", "goal = [1.5, 0.05, 0]"),
        ["agents[2].goal", "workspace"],
    ),
    ("no-agents", 'name = "x"\nlaw = "fingers"\nduration = 1.0\ndt = 0.1\n', ["agents is missing"]),
    # finite numbers whose squares or step counts overflow: refused when read
    (
        "huge-d-max",
        _replace(FINGERS, "d_min = 0.01, d_max = 0.02 }", "d_min = 0.01, d_max = 1e300 }"),
        ["agents[0].sector.d_max = 1e+300", "expected a number of magnitude <= 1e+12 [m]"],
    ),
    (
        "huge-start-speed",
        _replace(
            DYNAMIC,
            "start = [0, 0.05, 1.5707963267948966, 0.0]",
            "start = [0, 0.05, 1.5707963267948966, 1.7e308]",
        ),
        ["agents[0].start[3] = 1.7e+308", "magnitude <= 1e+12"],
    ),
    (
        "huge-workspace",
        _replace(DYNAMIC, "workspace_radius = 1.0", "workspace_radius = 1e300"),
        ["params.workspace_radius = 1e+300", "magnitude <= 1e+12"],
    ),
    (
        "denormal-max-displacement",
        DYNAMIC + "\n[integrator]\nmax_displacement = 5e-324\n",
        ["integrator.max_displacement = 5e-324", "expected a number >= 1e-09 [m]"],
    ),
]


@pytest.mark.parametrize(
    "text, expected", [(t, e) for _, t, e in BAD_FILES], ids=[i for i, _, _ in BAD_FILES]
)
def test_a_bad_file_exits_2_with_one_line_naming_the_problem(text, expected, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, out, err = run_cli(["simulate", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("dualnav: error: ")
    for part in expected:
        assert part in lines[0], (part, lines[0])
    assert "Traceback" not in err


def test_a_missing_file_is_a_bad_input(tmp_path, capsys):
    code, _, err = run_cli(["simulate", str(tmp_path / "none.toml")], capsys)
    assert code == 2 and "no such file" in err


@pytest.mark.parametrize("command", ["simulate", "run"])
def test_a_device_or_fifo_is_refused_instead_of_read_forever(command, tmp_path, capsys):
    import os

    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in ("/dev/zero", str(fifo)):
        code, _, err = run_cli([command, path, "--out", str(tmp_path / "o")], capsys)
        assert code == 2
        assert (
            err.strip()
            == f"dualnav: error: {path}: not a regular file: expected a TOML scenario file"
        )


def test_goals_that_cannot_all_be_reached_run_with_a_warning(tmp_path, capsys):
    # the follower mirrors the leader's goal (0.1, 0) onto (-0.1, 0), inside this obstacle
    text = FIG1 + "\n[[obstacles]]\ncenter = [-0.1, 0.0]\nradius = 0.05\n"
    text = _replace(text, "duration = 60.0", "duration = 0.05")
    path = tmp_path / "f.toml"
    path.write_text(text)
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys
    )
    assert code == 0, err
    assert "its goal once its leader is at its own" in err and "inside obstacles[0]" in err
    # two §C agents given one goal
    text = _replace(
        DYNAMIC, "goal = [0, -0.05, -1.5707963267948966]", "goal = [0, 0.05, 1.5707963267948966]"
    )
    text = _replace(text, "duration = 200.0", "duration = 0.01")
    path.write_text(text)
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o2"), "--no-plot"], capsys
    )
    assert code == 0, err
    assert "are 0 m apart, not more than the sum of their radii 0.02 m" in err


def test_an_unknown_builtin_lists_the_known_ones(capsys):
    code, _, err = run_cli(["simulate", "s9-nothing"], capsys)
    assert code == 2 and "s0-fig1" in err


def test_exact_message_for_a_bad_k(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_replace(FIG1, "k = 80.0", "k = 0.5"))
    _, _, err = run_cli(["simulate", str(path)], capsys)
    assert err == "dualnav: error: params.k = 0.5: expected a number > 1\n"


def test_a_diverging_closed_loop_stops_with_a_reason_instead_of_hanging(tmp_path, capsys):
    # k = 2 with four factors in G_i (pseudo-obstacle, the other agent, two obstacles): phi
    # tends to 0 far away, the agents flee faster and faster (u grows like the distance^2)
    text = builtin_text("planar", "s0-fig2").replace("k = 80.0", "k = 2.0", 1)
    assert "k = 2.0" in text
    path = tmp_path / "small-k.toml"
    path.write_text(text.replace("duration = 60.0", "duration = 0.5", 1))
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0  # a legal file: the metrics say how the run ended
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and metrics["complete"] is False
    assert "integration steps" in metrics["message"] and "'leader'" in metrics["message"]
    lines = err.strip().splitlines()
    assert lines[0].startswith("dualnav: warning: nonholonomic law: k = 2 is not above")
    assert lines[-1].startswith("dualnav: warning: the run stopped early: at t = ")
    assert len(lines) == 2  # the k warning once, although the law is built more than once


def test_a_finger_driven_onto_its_hand_with_d_min_0_stops_with_a_reason(tmp_path, capsys):
    # the goal lies on the boundary of the allowed set (rho = 0 = d_min): the angle factor's
    # gradient grows like 1/rho^2 there and the steps shrink without end
    path = tmp_path / "dmin0.toml"
    path.write_text(
        'name = "dmin0"\nlaw = "fingers"\nduration = 20.0\ndt = 0.01\n\n'
        '[params]\nk = 2.0\nK = 1e-3\nangle = "abs"\nhand = [0.0, 0.0, 0.0]\n\n'
        '[[agents]]\nname = "f1"\nstart = [0.015, 0.002]\ngoal = [0.0, 0.0]\n'
        "sector = { center_deg = 0.0, half_angle_deg = 60.0, d_min = 0.0, d_max = 0.02 }\n"
    )
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"], capsys
    )
    assert code == 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["status"] == "diverged" and "d_min = 0" in metrics["message"]
    assert metrics["agents"]["f1"]["final_position_error"] < 1e-3  # it got to its goal
    assert "dualnav: warning: the run stopped early" in err


@pytest.mark.parametrize(
    "make_out, reason",
    [
        (lambda tmp: tmp / "afile", "File exists"),
        (lambda tmp: tmp / "afile" / "sub", "Not a directory"),
    ],
)
def test_an_output_path_that_cannot_be_a_folder_is_one_line_exit_2(
    make_out, reason, tmp_path, capsys
):
    (tmp_path / "afile").write_text("not a folder")
    out = make_out(tmp_path)
    code, _, err = run_cli(["simulate", "s0-fingers-dmin", "--out", str(out)], capsys)
    assert code == 2
    assert err == (
        f"dualnav: error: output directory {str(out)!r} cannot be created: {reason}; "
        "expected a writable folder path (--out)\n"
    )


def test_the_default_output_folder_is_the_file_stem_or_one_safe_folder_of_the_name(
    tmp_path, capsys, monkeypatch
):
    """out/STEM for FILE.toml (a copy of a built-in keeps its name inside and must not
    overwrite the built-in's outputs); otherwise out/NAME, as one folder."""
    monkeypatch.chdir(tmp_path)
    text = FINGERS.replace("duration = 50.0", "duration = 0.1")
    first = text.splitlines()[0]
    assert first.startswith("name = ")
    text = text.replace(first, 'name = "my run: v2/final"', 1)
    (tmp_path / "copy.toml").write_text(text)
    (tmp_path / "copy.txt").write_text(text)
    for name in ("copy.toml", "copy.txt"):
        code, _, err = run_cli(["simulate", str(tmp_path / name), "--no-plot", "--quiet"], capsys)
        assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["copy", "my run: v2_final"]
    assert (tmp_path / "out" / "copy" / "metrics.json").is_file()
    assert (tmp_path / "out" / "my run: v2_final" / "metrics.json").is_file()


def test_a_bad_scenario_leaves_no_empty_output_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = builtin_text("robot", "grasp").replace("left.index = ", "left.nosuch = ")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, _, err = run_cli(["run", str(path), "--quiet"], capsys)
    assert code == 2 and "has no such finger" in err
    assert not (tmp_path / "out").exists()


def test_a_file_given_to_the_wrong_command_names_the_right_one(tmp_path, capsys):
    planar, robot = tmp_path / "planar.toml", tmp_path / "robot.toml"
    planar.write_text(FIG1)
    robot.write_text(builtin_text("robot", "grasp"))
    code, _, err = run_cli(["run", str(planar)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "this is a planar scenario" in err and "run it with `dualnav simulate`" in err
    code, _, err = run_cli(["simulate", str(robot)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "this is a robot scenario" in err and "run it with `dualnav run`" in err


def test_a_finger_law_flat_at_its_start_is_warned(tmp_path, capsys):
    # s0-fingers-dmin with a 0.1 mm spacing: the two spacing factors (~1e-4 m^2 each) make
    # B ~ 1e-17 against gamma^2 ~ 1e-7, phi = 1 - 2e-9 and |u| = 2e-9 m/s: the fingers
    # would stand still for the whole run
    text = _replace(FINGERS, 'angle = "abs"', 'angle = "abs"\nspacing = 0.0001')
    text = _replace(text, "duration = 50.0", "duration = 0.05")
    path = tmp_path / "flat.toml"
    path.write_text(text)
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys
    )
    assert code == 0, err
    lines = [line for line in err.splitlines() if line.startswith("dualnav: warning:")]
    assert len(lines) == 1, err
    assert "law (12) is flat at the start of f1 (phi = 0.99999999" in lines[0]
    assert "f2 (" in lines[0] and "f3 (" in lines[0]
    assert "with the spacing factors of s = 0.0001 m" in lines[0]
    # the built-in itself moves: no warning
    path.write_text(_replace(FINGERS, "duration = 50.0", "duration = 0.05"))
    code, _, err = run_cli(
        ["simulate", str(path), "--out", str(tmp_path / "o2"), "--no-plot"], capsys
    )
    assert code == 0 and "warning" not in err
