"""Configuration, agent states, tasks and limits of dualnav.kinematics (EQUATIONS.md §D)."""

from __future__ import annotations

import itertools
import sys
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import central_difference  # noqa: E402

from dualnav.errors import FrameNotFound, InvalidParameter  # noqa: E402
from dualnav.kinematics import (  # noqa: E402
    Configuration,
    FingerConstraint,
    FingertipCone,
    FingertipSector,
    FingertipSpacing,
    FingertipTask,
    FingertipTask3D,
    HandSeparation,
    JointLimits,
    PlanarTwistTask,
    PlaneHoldTask,
    PostureTask,
    Task,
    cone_sector_constraints,
    finger_plane_jacobian,
    finger_plane_position,
    fingertip_jacobian,
    fingertip_position,
    hand_state,
    hand_state_jacobian,
    out_of_plane_jacobian,
    out_of_plane_state,
    planar_sector_constraints,
    plane_normal_in_hand,
    safety_offsets,
)
from dualnav.robot_models.description import WorkPlane  # noqa: E402

N_CONFIGURATIONS = 20
FINGER_CENTERS = (0.4, -0.4)  # sector centres [rad] of the inline hands' two fingers
SECTOR = {"half_angle": np.radians(15.0), "d_min": 0.01, "d_max": 0.02}
X_AXIS, Y_AXIS, Z_AXIS = np.eye(3)
START_BEARING = 0.05  # start bearing of each finger relative to its sector centre [rad]
ARM_AXES = ("0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "1 0 0")
ARM_OFFSETS = ("0 0 0.1", "0 0 0.1", "0.15 0 0", "0 0 0.05", "0.15 0 0", "0 0 0.05", "0.05 0 0")


# ----------------------------------------------------------------------------- test robots
def _link(name: str) -> str:
    return (
        f'<link name="{name}"><inertial><mass value="0.1"/><origin xyz="0 0 0"/>'
        '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>'
    )


def _joint(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 0 1", lim=(-2.5, 2.5)):
    text = f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
    text += f'<origin xyz="{xyz}" rpy="{rpy}"/>'
    if kind == "revolute":
        text += f'<axis xyz="{axis}"/><limit lower="{lim[0]}" upper="{lim[1]}" '
        text += 'effort="10" velocity="2.0"/>'
    return text + "</joint>"


def dual_arm_urdf(finger_model: str = "planar") -> str:
    """Two 7-DoF arms, each with a hand and two 2-joint fingers (planar or 3-D)."""
    parts = ['<robot name="inline_dual_arm">', _link("base")]
    for side, y in (("left", 0.3), ("right", -0.3)):
        parent = "base"
        for k, (axis, xyz) in enumerate(zip(ARM_AXES, ARM_OFFSETS, strict=True)):
            child = f"{side}_link{k + 1}"
            xyz = f"0 {y} 0.1" if k == 0 else xyz
            lim = (-1.2, 1.2) if k % 2 else (-2.5, 2.5)
            parts += [
                _link(child),
                _joint(f"{side}_j{k + 1}", "revolute", parent, child, xyz=xyz, axis=axis, lim=lim),
            ]
            parent = child
        parts += [
            _link(f"{side}_hand"),
            _joint(f"{side}_wrist", "fixed", parent, f"{side}_hand", xyz="0.05 0 0"),
        ]
        for f, center in enumerate(FINGER_CENTERS):
            base = f"{side}_hand"
            axis2 = "0 0 1" if finger_model == "planar" else "0 1 0"
            for k, (axis, xyz, lim) in enumerate(
                (("0 0 1", "0 0 0", (-0.8, 0.8)), (axis2, "0.012 0 0", (0.2, 2.6)))
            ):
                child = f"{side}_f{f}_l{k + 1}"
                parts += [
                    _link(child),
                    _joint(
                        f"{side}_f{f}_j{k + 1}",
                        "revolute",
                        base,
                        child,
                        xyz=xyz,
                        rpy=f"0 0 {center if k == 0 else 0}",
                        axis=axis,
                        lim=lim,
                    ),
                ]
                base = child
            parts += [
                _link(f"{side}_f{f}_tip"),
                _joint(f"{side}_f{f}_tipj", "fixed", base, f"{side}_f{f}_tip", xyz="0.010 0 0"),
            ]
    return "\n".join(parts + ["</robot>"])


@dataclass(frozen=True)
class HandCase:
    frame: str
    heading_axis: np.ndarray
    tips: tuple[str, ...]
    plane_x: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    plane_y: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))


@dataclass(frozen=True)
class RobotCase:
    """A robot to test on: how to build it, its hands and fingertips, its start posture."""

    name: str
    build: object  # () -> pin.Model
    hands: tuple[HandCase, ...]
    finger_model: str = "planar"
    start: object = None  # (model) -> q, a posture inside every limit and sector

    @property
    def model(self) -> pin.Model:
        return _build(self.name)

    def random_q(self, rng: np.random.Generator, spread: float = 1.0) -> np.ndarray:
        model = self.model
        q0 = self.start(model) if self.start else pin.neutral(model)
        q = pin.integrate(model, q0, spread * rng.uniform(-1.0, 1.0, model.nv))
        bounded = np.isfinite(model.lowerPositionLimit) & (np.abs(model.lowerPositionLimit) < 1e30)
        return np.where(bounded, np.clip(q, model.lowerPositionLimit, model.upperPositionLimit), q)


def inline_start(model: pin.Model) -> np.ndarray:
    """Arms bent so the hands are level, fingers inside their sectors (bearing at centre)."""
    q = pin.neutral(model)
    for side in ("left", "right"):
        for k, value in enumerate((0.0, 0.4, 0.0, -0.8, 0.0, 0.4, 0.0)):
            q[model.joints[model.getJointId(f"{side}_j{k + 1}")].idx_q] = value
        for f in range(2):
            j2 = 1.5
            offset = np.arctan2(0.010 * np.sin(j2), 0.012 + 0.010 * np.cos(j2))
            q[model.joints[model.getJointId(f"{side}_f{f}_j1")].idx_q] = START_BEARING - offset
            q[model.joints[model.getJointId(f"{side}_f{f}_j2")].idx_q] = j2
    return q


def _inline_hands() -> tuple[HandCase, ...]:
    x = np.array([1.0, 0.0, 0.0])
    sides = ("left", "right")
    return tuple(HandCase(f"{s}_hand", x, (f"{s}_f0_tip", f"{s}_f1_tip")) for s in sides)


ROBOT_CASES = [
    RobotCase(
        "inline-planar",
        lambda: pin.buildModelFromXML(dual_arm_urdf("planar")),
        _inline_hands(),
        "planar",
        inline_start,
    ),
    RobotCase(
        "inline-3d",
        lambda: pin.buildModelFromXML(dual_arm_urdf("3d")),
        _inline_hands(),
        "3d",
        inline_start,
    ),
    # the sample models' end links lie along z of their parent: finger plane (x, z)
    RobotCase(
        "sample-manipulator",
        pin.buildSampleModelManipulator,
        (HandCase("elbow_body", X_AXIS, ("effector_body",), X_AXIS, Z_AXIS),),
    ),
    RobotCase(
        "sample-humanoid",
        pin.buildSampleModelHumanoid,
        (
            HandCase("rarm_elbow_body", Y_AXIS, ("rarm_effector_body",), X_AXIS, Z_AXIS),
            HandCase("larm_elbow_body", Y_AXIS, ("larm_effector_body",), X_AXIS, Z_AXIS),
        ),
    ),
]
CASE_IDS = [case.name for case in ROBOT_CASES]


@cache
def _build(name: str) -> pin.Model:
    return next(case for case in ROBOT_CASES if case.name == name).build()


def work_plane(configuration: Configuration, hand: HandCase) -> WorkPlane:
    return WorkPlane(origin=configuration.get_frame_position(hand.frame) - [0.0, 0.0, 0.1])


def check_jacobian(model, q, quantity, jacobian, wrap=(), context=""):
    """Central differences through pin.integrate; rows in ``wrap`` are angles."""
    jacobian = np.asarray(jacobian)
    assert np.all(np.isfinite(jacobian)), f"NaN in Jacobian {context}"
    center = np.asarray(quantity(q))

    def relative(dv):
        value = np.asarray(quantity(pin.integrate(model, q, dv))) - center
        for row in wrap:
            value[row] = (value[row] + np.pi) % (2 * np.pi) - np.pi
        return value

    numeric = central_difference(relative, np.zeros(model.nv), step=1e-6)
    numeric = numeric.reshape(jacobian.shape)
    error = float(np.max(np.abs(jacobian - numeric)))
    scale = float(np.max(np.abs(numeric)))
    assert error <= 1e-7 + 1e-6 * scale and error <= 1e-5, (
        f"Jacobian mismatch {context}: max error {error:.3g} (scale {scale:.3g})"
    )
    return error


def configurations(case: RobotCase, seed: int = 0, spread: float = 1.0):
    rng = np.random.default_rng(seed)
    return [case.random_q(rng, spread) for _ in range(N_CONFIGURATIONS)]


def evaluator(case: RobotCase, function):
    scratch = Configuration(case.model)

    def quantity(q):
        scratch.update(q)
        return function(scratch)

    return quantity


# ----------------------------------------------------------------------------- Configuration
def test_configuration_keeps_q_read_only_and_owns_its_data():
    model = pin.buildSampleModelManipulator()
    data = model.createData()
    configuration = Configuration(model, data, pin.neutral(model))
    assert configuration.data is not data
    with pytest.raises(ValueError):
        configuration.q[0] = 1.0


def test_a_missing_frame_lists_the_existing_ones():
    configuration = Configuration(pin.buildSampleModelManipulator())
    with pytest.raises(FrameNotFound) as error:
        configuration.get_frame_jacobian("left_hand")
    assert str(error.value).startswith(
        "frame 'left_hand' not found in the model; existing frames: universe, "
        "shoulder1_joint, shoulder1_body,"
    )


def test_a_wrong_q_is_refused_with_its_shape():
    configuration = Configuration(pin.buildSampleModelManipulator())
    with pytest.raises(InvalidParameter, match=r"q has shape \(3,\)"):
        configuration.update(np.zeros(3))


@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_frame_jacobian_is_world_aligned_linear_then_angular(case):
    configuration = Configuration(case.model)
    frame = case.hands[0].frame
    for q in configurations(case)[:5]:
        configuration.update(q)
        jacobian = configuration.get_frame_jacobian(frame)
        rotation = configuration.get_frame_rotation(frame)
        check_jacobian(
            case.model,
            q,
            evaluator(case, lambda c: c.get_frame_position(frame)),
            jacobian[:3],
            context="linear",
        )

        def rotation_change(c, rotation=rotation):
            return pin.log3(c.get_frame_rotation(frame) @ rotation.T)

        check_jacobian(
            case.model, q, evaluator(case, rotation_change), jacobian[3:], context="angular"
        )


def test_integrate_is_pin_integrate_and_leaves_q_unchanged():
    model = pin.buildSampleModelHumanoid()
    configuration = Configuration(model)
    velocity = np.random.default_rng(1).normal(size=model.nv)
    q_before = configuration.q.copy()
    q_next = configuration.integrate(velocity, 0.01)
    assert np.array_equal(q_next, pin.integrate(model, q_before, velocity * 0.01))
    assert np.array_equal(configuration.q, q_before)


# ----------------------------------------------------------------------------- agent states
@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_hand_state_jacobian_matches_finite_differences(case):
    configuration = Configuration(case.model)
    checked = 0
    for q in configurations(case, seed=2):
        configuration.update(q)
        for hand in case.hands:
            plane = work_plane(configuration, hand)
            axis = configuration.get_frame_rotation(hand.frame) @ hand.heading_axis
            if np.hypot(axis[0], axis[1]) < 0.1:  # theta ill-conditioned: not a sample
                continue
            jacobian = hand_state_jacobian(configuration, hand.frame, hand.heading_axis, plane)
            check_jacobian(
                case.model,
                q,
                evaluator(
                    case, lambda c, h=hand, p=plane: hand_state(c, h.frame, h.heading_axis, p)
                ),
                jacobian,
                wrap=(2,),
                context=f"{case.name} {hand.frame}",
            )
            checked += 1
    assert checked >= N_CONFIGURATIONS


@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_height_and_tilt_jacobian_matches_finite_differences(case):
    configuration = Configuration(case.model)
    rng = np.random.default_rng(3)
    for q in configurations(case, seed=3):
        configuration.update(q)
        for hand in case.hands:
            plane = work_plane(configuration, hand)
            reference = rng.normal(size=3)
            jacobian = out_of_plane_jacobian(configuration, hand.frame, plane, reference)
            check_jacobian(
                case.model,
                q,
                evaluator(
                    case,
                    lambda c, h=hand, p=plane, r=reference: out_of_plane_state(c, h.frame, p, r),
                ),
                jacobian,
                context=f"{case.name} {hand.frame}",
            )


def test_tilt_is_zero_at_the_reference_and_ignores_the_heading():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    plane = work_plane(configuration, case.hands[0])
    reference = plane_normal_in_hand(configuration, "left_hand", plane)
    state = out_of_plane_state(configuration, "left_hand", plane, reference)
    assert np.allclose(state, [0.1, 0.0, 0.0], atol=1e-12)
    q = configuration.q.copy()
    q[case.model.joints[case.model.getJointId("left_j1")].idx_q] += 0.7  # a turn about z
    configuration.update(q)
    assert np.allclose(
        out_of_plane_state(configuration, "left_hand", plane, reference)[1:], 0.0, atol=1e-12
    )


def test_a_heading_axis_normal_to_the_plane_is_refused():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    plane = work_plane(configuration, case.hands[0])
    normal_in_hand = plane_normal_in_hand(configuration, "left_hand", plane)
    with pytest.raises(InvalidParameter, match="heading axis of 'left_hand' is normal"):
        hand_state_jacobian(configuration, "left_hand", normal_in_hand, plane)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_fingertip_jacobians_match_finite_differences(case):
    configuration = Configuration(case.model)
    for q in configurations(case, seed=4):
        configuration.update(q)
        for hand in case.hands:
            for tip in hand.tips:
                check_jacobian(
                    case.model,
                    q,
                    evaluator(case, lambda c, h=hand.frame, t=tip: fingertip_position(c, h, t)),
                    fingertip_jacobian(configuration, hand.frame, tip),
                    context=tip,
                )
                check_jacobian(
                    case.model,
                    q,
                    evaluator(
                        case,
                        lambda c, h=hand, t=tip: finger_plane_position(
                            c, h.frame, t, h.plane_x, h.plane_y
                        ),
                    ),
                    finger_plane_jacobian(
                        configuration, hand.frame, tip, hand.plane_x, hand.plane_y
                    ),
                    context=tip,
                )


def test_arm_joints_drop_out_of_the_fingertip_jacobian():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model)
    arm = [case.model.joints[case.model.getJointId(f"left_j{k}")].idx_v for k in range(1, 8)]
    for q in configurations(case, seed=5):
        configuration.update(q)
        jacobian = fingertip_jacobian(configuration, "left_hand", "left_f0_tip")
        assert np.max(np.abs(jacobian[:, arm])) < 1e-14
        assert np.max(np.abs(jacobian[2])) < 1e-14  # planar finger: no normal motion


# ----------------------------------------------------------------------------- tasks
def make_tasks(case: RobotCase, configuration: Configuration) -> list[Task]:
    reference = pin.integrate(case.model, configuration.q, np.full(case.model.nv, 0.3))
    tasks: list[Task] = [PostureTask(reference)]
    for hand in case.hands:
        plane = work_plane(configuration, hand)
        tasks.append(PlanarTwistTask(hand.frame, hand.heading_axis, plane))
        tasks.append(PlaneHoldTask.from_configuration(configuration, hand.frame, plane, gain=2.0))
        for tip in hand.tips:
            tasks.append(
                FingertipTask(
                    hand.frame, tip, hand.plane_x, hand.plane_y, normal_reference=0.001, gain=3.0
                )
            )
            tasks.append(FingertipTask3D(hand.frame, tip))
    return tasks


def task_quantity(task: Task, configuration: Configuration) -> np.ndarray:
    if isinstance(task, (PostureTask, PlaneHoldTask)):
        return task.compute_error(configuration)
    return task.compute_value(configuration)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_every_task_jacobian_matches_finite_differences(case):
    configuration = Configuration(case.model, q=case.random_q(np.random.default_rng(6), 0.2))
    tasks = make_tasks(case, configuration)
    kinds = set()
    for q in configurations(case, seed=6, spread=0.3):
        configuration.update(q)
        for task in tasks:
            wrap = (2,) if isinstance(task, PlanarTwistTask) else ()
            check_jacobian(
                case.model,
                q,
                evaluator(case, lambda c, t=task: task_quantity(t, c)),
                task.compute_jacobian(configuration),
                wrap=wrap,
                context=repr(task),
            )
            kinds.add(type(task))
    assert kinds == {PostureTask, PlanarTwistTask, PlaneHoldTask, FingertipTask, FingertipTask3D}


@pytest.mark.parametrize("task_index", range(5))
def test_every_task_gives_a_symmetric_psd_cost_and_its_target(task_index):
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    task = make_tasks(case, configuration)[task_index]
    H, c = task.compute_qp_objective(configuration)
    J = task.compute_jacobian(configuration)
    target = task.compute_target_velocity(configuration)
    assert H.shape == (case.model.nv, case.model.nv) and c.shape == (case.model.nv,)
    assert np.allclose(H, H.T) and np.min(np.linalg.eigvalsh(H)) > -1e-12
    assert np.allclose(c, -(J.T * task.cost) @ target)
    assert np.allclose(target, task.feedforward - task.gain * task.compute_error(configuration))


def test_planar_twist_target_is_the_unicycle_velocity_at_the_measured_heading():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    hand = case.hands[0]
    task = PlanarTwistTask(hand.frame, hand.heading_axis, work_plane(configuration, hand))
    task.set_unicycle_command(0.3, -0.2)
    theta = task.compute_value(configuration)[2]
    assert np.allclose(
        task.compute_target_velocity(configuration),
        [0.3 * np.cos(theta), 0.3 * np.sin(theta), -0.2],
    )


# ----------------------------------------------------------------------------- constraints
def test_sector_function_gradients_match_finite_differences():
    rng = np.random.default_rng(7)
    for _ in range(50):
        p2 = rng.uniform(-0.03, 0.03, 2)
        p3 = rng.uniform(-0.03, 0.03, 3)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        for variant in ("abs", "signed"):
            values, gradients = planar_sector_constraints(p2, 0.3, 0.4, 0.01, 0.02, variant)
            numeric = central_difference(
                lambda p, v=variant: planar_sector_constraints(p, 0.3, 0.4, 0.01, 0.02, v)[0],
                p2,
                step=1e-8,
            )
            assert np.allclose(gradients, numeric, rtol=1e-5, atol=1e-6)
        values, gradients = cone_sector_constraints(p3, n, 0.4, 0.01, 0.02)
        numeric = central_difference(
            lambda p, n=n: cone_sector_constraints(p, n, 0.4, 0.01, 0.02)[0], p3, step=1e-8
        )
        assert np.allclose(gradients, numeric, rtol=1e-5, atol=1e-6)


def test_the_cone_on_the_finger_plane_is_the_planar_abs_sector():
    rng = np.random.default_rng(8)
    center = 0.7
    n = np.array([np.cos(center), np.sin(center), 0.0])
    for _ in range(50):
        p = rng.uniform(-0.03, 0.03, 2)
        planar = planar_sector_constraints(p, center, 0.4, 0.01, 0.02, "abs")
        cone = cone_sector_constraints(np.append(p, 0.0), n, 0.4, 0.01, 0.02)
        assert np.allclose(planar[0], cone[0], atol=1e-14)
        assert np.allclose(planar[1], cone[1][:, :2], rtol=1e-9, atol=1e-12)


def test_the_cone_gradient_is_finite_and_exact_on_the_axis():
    n = np.array([0.0, 0.6, 0.8])
    position = 0.015 * n
    values, gradients = cone_sector_constraints(position, n, 0.4, 0.01, 0.02)
    assert np.all(np.isfinite(gradients)) and np.allclose(gradients[2], 0.0)
    numeric = central_difference(
        lambda p: cone_sector_constraints(p, n, 0.4, 0.01, 0.02)[0], position, step=1e-7
    )
    assert np.allclose(gradients, numeric, atol=1e-6)


def finger_limits(case: RobotCase, alpha: float = 0.5, start=None) -> FingerConstraint:
    """Sectors of the inline hands; 3-D cones point 0.05 rad away from the ``start`` tips."""
    tips = []
    for hand in case.hands:
        for center, tip in zip(FINGER_CENTERS, hand.tips, strict=False):
            if case.finger_model == "3d":
                direction = np.array([np.cos(center), np.sin(center), 0.3])
                if start is not None:
                    r = fingertip_position(start, hand.frame, tip)
                    direction = pin.exp3(np.array([0.0, 0.0, START_BEARING])) @ r
                tips.append(FingertipCone(hand.frame, tip, direction, **SECTOR))
            else:
                tips.append(
                    FingertipSector(hand.frame, tip, hand.plane_x, hand.plane_y, center, **SECTOR)
                )
    return FingerConstraint(tips, alpha=alpha)


@pytest.mark.parametrize("case", ROBOT_CASES, ids=CASE_IDS)
def test_every_constraint_jacobian_matches_finite_differences(case):
    configuration = Configuration(case.model)
    fingers = finger_limits(case)
    limits: list = [fingers]
    if len(case.hands) == 2:
        limits.append(HandSeparation(case.hands[0].frame, case.hands[1].frame, 0.1))
    tips = fingers.fingertips
    pairs = [
        (a, b)
        for a, b in itertools.combinations(range(len(tips)), 2)
        if tips[a].hand_frame == tips[b].hand_frame
    ]
    if pairs:  # hands of two or more fingertips
        limits.append(FingertipSpacing(fingers, pairs, 0.01))
    for q in configurations(case, seed=9, spread=0.5):
        configuration.update(q)
        for limit in limits:
            check_jacobian(
                case.model,
                q,
                evaluator(case, limit.compute_margins),
                limit.compute_margin_jacobian(configuration),
                context=limit.name,
            )


def test_a_callable_replaces_the_sector_functions():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    hand = case.hands[0]
    calls = []

    def function(position):
        calls.append(position)
        return np.array([1.0, position @ position, position[0]]), np.array(
            [[0.0, 0.0], 2 * position, [1.0, 0.0]]
        )

    tip = FingertipSector(
        hand.frame, hand.tips[0], hand.plane_x, hand.plane_y, 0.0, function=function, **SECTOR
    )
    limit = FingerConstraint([tip])
    position = finger_plane_position(
        configuration, hand.frame, hand.tips[0], hand.plane_x, hand.plane_y
    )
    assert np.allclose(
        limit.compute_margins(configuration), [1.0, position @ position, position[0]]
    )
    assert np.allclose(calls[0], position)


@pytest.mark.parametrize("case", ROBOT_CASES[:2], ids=CASE_IDS[:2])
def test_fingertips_of_every_kind_in_one_constraint_are_each_their_own_set(case):
    # one compiled batch holds planar |theta|, planar signed and 3-D cone rows, with a
    # custom function between them: each tip's rows are its own set's, in order
    hands = case.hands
    tips = [
        FingertipSector(
            hands[0].frame, hands[0].tips[0], hands[0].plane_x, hands[0].plane_y, 0.4, **SECTOR
        ),
        FingertipCone(hands[0].frame, hands[0].tips[1], np.array([0.3, -0.2, 0.9]), **SECTOR),
        FingertipSector(
            hands[1].frame,
            hands[1].tips[0],
            hands[1].plane_x,
            hands[1].plane_y,
            -0.4,
            angle_variant="signed",
            function=lambda p: (
                np.array([1.0, p @ p, p[0]]),
                np.array([[0.0, 0.0], 2 * p, [1.0, 0.0]]),
            ),
            **SECTOR,
        ),
        FingertipSector(
            hands[1].frame,
            hands[1].tips[1],
            hands[1].plane_x,
            hands[1].plane_y,
            -0.4,
            angle_variant="signed",
            **SECTOR,
        ),
    ]
    limit = FingerConstraint(tips)
    for q in configurations(case, seed=4, spread=0.5):
        configuration = Configuration(case.model, q=q)
        values = limit.compute_margins(configuration).reshape(-1, 3)
        for tip, row in zip(tips, values, strict=True):
            if isinstance(tip, FingertipCone):
                local = fingertip_position(configuration, tip.hand_frame, tip.tip_frame)
            else:
                local = finger_plane_position(
                    configuration, tip.hand_frame, tip.tip_frame, tip.plane_x, tip.plane_y
                )
            assert np.allclose(row, tip.evaluate(local)[0], rtol=1e-12, atol=1e-15)
        check_jacobian(
            case.model,
            q,
            evaluator(case, limit.compute_margins),
            limit.compute_margin_jacobian(configuration),
            context="mixed kinds",
        )


def test_barrier_rows_are_normalized_and_equivalent():
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=inline_start(case.model))
    limit = finger_limits(case, alpha=0.3)
    G, h = limit.compute_qp_inequalities(configuration, 0.01)
    values = limit.compute_margins(configuration)
    gradients = limit.compute_margin_jacobian(configuration)
    norms = np.linalg.norm(gradients, axis=1)
    assert np.allclose(np.linalg.norm(G, axis=1), 1.0)
    assert np.allclose(G * norms[:, None], -gradients)
    assert np.allclose(h * norms, 0.3 * (values - limit.offsets) / 0.01)
    assert np.all(values > limit.offsets) and np.all(limit.offsets > 0)  # start: inside


def test_a_barrier_row_without_gradient_is_vacuous_and_the_others_normalized():
    from dualnav.kinematics.limits.limit import BarrierLimit

    class Rows(BarrierLimit):
        name = "rows"

        def compute_margins(self, configuration):
            return np.array([0.3, -0.2, 0.5])

        def compute_margin_jacobian(self, configuration):
            return np.array([[3.0, 4.0], [0.0, 0.0], [0.0, 1e-13]])  # 2nd, 3rd: no gradient

        def margin_names(self):
            return ("a", "b", "c")

    limit = Rows(alpha=0.5)
    limit.offsets = np.array([0.1, 0.1, 0.1])
    G, h = limit.compute_qp_inequalities(None, 0.01)
    assert np.allclose(G, [[-0.6, -0.8], [0.0, 0.0], [0.0, 0.0]])
    assert np.allclose(h, [0.5 * 0.2 / 0.01 / 5.0, 0.0, 0.5 * 0.4 / 0.01])
    limit.offsets = 0.05  # one offset for every row
    assert np.allclose(limit.compute_qp_inequalities(None, 0.01)[1][0], 0.5 * 0.25 / 0.01 / 5)


def test_the_safety_offsets_are_the_constraints_a_band_inside_the_set():
    tip = FingertipSector("h", "t", X_AXIS, Y_AXIS, 0.3, **SECTOR)
    offsets = safety_offsets(tip, 0.05)
    band, angle = 0.05 * (SECTOR["d_max"] - SECTOR["d_min"]), 0.05 * SECTOR["half_angle"]
    for rho, theta, row in (
        (SECTOR["d_max"] - band, 0.3, 0),
        (SECTOR["d_min"] + band, 0.3, 1),
        (0.015, 0.3 + SECTOR["half_angle"] - angle, 2),
    ):
        values, _ = planar_sector_constraints(
            rho * np.array([np.cos(theta), np.sin(theta)]), 0.3, **SECTOR
        )
        assert np.isclose(values[row], offsets[row], rtol=1e-9)


def test_joint_limit_bounds_hold_exactly_after_integration_with_rounding():
    model = pin.buildModelFromXML(dual_arm_urdf())
    limits = JointLimits(model)
    configuration = Configuration(model)
    rng = np.random.default_rng(10)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for _ in range(300):
        # close to the limits (within a few ulps up to a full step), odd dt
        q = np.where(rng.random(model.nq) < 0.5, upper, lower)
        q = q - np.sign(q) * rng.choice([0.0, 1e-16, 1e-13, 1e-9, 1e-3], model.nq)
        dt = float(rng.choice([1e-3, 1.0 / 3.0, 0.0123456789, 1e-4]))
        configuration.update(np.clip(q, lower, upper))
        lb, ub = limits.compute_qp_bounds(configuration, dt)
        assert np.all(lb <= ub)
        for velocity in (lb, ub, rng.uniform(lb, ub)):
            q_next = configuration.integrate(velocity, dt)
            assert np.all(q_next >= lower) and np.all(q_next <= upper)


def test_joint_limit_bounds_drive_a_joint_back_inside():
    model = pin.buildSampleModelManipulator()
    limits = JointLimits(model, velocity_limit=1.0)
    q = pin.neutral(model)
    q[0] = model.upperPositionLimit[0] + 0.5
    lb, ub = limits.compute_qp_bounds(Configuration(model, q=q), 0.01)
    assert lb[0] == ub[0] == -1.0
    assert np.all(lb <= ub)


@pytest.mark.parametrize(
    "module", ["dualnav.kinematics", "dualnav.kinematics.tasks", "dualnav.kinematics.limits"]
)
def test_all_is_sorted_and_names_only_what_is_exported(module):
    import importlib

    package = importlib.import_module(module)
    assert list(package.__all__) == sorted(package.__all__)
    assert all(hasattr(package, name) for name in package.__all__)


def test_every_task_kind_raises_on_a_bad_cost_with_the_value():
    with pytest.raises(InvalidParameter, match=r"FingertipTask3D cost = -1.0: expected"):
        FingertipTask3D("h", "t", cost=-1.0)


@pytest.mark.parametrize("u, omega", [(np.nan, 0.0), (0.0, np.inf), ("fast", 0.0), (None, 1.0)])
def test_a_bad_unicycle_command_is_refused_naming_it(u, omega):
    case = ROBOT_CASES[0]
    configuration = Configuration(case.model, q=case.random_q(np.random.default_rng(1), 0.1))
    hand = case.hands[0]
    task = PlanarTwistTask(hand.frame, hand.heading_axis, work_plane(configuration, hand))
    task.set_unicycle_command(np.float64(0.1), 2)  # numpy and integer numbers are fine
    with pytest.raises(InvalidParameter, match=r"unicycle command \(u=.*expected finite numbers"):
        task.set_unicycle_command(u, omega)
    assert task._command == (0.1, 2.0)  # the previous command is kept
