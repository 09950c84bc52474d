"""The compiled hot path is plain Python: run uncompiled (NUMBA_DISABLE_JIT=1), same numbers."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

RUN = """
import json
import numpy as np
from dualnav.control.robot_run import simulate_robot
from dualnav.control.robot_scenario import load_robot_scenario
from dualnav.control.planar_simulator import simulate_planar
import numba
run = simulate_robot(load_robot_scenario("{robot}"), duration=0.05)
planar = simulate_planar("{planar}", duration=0.5)
print(json.dumps({{
    "jit": not numba.config.DISABLE_JIT,
    "q": run.ticks[-1].q_next.tolist(),
    "velocity": run.ticks[-1].velocity.tolist(),
    "states": np.asarray(planar.states[-1]).tolist(),
}}))
"""


def _run(code: str, disable: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable else "0"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("robot", "planar"),
    [("grasp", "s0-fingers-angle"), ("alex-enclose", "s0-fig1"), ("dynamic-hands", "s1-cross")],
)
def test_the_uncompiled_path_gives_the_compiled_numbers(robot: str, planar: str) -> None:
    code = RUN.format(robot=robot, planar=planar)
    compiled, plain = _run(code, disable=False), _run(code, disable=True)
    assert compiled["jit"] and not plain["jit"]
    for key in ("q", "velocity", "states"):
        assert np.allclose(compiled[key], plain[key], rtol=1e-12, atol=1e-12), key
