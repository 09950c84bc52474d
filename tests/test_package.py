"""Package hygiene: every __all__ name exists, `import dualnav` stays light and headless."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = [
    "dualnav",
    "dualnav.navigation",
    "dualnav.robot_models",
    "dualnav.kinematics",
    "dualnav.control",
]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_in_all_exists_and_all_is_sorted(name):
    module = importlib.import_module(name)
    for symbol in module.__all__:
        assert getattr(module, symbol) is not None, symbol
    assert list(module.__all__) == sorted(module.__all__)


def test_import_dualnav_loads_no_viewer_plotting_or_pinocchio():
    code = (
        "import sys, dualnav, dualnav.navigation; "
        "print(any(m.split('.')[0] in ('matplotlib', 'meshcat', 'pinocchio') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_navigation_imports_nothing_else_of_ours():
    code = (
        "import sys, dualnav.navigation; "
        "print(sorted({m for m in sys.modules if m.startswith('dualnav.') "
        "and not m.startswith('dualnav.navigation') and m != 'dualnav.errors'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
