"""dualnav: decentralized navigation functions for dual-arm robots with fingered hands."""

from dualnav.errors import (
    ConstraintViolation,
    DualnavError,
    FrameNotFound,
    InfeasibleStart,
    InvalidParameter,
    NoSolutionFound,
    RobotDescriptionError,
    ScenarioError,
)

__version__ = "0.1.0"

__all__ = [
    "ConstraintViolation",
    "DualnavError",
    "FrameNotFound",
    "InfeasibleStart",
    "InvalidParameter",
    "NoSolutionFound",
    "RobotDescriptionError",
    "ScenarioError",
    "__version__",
]
