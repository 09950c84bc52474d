"""The QP built once and updated in place: batched kinematics, reuse, backends (issue 5)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers

sys.path.insert(0, str(Path(__file__).parent))

from test_kinematics import (  # noqa: E402
    ROBOT_CASES,
    finger_limits,
    inline_start,
    make_tasks,
)
from test_qp import INLINE_CASES, SOLVERS, make_stack  # noqa: E402

from dualnav.errors import InvalidParameter  # noqa: E402
from dualnav.kinematics import (  # noqa: E402
    Configuration,
    FingerConstraint,
    FingertipSet,
    FingertipTask,
    FingertipTask3D,
    FingertipTasks,
    JointLimits,
    PostureTask,
    build_ik,
    fingertip_jacobian,
    prepare_ik,
    solve_ik,
)
from dualnav.kinematics.qp_backends import QpsolversBackend  # noqa: E402
from dualnav.kinematics.tasks import HandFrameTask, HandFrameTaskGroup  # noqa: E402

DT = 0.01
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def random_configurations(model: pin.Model, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [
        pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
        for _ in range(count)
    ]


# ----------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_tracked_placements_and_frame_jacobians_are_pinocchios(case):
    model = case.model
    data = model.createData()
    configuration = Configuration(model)
    frames = [f.name for f in model.frames][1:]
    rows = configuration.track_frames(frames)
    for q in random_configurations(model, 5, seed=1):
        configuration.update(q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        positions, rotations = (
            configuration.tracked_positions(),
            configuration.tracked_rotations(rows),
        )
        for row, name in zip(rows, frames, strict=True):
            frame_id = model.getFrameId(name)
            assert np.array_equal(positions[row], data.oMf[frame_id].translation)
            assert np.array_equal(rotations[list(rows).index(row)], data.oMf[frame_id].rotation)
            expected = pin.getFrameJacobian(model, data, frame_id, LWA)
            assert np.array_equal(configuration.frame_jacobian(name), expected)


@pytest.mark.parametrize("copied", [False, True], ids=["view", "copy"])
@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_placements_are_pinocchios_frame_placements_at_every_update(case, copied, monkeypatch):
    """Every frame's [R column-major, p], as a view of data.oMf or (other layouts) a copy."""
    if copied:  # as if Pinocchio's SE3 had another memory layout
        monkeypatch.setattr("dualnav.kinematics.configuration.placement_view", lambda *a: None)
    model = case.model
    data = model.createData()
    configuration = Configuration(model)
    placements = configuration.placements()
    assert placements.shape == (model.nframes, 12) and not placements.flags.writeable
    view = configuration.data.oMf[model.nframes - 1].translation
    assert np.shares_memory(placements, view) != copied  # no copy where the layout allows
    for q in random_configurations(model, 4, seed=3):
        for update in (configuration.update, configuration.update_placements):
            update(q)
            pin.framesForwardKinematics(model, data, q)
            placements = configuration.placements()
            for frame in range(model.nframes):
                expected = data.oMf[frame]
                assert np.array_equal(placements[frame, :9].reshape(3, 3).T, expected.rotation)
                assert np.array_equal(placements[frame, 9:], expected.translation)


def test_configurations_solved_with_hand_frame_tasks_are_freed():
    """The QP cache holds problems weakly keyed on the configuration: nothing may pin it."""
    import gc
    import weakref

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    tasks, limits = stack.tasks, stack.limits
    assert any(isinstance(task, HandFrameTask) for task in tasks)
    refs = []
    for _ in range(3):
        configuration = Configuration(case.model, q=stack.configuration.q)
        solve_ik(configuration, tasks, limits, DT)
        refs.append(weakref.ref(configuration))
        del configuration
    gc.collect()
    assert [ref() for ref in refs] == [None, None, None]


def test_configuration_data_is_fixed_and_copies_keep_their_own_placements():
    import copy
    import pickle

    model = ROBOT_CASES[0].model
    q0, q1 = random_configurations(model, 2, seed=9)
    configuration = Configuration(model, q=q0)
    with pytest.raises(AttributeError):
        configuration.data = model.createData()  # type: ignore[misc]
    with pytest.raises(ValueError):
        configuration.placements().flags.writeable = True
    for twin in (copy.deepcopy(configuration), pickle.loads(pickle.dumps(configuration))):
        assert np.array_equal(twin.q, configuration.q)
        assert np.array_equal(twin.placements(), configuration.placements())
        twin.update(q1)
        assert np.array_equal(twin.placements(), Configuration(model, q=q1).placements())
        assert np.array_equal(configuration.placements(), Configuration(model, q=q0).placements())


def test_placements_view_keeps_its_data_alive():
    model = ROBOT_CASES[0].model
    configuration = Configuration(model, q=random_configurations(model, 1, seed=4)[0])
    placements = configuration.placements()
    expected = placements.copy()
    owner: object = placements  # the view's chain of bases ends at the Pinocchio data
    while not isinstance(owner, pin.Data):  # arrays' base, a memoryview's obj, ctypes' owner
        for attribute in ("base", "obj", "owner"):
            if getattr(owner, attribute, None) is not None:
                owner = getattr(owner, attribute)
                break
        else:
            raise AssertionError(f"the placements' view does not keep its data: {owner!r}")
    assert owner is configuration.data
    del configuration
    import gc

    gc.collect()
    Configuration(model)  # new data allocated where the old could have been
    assert np.array_equal(placements, expected)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_joint_jacobians_are_pinocchios_at_every_update_and_keep_their_data(case):
    """A read-only view of data.J, the same array after each update, valid after its owner."""
    import gc

    model = case.model
    data = model.createData()
    configuration = Configuration(model)
    jacobians = configuration.joint_jacobians()
    assert jacobians.shape == (6, model.nv) and not jacobians.flags.writeable
    assert np.shares_memory(jacobians, configuration.data.J)
    with pytest.raises(ValueError):
        jacobians.flags.writeable = True
    for q in random_configurations(model, 3, seed=5):
        configuration.update_placements(q)  # the Jacobians follow when asked
        pin.computeJointJacobians(model, data, q)
        assert configuration.joint_jacobians() is jacobians
        assert np.array_equal(jacobians, data.J)
    expected = jacobians.copy()
    del configuration
    gc.collect()
    Configuration(model).update(random_configurations(model, 1, seed=6)[0])
    assert np.array_equal(jacobians, expected)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_fingertip_states_are_the_same_from_copied_placements(case, monkeypatch):
    """The compiled readers give the same bits whichever way the placements were filled."""
    model = case.model
    hands = [hand.frame for hand in case.hands for _ in hand.tips]
    tips = [tip for hand in case.hands for tip in hand.tips]
    qs = random_configurations(model, 3, seed=5)
    results = []
    for copied in (False, True):
        if copied:
            monkeypatch.setattr("dualnav.kinematics.configuration.placement_view", lambda *a: None)
        configuration, batch = Configuration(model), FingertipSet(hands, tips)
        for q in qs:
            configuration.update(q)
            results.append((batch.positions(configuration).copy(), batch.jacobians(configuration)))
    for (p_view, j_view), (p_copy, j_copy) in zip(results[:3], results[3:], strict=True):
        assert np.array_equal(p_view, p_copy) and np.array_equal(j_view, j_copy)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_hand_frame_rows_are_the_map_times_pinocchios_frame_jacobian(case):
    """frame_map_rows, from the joint Jacobians, against M @ pin.getFrameJacobian (LWA)."""
    model = case.model
    data = model.createData()
    configuration = Configuration(model)
    tasks = [t for t in make_tasks(case, configuration) if isinstance(t, HandFrameTask)]
    group = HandFrameTaskGroup(tasks)
    for q in random_configurations(model, 4, seed=8):
        configuration.update(q)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        stacked, targets = group.compute_rows(configuration)
        first = 0
        for task in tasks:
            maps, target = task.compute_frame_rows(configuration)
            frame = model.getFrameId(task.hand_frame)
            expected = maps @ pin.getFrameJacobian(model, data, frame, LWA)
            alone, _ = task.compute_rows(configuration)
            scale = max(1.0, float(np.max(np.abs(expected))))
            np.testing.assert_allclose(alone, expected, rtol=0, atol=1e-14 * scale)
            assert np.array_equal(stacked[first : first + task.dimension], alone)
            assert np.array_equal(targets[first : first + task.dimension], target)
            first += task.dimension
        assert first == stacked.shape[0]


def test_hand_frame_task_map_of_the_wrong_shape_is_refused_by_name():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model)
    tasks = [t for t in make_tasks(case, configuration) if isinstance(t, HandFrameTask)]

    class Broken(type(tasks[0])):  # type: ignore[misc]
        def compute_frame_rows(self, configuration):
            rows, target = super().compute_frame_rows(configuration)
            return rows[:, :5], target

    broken = tasks[0]
    broken.__class__ = Broken
    for evaluate in (broken.compute_rows, HandFrameTaskGroup(tasks).compute_rows):
        with pytest.raises(InvalidParameter, match=r"Broken.*shape \(3, 5\).*expected \(3, 6\)"):
            evaluate(configuration)


def test_frame_views_by_name_index_and_numpy_index_are_pinocchios_at_every_update():
    case = ROBOT_CASES[0]
    model = case.model
    data = model.createData()
    configuration = Configuration(model)
    name = model.frames[5].name
    keys = (name, 5, np.int64(5), name, 5)  # the second lookups come from the cache
    for q in random_configurations(model, 3, seed=2):
        for update in (configuration.update, configuration.update_placements):
            update(q)
            pin.framesForwardKinematics(model, data, q)
            for key in keys:
                position, rotation = configuration.frame_views(key)
                assert np.array_equal(position, data.oMf[5].translation)
                assert np.array_equal(rotation, data.oMf[5].rotation)
    with pytest.raises(Exception) as cached:
        configuration.frame_views(5.0)  # not taken for frame 5 (5.0 == 5 as a dict key)
    with pytest.raises(Exception) as fresh:
        Configuration(model).frame_views(5.0)
    assert type(cached.value) is type(fresh.value)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_batched_fingertip_jacobians_equal_the_frame_by_frame_formula(case):
    """(J_O - [p_j]x J_w)(S_j - S_H) is the §D.1 formula, also when H is not an ancestor."""
    model = case.model
    hands = [hand.frame for hand in case.hands for _ in hand.tips]
    tips = [tip for hand in case.hands for tip in hand.tips]
    if len(case.hands) == 2:  # each hand with the other hand's first tip: not its ancestor
        hands += [case.hands[1].frame, case.hands[0].frame]
        tips += [case.hands[0].tips[0], case.hands[1].tips[0]]
    batch = FingertipSet(hands, tips)
    configuration = Configuration(model)
    for q in random_configurations(model, 5, seed=2):
        configuration.update(q)
        jacobians = batch.jacobians(configuration)
        for k, (hand, tip) in enumerate(zip(hands, tips, strict=True)):
            rotation = configuration.get_frame_rotation(hand)
            offset = configuration.get_frame_position(tip) - configuration.get_frame_position(hand)
            j_hand = configuration.get_frame_jacobian(hand)
            j_tip = configuration.get_frame_jacobian(tip)
            skew = pin.skew(offset)
            expected = rotation.T @ (j_tip[:3] - j_hand[:3] + skew @ j_hand[3:])
            assert np.max(np.abs(jacobians[k] - expected)) < 1e-12


def test_values_are_cached_per_configuration_state_and_refreshed_by_an_update():
    case = INLINE_CASES[0]
    limit = finger_limits(case)
    first = Configuration(case.model, q=inline_start(case.model))
    second = Configuration(case.model, q=random_configurations(case.model, 1, seed=3)[0])
    a = limit.compute_margins(first)
    b = limit.compute_margins(second)  # evaluated in between: must not replace a's value
    assert not np.allclose(a, b)
    assert np.array_equal(limit.compute_margins(first), a)
    q = first.q.copy()
    q[case.model.joints[case.model.getJointId("left_f0_j2")].idx_q] += 0.1
    first.update(q)
    assert not np.array_equal(limit.compute_margins(first), a)
    assert np.array_equal(
        limit.compute_margins(first),
        FingerConstraint(limit.fingertips, alpha=limit.alpha).compute_margins(
            Configuration(case.model, q=q)
        ),
    )


def test_set_margins_are_the_distances_to_the_sector_bounds():
    case = INLINE_CASES[0]
    limit = finger_limits(case)
    configuration = Configuration(case.model, q=inline_start(case.model))
    margins = limit.compute_set_margins(configuration)
    positions = limit.compute_positions(configuration)[:, :2]
    for tip, margin, (x, y) in zip(limit.fingertips, margins, positions, strict=True):
        rho = np.hypot(x, y)
        theta = np.angle(np.exp(1j * (np.arctan2(y, x) - tip.center)))
        assert np.allclose(
            margin, [tip.d_max - rho, rho - tip.d_min, tip.half_angle - abs(theta)], atol=1e-12
        )


# ----------------------------------------------------------------------------- tasks
@pytest.mark.parametrize("case", INLINE_CASES, ids=[c.name for c in INLINE_CASES])
def test_per_finger_tasks_and_one_batched_task_give_the_same_qp(case):
    q = inline_start(case.model)
    stack = make_stack(case, q)
    rng = np.random.default_rng(4)
    velocities = rng.uniform(-2e-3, 2e-3, (len(stack.tips), 2))
    for tip, velocity in zip(stack.tips, velocities, strict=True):
        tip.set_target_velocity(velocity)
    batched = FingertipTasks(
        [t.hand_frame for t in stack.tips],
        [t.tip_frame for t in stack.tips],
        np.array([t.basis for t in stack.tips]),
        np.concatenate([t.cost for t in stack.tips]),
        gain=0.0,
    )
    batched.set_target_velocities(np.column_stack([velocities, np.zeros(len(stack.tips))]))
    tasks_one = stack.twists + stack.holds + [batched]
    configuration = stack.configuration
    per_finger = build_ik(configuration, stack.tasks, stack.limits, DT)
    one = build_ik(configuration, tasks_one, stack.limits, DT)
    assert np.allclose(per_finger.P, one.P, atol=1e-12) and np.allclose(per_finger.q, one.q)
    velocity_a = solve_ik(configuration, stack.tasks, stack.limits, DT).velocity
    velocity_b = solve_ik(configuration, tasks_one, stack.limits, DT).velocity
    assert np.allclose(velocity_a, velocity_b, atol=1e-9)
    assert np.allclose(
        batched.compute_jacobian(configuration),
        np.vstack([t.compute_jacobian(configuration) for t in stack.tips]),
    )


def test_a_3d_fingertip_task_is_the_relative_fingertip_jacobian():
    case = next(c for c in ROBOT_CASES if c.name == "inline-3d")
    configuration = Configuration(case.model, q=inline_start(case.model))
    task = FingertipTask3D("left_hand", "left_f1_tip", cost=2.0)
    assert np.array_equal(
        task.compute_jacobian(configuration),
        fingertip_jacobian(configuration, "left_hand", "left_f1_tip"),
    )
    task.set_feedforward(np.array([1e-3, -2e-3, 3e-3]))
    assert np.array_equal(task.compute_target_velocity(configuration), [1e-3, -2e-3, 3e-3])


def test_a_normal_reference_pulls_only_the_normal_row():
    case = INLINE_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    hand = case.hands[0]
    task = FingertipTask(
        hand.frame, hand.tips[0], hand.plane_x, hand.plane_y, normal_reference=0.002, gain=3.0
    )
    normal = task.compute_value(configuration)[2]
    assert np.allclose(task.compute_error(configuration), [0.0, 0.0, normal - 0.002])
    assert np.allclose(
        task.compute_target_velocity(configuration), [0.0, 0.0, -3.0 * (normal - 0.002)]
    )


# ----------------------------------------------------------------------------- reuse
def test_the_problem_and_solver_are_built_once_and_reused():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    problem, backend = prepare_ik(configuration, stack.tasks, stack.limits)
    structure = None
    for _ in range(5):
        result = solve_ik(configuration, stack.tasks, stack.limits, DT)
        configuration.update(result.q_next)
        again, backend_again = prepare_ik(configuration, stack.tasks, stack.limits)
        assert again is problem and backend_again is backend
        assert structure in (None, problem.structure)
        structure = problem.structure
    other, _ = prepare_ik(configuration, list(stack.tasks), [stack.limits[0]])
    assert other is not problem  # another list of limits: another problem


def test_solve_ik_results_equal_the_constructors_objects():
    """solve_ik builds its result without the constructors' checks: the same objects."""
    import dataclasses

    from dualnav.kinematics import IKInfo, IKResult

    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    result = solve_ik(stack.configuration, stack.tasks, stack.limits, DT)
    info = result.info
    assert type(result) is IKResult and type(info) is IKInfo
    assert list(vars(info)) == [f.name for f in dataclasses.fields(IKInfo)]
    assert list(vars(result)) == [f.name for f in dataclasses.fields(IKResult)]
    rebuilt = IKResult(
        result.velocity, result.status, IKInfo(**dataclasses.asdict(info)), result.q_next
    )
    assert repr(rebuilt) == repr(result)
    assert rebuilt.info == info and rebuilt.status == result.status
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.status = "zero"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.scale = 0.0  # type: ignore[misc]


def test_a_changed_row_count_rebuilds_the_structure_and_still_solves():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    limit = stack.limits[1]
    kept = [None]  # all rows, then the first 3 (patched on the instance before the first
    # solve: the QP evaluates it through its Python methods, not its compiled term)
    original = limit.compute_qp_inequalities
    limit.compute_qp_inequalities = lambda c, dt: tuple(a[: kept[0]] for a in original(c, dt))
    limit.row_names = lambda: limit.margin_names()[: kept[0]]
    try:
        solve_ik(configuration, stack.tasks, stack.limits, DT)
        problem, _ = prepare_ik(configuration, stack.tasks, stack.limits)
        structure, rows = problem.structure, problem.h.size
        kept[0] = 3
        result = solve_ik(configuration, stack.tasks, stack.limits, DT)
    finally:
        del limit.compute_qp_inequalities, limit.row_names
    assert problem.structure != structure and problem.h.size == rows - 9
    assert result.status == "optimal" and np.all(np.isfinite(result.velocity))


def test_build_ik_returns_copies_that_later_ticks_do_not_overwrite():
    case = INLINE_CASES[0]
    stack = make_stack(case, inline_start(case.model))
    configuration = stack.configuration
    problem = build_ik(configuration, stack.tasks, stack.limits, DT)
    P, h = problem.P.copy(), problem.h.copy()
    stack.twists[0].set_unicycle_command(0.3, 1.0)
    configuration.update(solve_ik(configuration, stack.tasks, stack.limits, DT).q_next)
    solve_ik(configuration, stack.tasks, stack.limits, DT)
    assert np.array_equal(problem.P, P) and np.array_equal(problem.h, h)


# ----------------------------------------------------------------------------- backends
@pytest.mark.parametrize("solver", SOLVERS)
def test_every_persistent_backend_agrees_with_qpsolvers_along_a_closed_loop(solver):
    """Warm starts and in-place updates give the one-shot solution (same options)."""
    case = INLINE_CASES[0]
    stack = make_stack(
        case,
        inline_start(case.model),
        posture_reference=inline_start(case.model) + 0.3,
        posture_cost=1e-2,
    )
    configuration = stack.configuration
    rng = np.random.default_rng(5)
    problem, backend = prepare_ik(configuration, stack.tasks, stack.limits, solver)
    reference = QpsolversBackend(solver, backend.options)
    worst = 0.0
    for tick in range(30):
        if tick % 10 == 0:
            for twist in stack.twists:
                twist.set_unicycle_command(rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0))
            for tip in stack.tips:
                tip.set_target_velocity(rng.normal(size=2) * 0.05)
        result = solve_ik(configuration, stack.tasks, stack.limits, DT, solver=solver)
        assert result.status == "optimal"
        x_ref, reason = reference.solve(
            problem.P, problem.c, problem.G, problem.h, problem.lb, problem.ub, problem.structure
        )
        assert x_ref is not None, reason
        scale = max(1.0, float(np.max(np.abs(x_ref))))
        tracked = np.clip(x_ref, problem.lb, problem.ub) * result.info.scale
        worst = max(worst, float(np.max(np.abs(result.velocity - tracked))) / scale)
        configuration.update(result.q_next)
    assert worst <= (1e-6 if solver != "proxqp" else 1e-3)  # proxqp: its eps on the residual


def test_an_unknown_solver_lists_the_installed_ones_before_any_work():
    case = INLINE_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    with pytest.raises(Exception, match="installed solvers: " + ", ".join(SOLVERS)):
        prepare_ik(
            configuration, [PostureTask(configuration.q)], [JointLimits(case.model)], "cplex"
        )
    assert set(SOLVERS) == set(qpsolvers.available_solvers)


def test_compiled_slacks_and_clip_are_numpys_formulas():
    from dualnav.kinematics.qp_problem import slacks_and_clip

    rng = np.random.default_rng(11)
    for _ in range(300):
        n, m = int(rng.integers(1, 12)), int(rng.integers(0, 6))
        x = rng.normal(size=n)
        lb, ub = -np.abs(rng.normal(size=n)), np.abs(rng.normal(size=n))
        lb[rng.random(n) < 0.2], ub[rng.random(n) < 0.2] = -np.inf, np.inf
        ties = rng.random(n) < 0.2  # on a bound, with either sign of zero
        x[ties] = np.where(rng.random(ties.sum()) < 0.5, 0.0, -0.0)
        lb[ties] = np.where(rng.random(ties.sum()) < 0.5, 0.0, -0.0)
        ub[ties] = np.abs(ub[ties])
        G, h = rng.normal(size=(m, n)), rng.normal(size=m)
        expected = np.concatenate([x - lb, ub - x, h - G @ x])
        clipped = np.minimum(np.maximum(x, lb), ub)
        out = np.empty(2 * n + m)
        violation, active = slacks_and_clip(x, lb, ub, G, h, 1e-7, out)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-14)
        assert violation == pytest.approx(max(0.0, -expected.min()), abs=1e-14)
        assert active == np.count_nonzero(out <= 1e-7) >= ties.sum()  # ties: slack 0
        assert x.tobytes() == clipped.tobytes()  # bit for bit, signed zeros included
    x = np.array([0.0, np.nan])
    # NaN bounds (refused by IKProblem, but the kernel keeps numpy's meaning): NaN out
    for lower, upper in ((np.nan, 1.0), (-1.0, np.nan), (np.nan, np.nan)):
        y = np.array([0.5, -3.0, 3.0])
        lb, ub = np.array([lower, -1.0, -1.0]), np.array([upper, 1.0, 1.0])
        expected = np.minimum(np.maximum(y, lb), ub)
        slacks_and_clip(y, lb, ub, np.zeros((0, 3)), np.zeros(0), 1e-7, np.empty(6))
        np.testing.assert_array_equal(y, expected)
    empty = (np.zeros((0, 2)), np.zeros(0))
    out = np.empty(4)
    assert slacks_and_clip(x, -np.ones(2), np.ones(2), *empty, 1e-7, out) == (np.inf, 0)
    assert np.isnan(x[1])  # not clipped
    np.testing.assert_array_equal(out, [1.0, np.nan, 1.0, np.nan])  # the slacks, as numpy's


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c.name for c in ROBOT_CASES])
def test_integrate_is_pinocchios_bit_for_bit(case):
    """One-coordinate joints: q + v dt without Pinocchio's call; others through it."""
    model = case.model
    rng = np.random.default_rng(4)
    configuration = Configuration(model)
    for q in random_configurations(model, 20, seed=9):
        configuration.update(q)
        velocity = rng.normal(size=model.nv) * rng.choice([1e-9, 1e-2, 3.0])
        for dt in (1e-3, 0.01, 0.0123):
            expected = pin.integrate(model, q, velocity * dt)
            assert np.array_equal(configuration.integrate(velocity, dt), expected)
