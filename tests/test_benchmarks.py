"""The tick benchmark's JSON (issue 5) has the documented shape; no timing is asserted.

``benchmarks/tick.py`` is run for a few ticks: what is checked is its output (keys, the
ratio as ours over pink's, the agents and ``nv`` of each robot, the accuracy columns),
not how fast anything is (speed is measured by the benchmark itself, never by a test).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from dualnav import load_robot

TICK = Path(__file__).parent.parent / "benchmarks" / "tick.py"
# hands + fingertip agents of the benchmark's scenario (every agent active)
AGENTS = {"alex_psyonic_hands": 2 + 10, "dualnav-bimanual": 2 + 6}


def _summary_ok(entry: dict) -> bool:
    return 0.0 < entry["min_us"] <= entry["median_us"] <= entry["p99_us"]


def test_the_tick_benchmark_writes_the_documented_json(tmp_path):
    out = tmp_path / "tick.json"
    command = [sys.executable, str(TICK), "--quick", "--ticks", "40", "--warmup", "5"]
    run = subprocess.run([*command, "--json", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert all(name in run.stdout for name in AGENTS)  # the table was printed
    robots = json.loads(out.read_text())["robots"]
    assert sorted(robots) == sorted(AGENTS)
    for name, entry in robots.items():
        assert entry["solver"] == "daqp" and entry["agents"] == AGENTS[name]
        assert entry["nv"] == load_robot(name).model.nv
        assert _summary_ok(entry["dualnav"])
        pink = entry["pink"]
        if pink is None:  # pink (the bench extra) not installed: no comparison
            assert entry["ratio_median"] is None and entry["ratio_min"] is None
        else:
            assert _summary_ok(pink) and isinstance(pink["solver"], str)
            expected = entry["dualnav"]["median_us"] / pink["median_us"]
            assert math.isclose(entry["ratio_median"], expected)
            assert math.isclose(entry["ratio_min"], entry["dualnav"]["min_us"] / pink["min_us"])
        for solver, result in entry["solvers"].items():
            ours = result["dualnav"]
            assert _summary_ok(ours), solver
            # the accuracy bar of the issue, along the benchmark's closed loop
            assert ours["worst_joint_margin"] >= -1e-9 and ours["worst_finger_margin"] >= 0.0
        assert set(entry["stages"]) == {
            "hands",
            "fingers",
            "build QP",
            "solve",
            "integrate",
            "one call",
        }
