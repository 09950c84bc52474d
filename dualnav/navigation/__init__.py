"""The navigation-function laws of the two papers, pure numpy (EQUATIONS.md §0, §A-§C, §D.4)."""

from dualnav.navigation.core import NavigationValue, navigation_function, sgn, wrap_angle
from dualnav.navigation.dynamic import DynamicControl, DynamicNavigation, DynamicParams, ThetaNhRate
from dualnav.navigation.fingers import FingerNavigation
from dualnav.navigation.fingers3d import FingerNavigation3D
from dualnav.navigation.formation import Formation
from dualnav.navigation.nonholonomic import (
    NonholonomicControl,
    NonholonomicNavigation,
    NonholonomicParams,
)
from dualnav.navigation.obstacles import CircleObstacle
from dualnav.navigation.sector import ConeSector, FingerMargins, FingerParams, Sector

__all__ = [
    "CircleObstacle",
    "ConeSector",
    "DynamicControl",
    "DynamicNavigation",
    "DynamicParams",
    "FingerMargins",
    "FingerNavigation",
    "FingerNavigation3D",
    "FingerParams",
    "Formation",
    "NavigationValue",
    "NonholonomicControl",
    "NonholonomicNavigation",
    "NonholonomicParams",
    "Sector",
    "ThetaNhRate",
    "navigation_function",
    "sgn",
    "wrap_angle",
]
