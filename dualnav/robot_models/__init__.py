"""Robots for dualnav: bundled models, robot description files and the loader."""

from dualnav.robot_models.description import (
    FingerDescription,
    HandDescription,
    RobotDescription,
    SectorDescription,
    WorkPlane,
)
from dualnav.robot_models.description_file import parse_description, read_description
from dualnav.robot_models.loader import build_robot, list_robots, load_robot
from dualnav.robot_models.robot import Robot

__all__ = [
    "FingerDescription",
    "HandDescription",
    "Robot",
    "RobotDescription",
    "SectorDescription",
    "WorkPlane",
    "build_robot",
    "list_robots",
    "load_robot",
    "parse_description",
    "read_description",
]
