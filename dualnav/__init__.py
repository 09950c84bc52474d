"""dualnav: decentralized navigation functions for dual-arm robots with fingered hands."""

from dualnav.errors import (
    ConstraintViolation,
    DualnavError,
    DualnavWarning,
    FrameNotFound,
    InvalidParameter,
    RobotDescriptionError,
    ScenarioError,
)

__version__ = "0.1.0"

# What a user types in the first five minutes, imported on first use so that
# `import dualnav` stays light (no Pinocchio, no matplotlib, no meshcat until needed).
_LAZY = {
    "Controller": "dualnav.control.controller",
    "Tick": "dualnav.control.controller",
    "load_robot": "dualnav.robot_models",
    "load_robot_scenario": "dualnav.control.robot_scenario",
    "load_planar_scenario": "dualnav.control.planar_scenario",
    "simulate_planar": "dualnav.control.planar_simulator",
    "simulate_robot": "dualnav.control.robot_run",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'dualnav' has no attribute {name!r}")


__all__ = [
    "ConstraintViolation",
    "Controller",
    "DualnavError",
    "DualnavWarning",
    "FrameNotFound",
    "InvalidParameter",
    "RobotDescriptionError",
    "ScenarioError",
    "Tick",
    "__version__",
    "load_planar_scenario",
    "load_robot",
    "load_robot_scenario",
    "simulate_planar",
    "simulate_robot",
]
