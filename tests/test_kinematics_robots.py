"""Task and constraint Jacobians on the real robots, and exact tracking by every solver.

The controller's own tasks and limits (bundled robot and alex_psyonic_hands) are checked
against central differences of the measured quantity through ``pin.integrate``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers

from dualnav.control.controller import Controller
from dualnav.control.robot_scenario import load_robot_scenario
from dualnav.kinematics import BarrierLimit, build_ik, solve_ik
from dualnav.robot_models import load_robot

OBSTACLE = "\n[[obstacles]]\ncenter = [0.0, 0.05]\nradius = 0.02\n"


def controller_for(robot_name: str, scenario_name: str) -> Controller:
    from dualnav.control.builtin import builtin_text

    text = builtin_text("robot", scenario_name) + OBSTACLE
    return Controller(load_robot(robot_name), load_robot_scenario("x", text))


@pytest.fixture(
    scope="module",
    params=[("dualnav-bimanual", "grasp"), ("alex_psyonic_hands", "alex-enclose")],
    ids=["bimanual", "alex"],
)
def controller(request):
    return controller_for(*request.param)


def random_configurations(controller: Controller, count: int = 20, seed: int = 3):
    """Configurations near the start (within limits), where every quantity is defined."""
    model = controller.robot.model
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for _ in range(count):
        q = controller.q0 + rng.uniform(-0.15, 0.15, model.nq)
        yield np.clip(q, lo + 1e-3, hi - 1e-3)


def numeric_jacobian(model, q, quantity, step=1e-6, angle_rows=()):
    columns = []
    for j in range(model.nv):
        dv = np.zeros(model.nv)
        dv[j] = step
        diff = quantity(pin.integrate(model, q, dv)) - quantity(pin.integrate(model, q, -dv))
        for r in angle_rows:
            diff[r] = math.remainder(diff[r], 2 * math.pi)
        columns.append(diff / (2 * step))
    return np.stack(columns, axis=1)


def test_every_task_jacobian_matches_finite_differences(controller):
    model = controller.robot.model
    config = controller.configuration
    for q in random_configurations(controller):
        for task in controller.tasks:
            if not hasattr(task, "compute_value"):
                continue

            def value(qq, task=task):
                config.update(qq)
                return np.array(task.compute_value(config), dtype=float)

            config.update(q)
            analytic = task.compute_jacobian(config)
            angle_rows = (2,) if type(task).__name__ == "PlanarTwistTask" else ()
            numeric = numeric_jacobian(model, q, value, angle_rows=angle_rows)
            assert np.all(np.isfinite(analytic))
            err = np.max(np.abs(analytic - numeric))
            assert err <= 1e-5, (type(task).__name__, err)


def test_every_barrier_jacobian_matches_finite_differences(controller):
    model = controller.robot.model
    config = controller.configuration
    limits = [lim for lim in controller.limits if isinstance(lim, BarrierLimit)]
    assert any(type(lim).__name__ == "FingerConstraint" for lim in limits)
    assert any(type(lim).__name__ == "PlaneObstacleLimit" for lim in limits)
    for q in random_configurations(controller):
        for limit in limits:

            def margins(qq, limit=limit):
                config.update(qq)
                return limit.compute_margins(config)

            config.update(q)
            analytic = limit.compute_margin_jacobian(config)
            numeric = numeric_jacobian(model, q, margins)
            assert np.all(np.isfinite(analytic))
            err = np.max(np.abs(analytic - numeric))
            assert err <= 1e-5, (type(limit).__name__, err)


@pytest.mark.parametrize("solver", qpsolvers.available_solvers)
def test_feasible_targets_are_tracked_exactly_by_every_solver(solver):
    controller = controller_for("dualnav-bimanual", "grasp")
    config = controller.configuration
    config.update(controller.q0)
    rng = np.random.default_rng(7)
    for task in controller.twist_tasks:
        task.set_unicycle_command(float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.2, 0.2)))
    count = len(controller.fingers)  # planar fingers: in-plane targets, 0 along the normal
    in_plane = rng.uniform(-0.005, 0.005, (count, 2))
    controller.finger_task.set_target_velocities(np.column_stack([in_plane, np.zeros(count)]))
    tasks = [*controller.twist_tasks, *controller.hold_tasks, controller.finger_task]
    result = solve_ik(
        config, tasks, controller.limits, controller.dt, solver=solver, damping=1e-9, safety=False
    )
    assert result.status == "optimal"
    for task in tasks:
        tracked = task.compute_jacobian(config) @ result.velocity
        target = task.compute_target_velocity(config)
        assert np.max(np.abs(tracked - target)) <= 1e-6, (type(task).__name__, solver)


def test_build_ik_returns_an_unsolved_problem_of_the_right_size():
    controller = controller_for("dualnav-bimanual", "grasp")
    config = controller.configuration
    config.update(controller.q0)
    problem = build_ik(config, controller.tasks, controller.limits, controller.dt)
    nv = controller.robot.model.nv
    assert problem.P.shape == (nv, nv) and problem.q.shape == (nv,)
    assert problem.G.shape[1] == nv and problem.lb.shape == (nv,)
