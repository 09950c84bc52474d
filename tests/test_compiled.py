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


# The compiled loops index without bounds checks: every public entry refuses wrong shapes
# first (a custom task or limit of the wrong shape corrupted memory before these checks).
def _sample_configuration():
    import pinocchio as pin

    from dualnav.kinematics import Configuration

    model = pin.buildSampleModelManipulator()
    return Configuration(model, q=pin.neutral(model))


def test_a_custom_barrier_limit_of_the_wrong_shape_is_refused_by_name():
    from dualnav.errors import InvalidParameter
    from dualnav.kinematics.limits.limit import BarrierLimit

    class Rows(BarrierLimit):
        name = "mine"

        def __init__(self, gradients, offsets=0.0):
            super().__init__()
            self.gradients, self.offsets = gradients, offsets

        def compute_margins(self, configuration):
            return np.ones(3)

        def compute_margin_jacobian(self, configuration):
            return self.gradients

        def margin_names(self):
            return ("a", "b", "c")

    for gradients, offsets in (
        (np.ones((4, 5)), 0.0),
        (np.ones(5), 0.0),
        (np.ones((3, 5)), [1, 2]),
    ):
        with pytest.raises(InvalidParameter, match="limit 'mine': margins of shape"):
            Rows(gradients, offsets).compute_qp_inequalities(None, 0.01)
    G, h = Rows(np.ones((3, 5)), np.zeros(3)).compute_qp_inequalities(None, 0.01)
    assert G.shape == (3, 5) and np.allclose(h, 0.5 * 1.0 / 0.01 / np.sqrt(5.0))


def test_a_custom_limit_without_row_names_gets_numbered_rows_and_wrong_counts_are_refused():
    """Active rows are named by index into the names: a limit must not leave them short."""
    from dualnav.errors import InvalidParameter
    from dualnav.kinematics import PostureTask, solve_ik
    from dualnav.kinematics.limits.limit import Limit

    configuration = _sample_configuration()
    nv = configuration.nv
    G = np.zeros((2, nv))
    G[0, 0] = G[1, 1] = 1.0  # qdot_0 <= 0 and qdot_1 <= 0, both active under the task

    class Unnamed(Limit):
        name = "unnamed"

        def compute_qp_inequalities(self, configuration, dt):
            return G, np.zeros(2)

        def compute_margins(self, configuration):
            return np.ones(2)

        def margin_names(self):
            return ("a", "b")

    target = np.array(configuration.q)
    target[:2] += 1.0  # pulls both joints up, against the rows
    task = PostureTask(target, cost=1.0, gain=10.0)
    result = solve_ik(configuration, [task], [Unnamed()], 0.01)
    assert result.status == "optimal"
    assert {"unnamed: row 0", "unnamed: row 1"} <= set(result.info.active)

    class Misnamed(Unnamed):
        def row_names(self):
            return ("only one",)

    with pytest.raises(
        InvalidParameter, match="limit 'unnamed': row_names.. gives 1 names for its 2 rows"
    ):
        solve_ik(configuration, [task], [Misnamed()], 0.01)


def test_a_custom_limit_whose_rows_and_bounds_disagree_is_refused_by_name():
    from dualnav.errors import InvalidParameter
    from dualnav.kinematics import IKProblem
    from dualnav.kinematics.limits.limit import Limit

    class Plain(Limit):
        name = "plain"

        def __init__(self, rows, bounds):
            self.rows, self.bounds = rows, bounds

        def compute_qp_inequalities(self, configuration, dt):
            return self.rows, self.bounds

        def compute_margins(self, configuration):
            return np.ones(1)

        def margin_names(self):
            return ("a",)

        def row_names(self):
            return tuple(f"plain {i}" for i in range(len(self.bounds)))

    configuration = _sample_configuration()
    nv = configuration.nv
    for rows, bounds in ((np.ones((2, nv)), np.ones(3)), (np.ones((2, nv + 1)), np.ones(2))):
        with pytest.raises(InvalidParameter, match="limit 'plain': rows of shape"):
            IKProblem([], [Plain(rows, bounds)]).assemble(configuration, 0.01, 1e-6)

    class Bounded(Plain):
        def compute_qp_bounds(self, configuration, dt):
            return -np.ones(nv - 1), np.ones(nv - 1)

    with pytest.raises(
        InvalidParameter,
        match=rf"limit 'plain': velocity bounds of shapes "
        rf"\({nv - 1},\) and \({nv - 1},\): expected \({nv},\) each",
    ):
        IKProblem([], [Bounded(np.ones((2, nv)), np.ones(2))]).assemble(configuration, 0.01, 0.0)

    class NanBound(Plain):
        def compute_qp_bounds(self, configuration, dt):
            lower = -np.ones(nv)
            lower[3] = np.nan
            return lower, np.full(nv, 10.0)

    with pytest.raises(InvalidParameter, match=r"velocity bounds contain NaN at joints \[3\]"):
        IKProblem([], [NanBound(np.ones((2, nv)), np.ones(2))]).assemble(configuration, 0.01, 0.0)

    class Scalar(Plain):  # a scalar bound applies to every joint, as numpy broadcasts it
        def compute_qp_bounds(self, configuration, dt):
            return -2.0, np.array([3.0])

    scalar = IKProblem([], [Scalar(np.ones((2, nv)), np.ones(2))])
    scalar.assemble(configuration, 0.01, 0.0)
    assert scalar.lb.tolist() == [-2.0] * nv and scalar.ub.tolist() == [3.0] * nv
    for bad in (np.zeros(nv + 1), np.zeros(nv - 1), np.zeros(nv, dtype=int), [0.0] * nv):
        with pytest.raises(InvalidParameter, match="check_and_clip: x = .* expected a writeable"):
            scalar.check_and_clip(bad, 1e-7)
    read_only = np.zeros(nv)
    read_only.flags.writeable = False
    with pytest.raises(InvalidParameter, match="check_and_clip"):
        scalar.check_and_clip(read_only, 1e-7)
    problem = IKProblem([], [Plain(np.ones((2, nv)).tolist(), [1.0, 2.0])])  # lists are fine
    problem.assemble(configuration, 0.01, 1e-6)
    assert problem.G.shape == (2, nv) and problem.h.tolist() == [1.0, 2.0]
    # a solver's answer of the wrong length is refused before the compiled check reads it
    from dualnav.kinematics.qp import _checked

    x, reason, _ = _checked(problem, "mine", np.zeros(nv + 1), "")
    assert x is None and reason == f"mine returned a solution of shape ({nv + 1},)"
    x, reason, active = _checked(problem, "mine", [0.0] * nv, "")  # a list is copied
    assert reason == "" and x.shape == (nv,)
    assert active == tuple(
        problem.names[i] for i in np.flatnonzero(problem.slacks(np.zeros(nv)) <= 1e-7)
    )


def test_a_solver_answer_of_the_wrong_length_is_refused_in_the_relaxed_problem_too(monkeypatch):
    # the relaxed solution is read by the compiled check like the first one: its length
    # is checked first (an odd backend output, forced here)
    from dualnav.kinematics import JointLimits, PostureTask, solve_ik
    from dualnav.kinematics.limits.limit import BarrierLimit
    from dualnav.kinematics.qp_backends import DaqpBackend

    class Soft(BarrierLimit):  # one soft row: the relaxed problem is tried
        name = "soft"

        def compute_margins(self, configuration):
            return np.ones(1)

        def compute_margin_jacobian(self, configuration):
            return np.ones((1, configuration.nv))

        def margin_names(self):
            return ("soft",)

    configuration = _sample_configuration()
    nv = configuration.nv
    monkeypatch.setattr(DaqpBackend, "run", lambda self, *args: (np.zeros(nv + 3), ""))
    limits = [JointLimits(configuration.model), Soft()]
    result = solve_ik(configuration, [PostureTask(configuration.q)], limits, 0.01)
    assert result.status == "zero" and np.all(result.velocity == 0.0)
    assert f"daqp returned a solution of shape ({nv + 3},)" in result.info.reason
    assert f"relaxed problem: daqp returned a solution of shape ({nv + 3},)" in result.info.reason


def test_a_custom_task_of_the_wrong_shape_is_refused_by_name_and_a_nan_target_is_not_lost():
    from dualnav.errors import InvalidParameter
    from dualnav.kinematics import IKProblem, Task

    class Mine(Task):
        def __init__(self, columns, target):
            super().__init__(3, 1.0)
            self.columns, self.target = columns, target

        def compute_error(self, configuration):
            return np.zeros(3)

        def compute_jacobian(self, configuration):
            jacobian = np.zeros((3, configuration.nv + self.columns))
            jacobian[0, 0] = 1.0
            return jacobian

        def compute_target_velocity(self, configuration):
            return self.target

    configuration = _sample_configuration()
    for columns, target in ((2, np.zeros(3)), (-1, np.zeros(3)), (0, np.zeros(4))):
        with pytest.raises(InvalidParameter, match="task Mine: Jacobian of shape"):
            IKProblem([Mine(columns, target)], []).assemble(configuration, 0.01, 1e-6)
    problem = IKProblem([Mine(0, np.array([0.0, np.nan, 0.0]))], [])  # on an all-zero row
    problem.assemble(configuration, 0.01, 1e-6)
    assert np.isnan(problem.c).all()  # as A^T W b gives it: the solve then fails, reported


def test_the_finger_law_without_the_array_checks_still_checks_index_and_shape():
    from dualnav.errors import InvalidParameter
    from dualnav.navigation import ConeSector, FingerNavigation3D, FingerParams

    cone = ConeSector(np.array([1.0, 0.0, 0.0]), 0.5, 0.01, 0.1)
    law = FingerNavigation3D(FingerParams(), [cone], [[0.05, 0.0, 0.0]])
    rows = [[0.05, 0.01, 0.0]]
    assert law.phi_and_gradient(0, rows)[0] == law.evaluate(0, rows).phi
    with pytest.raises(InvalidParameter, match="finger index"):
        law.phi_and_gradient(10**7, np.array(rows))
    with pytest.raises(InvalidParameter, match=r"positions have shape \(1, 2\)"):
        law.phi_and_gradient(0, [[0.05, 0.01]])


def test_an_overflowing_law_7_is_an_error_naming_the_agent_not_nan():
    from dualnav.errors import DualnavWarning, InvalidParameter
    from dualnav.navigation import NonholonomicNavigation, NonholonomicParams

    poses = [[0.0, 0.0, 0.0], [5.0, 5.0, 0.0], [1e-150, 0.0, 0.0]]  # agent 0 at its goal
    with pytest.warns(DualnavWarning, match="k = 1.5"):  # k < 2 and agents 1e-150 m apart:
        nav = NonholonomicNavigation(  # B^(-1/k) is beyond float range
            NonholonomicParams(k=1.5, eps_nh=1e-300, h=1e-300), poses, [None, None, None]
        )
    for call in (nav.control, nav.evaluate):
        with pytest.raises(InvalidParameter, match="agent 'agent 0': law \\(7\\)"):
            call(0, poses)
    with pytest.raises(InvalidParameter, match="overflows"):
        nav.controls(poses)


def test_a_formation_goal_of_a_non_finite_pose_is_refused():
    from dualnav.errors import InvalidParameter
    from dualnav.navigation import Formation

    formation = Formation.mirror_y_axis(0)
    assert np.isfinite(formation.goal([0.1, 0.2, 0.3])).all()
    with pytest.raises(InvalidParameter, match="expected 3 finite numbers"):
        formation.goal([np.inf, 0.0, 0.0])
