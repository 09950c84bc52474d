"""Same file, same bytes; Ctrl-C stops cleanly and still writes what was gathered."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading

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


def _long_copy(command, name, tmp_path):
    """The built-in scenario ``name`` with a duration it cannot finish in a test."""
    text = subprocess.run(
        [sys.executable, "-m", "dualnav.cli", command, "--print", name],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    text = re.sub(r"(?m)^duration = .*$", "duration = 10000.0", text, count=1)
    path = tmp_path / f"{name}-long.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _interrupt(command, name, tmp_path, sig=signal.SIGINT):
    """Start a long run, wait for its first progress line (2 s into the loop), send SIGINT.

    Waiting for the progress line, not a fixed time, makes the test independent of the
    machine's speed: the run has gathered ticks and cannot have finished.
    """
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dualnav.cli",
            command,
            str(_long_copy(command, name, tmp_path)),
            "--out",
            str(out),
            "--no-plot",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell's background job inherits SIGINT ignored; the child must see Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    lines: list[str] = []
    progress = threading.Event()

    def read_stderr():
        for line in proc.stderr:
            lines.append(line)
            if "elapsed" in line:
                progress.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    assert progress.wait(timeout=120), "no progress line within 120 s: " + "".join(lines)
    proc.send_signal(sig)
    stdout = proc.communicate(timeout=120)[0]
    reader.join(timeout=10)
    return proc.returncode, out, stdout, "".join(lines)


@pytest.mark.parametrize("command, name", [("simulate", "s1-pass"), ("run", "grasp")])
def test_ctrl_c_writes_partial_outputs_marked_incomplete(tmp_path, command, name):
    code, out, _, stderr = _interrupt(command, name, tmp_path)
    assert code == 130, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["complete"] is False
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert 2 < len(rows) - 1  # something was gathered
    assert metrics["simulated_time"] < metrics["duration"]
    assert os.path.getsize(out / "trajectory.csv") > 0


def test_sigterm_writes_partial_outputs_like_ctrl_c(tmp_path):
    """``timeout`` or a batch scheduler sends SIGTERM: the run ends as with Ctrl-C."""
    code, out, _, stderr = _interrupt("simulate", "s1-pass", tmp_path, signal.SIGTERM)
    assert code == 130, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["complete"] is False
    assert metrics["message"] == "interrupted (Ctrl-C or SIGTERM)"
    assert len((out / "trajectory.csv").read_text().splitlines()) > 2
