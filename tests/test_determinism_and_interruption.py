"""Same file, same bytes; Ctrl-C stops cleanly and still writes what was gathered."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from dualnav.cli import main


@pytest.mark.parametrize("command, name", [("simulate", "s0-fig2"), ("run", "fingers-angle")])
def test_two_runs_write_identical_bytes(tmp_path, command, name, capsys):
    outputs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        args = [command, name, "--out", str(out), "--no-plot", "--no-timing", "--quiet"]
        assert main(args) == 0
        outputs.append(((out / "metrics.json").read_bytes(), (out / "trajectory.csv").read_bytes()))
    assert outputs[0] == outputs[1]


def _interrupt(args, tmp_path, wait_s):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dualnav.cli", *args, "--out", str(out), "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while not (out / "never").exists() and time.time() < deadline:
        time.sleep(0.2)
        if time.time() > deadline - 60 + wait_s:
            break
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, out, stdout, stderr


@pytest.mark.parametrize("args, wait_s", [(["simulate", "s1-pass"], 4.0), (["run", "grasp"], 6.0)])
def test_ctrl_c_writes_partial_outputs_marked_incomplete(tmp_path, args, wait_s):
    code, out, _, stderr = _interrupt(args, tmp_path, wait_s)
    assert code == 130, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["complete"] is False
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert 2 < len(rows) - 1  # something was gathered
    assert metrics["simulated_time"] < metrics["duration"]
    assert os.path.getsize(out / "trajectory.csv") > 0
