"""The closed loops: planar simulations of the laws and the robot controller (EQUATIONS.md §D)."""

from dualnav.control.planar_scenario import PlanarScenario, load_planar_scenario
from dualnav.control.planar_simulator import PlanarResult, simulate_planar

__all__ = ["PlanarResult", "PlanarScenario", "load_planar_scenario", "simulate_planar"]
