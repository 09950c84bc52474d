"""Drawing dualnav runs: matplotlib plots and the meshcat viewer, loaded only when used.

``import dualnav.viz`` imports neither matplotlib nor meshcat: each name below imports its
module on first access (``from dualnav.viz import LiveViewer``).
"""

from __future__ import annotations

import importlib
from typing import Any

_MODULES = {
    "LiveViewer": "dualnav.viz.meshcat_viewer",
    "plot_planar": "dualnav.viz.planar_plot",
    "plot_robot_run": "dualnav.viz.robot_plot",
    "record_animation": "dualnav.viz.meshcat_viewer",
}

__all__ = ["LiveViewer", "plot_planar", "plot_robot_run", "record_animation"]


def __getattr__(name: str) -> Any:
    if name in _MODULES:
        return getattr(importlib.import_module(_MODULES[name]), name)
    raise AttributeError(f"module 'dualnav.viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
