"""Every example runs headless and bounded, as a user would start it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CASES = {
    "enclose_api.py": "hand position errors",
    "fingers_on_a_hand.py": "never negative",
    "user_urdf.py": "status optimal",
    "alex_psyonic_hands.py": "10 fingertips",
}


def test_every_example_is_covered():
    assert {p.name for p in EXAMPLES.glob("*.py")} == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_example_runs_headless(name):
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--steps", "40", "--headless"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert CASES[name] in result.stdout
    assert "Traceback" not in result.stderr
