r"""The closed loop on the robot: laws -> task targets -> QP -> joint velocities (§D).

One :meth:`Controller.step` is one control tick:

1. measure the agent states from ``q`` (EQUATIONS.md §D.1): each hand's work-plane pose
   ``(x, y, theta)`` and each fingertip's position relative to its hand;
2. evaluate each agent's law with only what that agent may know (decentralized): a hand
   uses its own pose, its goal (or its leader's pose) and the other hands' positions
   (§A or §C); a fingertip uses its own relative position and, with a spacing, the other
   fingertips of its hand (§B, or §D.4 for 3-D hands);
3. turn the outputs into task targets (§D.2): planar twists for the hands, a height/tilt
   hold, fingertip velocities in each hand's frame, a weak posture term;
4. solve the QP (§D.3) under joint position/velocity bounds and the fingertip sector rows,
   with the infeasibility policy of :func:`dualnav.kinematics.solve_ik`;
5. integrate ``q`` with ``pin.integrate`` (after the safety step).

A law that cannot be evaluated (a hand pushed into an obstacle by tracking error) gives
that agent a zero command for the tick and is reported; nothing raises out of the loop.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np

from dualnav.control.agents import (
    FingerAgent,
    build_finger_agents,
    build_finger_laws,
    build_hand_navigation,
    check_finger_names,
    check_hand_names,
    law_params,
)
from dualnav.control.finger_preshape import preshape_fingers
from dualnav.control.robot_scenario import RobotScenario, initial_configuration
from dualnav.control.targets import fingertip_target, saturate_unicycle
from dualnav.control.velocity_hold import hold_velocity
from dualnav.errors import ConstraintViolation, DualnavWarning, InvalidParameter, ScenarioError
from dualnav.kinematics import (
    Configuration,
    FingerConstraint,
    FingertipSpacing,
    FingertipTasks,
    HandSeparation,
    JointLimits,
    PlanarTwistTask,
    PlaneHoldTask,
    PostureTask,
    plane_axes,
    solve_ik,
)
from dualnav.robot_models import Robot
from dualnav.robot_models.description import WorkPlane
from dualnav.robot_models.loader import MIN_HEADING_PROJECTION

__all__ = ["Controller", "FingerAgent", "Tick"]  # FingerAgent: built in control.agents

#: Largest joint position [rad or m] a measured ``q`` may hold (a continuous joint's angle
#: is not wrapped, but no arm turns 1e6 rad); beyond it ``q`` is refused as garbage.
MAX_JOINT_MAGNITUDE = 1e6


@dataclass
class Tick:
    """What one control tick measured, decided and commanded.

    Attributes:
        q: the measured configuration, shape ``(nq,)``.
        velocity: joint velocity command [rad/s], shape ``(nv,)``.
        q_next: ``q`` integrated over ``dt`` with ``velocity``, shape ``(nq,)``.
        status: QP status: ``"optimal"``, ``"relaxed"`` or ``"zero"``.
        reason: why the tick is not optimal, or which law could not be evaluated.
        hand_states: hands' ``(x, y, theta)`` in the work plane, shape ``(H, 3)``.
        hand_speeds: dynamic law's speed state ``v`` [m/s] (zeros for §A), shape ``(H,)``.
        hand_controls: ``(u, omega)`` of each hand's law, shape ``(H, 2)``.
        hand_phi: each hand's navigation function, shape ``(H,)``; 1 (its value on the
            boundary of the free space) for a hand whose law could not be evaluated.
        finger_positions: fingertips relative to their hands, shape ``(F, 2 | 3)``.
        finger_controls: law (12) velocities, shape ``(F, 2 | 3)``.
        finger_phi: shape ``(F,)``; 1 for a fingertip whose law could not be evaluated.
        finger_margins: ``d_max - rho``, ``rho - d_min`` [m], angle margin [rad], ``(F, 3)``.
        hand_separation: distance between the first two hand frames [m].
        elapsed_s: wall time of the tick [s].
        hand_goals: each hand's goal ``(x, y, theta)`` at this tick (a follower's moves
            with its leader), shape ``(H, 3)``.
        held: the agents (hand names, ``hand.finger`` labels) whose law could not be
            evaluated this tick and that were held (``reason`` says why).

    ``hand_controls`` and ``finger_controls`` are the laws' outputs; the targets sent to
    the QP are these after the speed saturations and the fingertip step limits.
    """

    q: np.ndarray
    velocity: np.ndarray
    q_next: np.ndarray
    status: str
    reason: str
    hand_states: np.ndarray
    hand_speeds: np.ndarray
    hand_controls: np.ndarray
    hand_phi: np.ndarray
    finger_positions: np.ndarray
    finger_controls: np.ndarray
    finger_phi: np.ndarray
    finger_margins: np.ndarray
    hand_separation: float
    elapsed_s: float = 0.0
    hand_goals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    held: tuple[str, ...] = ()


class Controller:
    """The decentralized navigation-function controller of a dual-arm robot (§D).

    Args:
        robot: a loaded :class:`~dualnav.robot_models.Robot`.
        scenario: goals, laws, parameters and QP settings.
        q0: start configuration, shape ``(nq,)``; ``None``: the scenario's initial one, with
            the fingers whose tips it puts outside their sets pre-shaped into them
            (:mod:`~dualnav.control.finger_preshape`).
            It fixes the work plane's default origin, the height/tilt references and the
            goals of the fingers the scenario does not name.
    """

    def __init__(self, robot: Any, scenario: RobotScenario, q0: np.ndarray | None = None) -> None:
        if not isinstance(robot, Robot) or not isinstance(scenario, RobotScenario):
            raise InvalidParameter(
                f"Controller(robot, scenario): got a {type(robot).__name__} and a "
                f"{type(scenario).__name__}: expected a Robot (from load_robot) and a "
                "RobotScenario (from load_robot_scenario), in that order (simulate_robot "
                "takes them the other way round)"
            )
        self.robot = robot
        self.scenario = scenario
        self._unreachable_sets: set[str] = set()  # fingers the start could not pre-shape
        self.dt = scenario.dt
        model = robot.model
        description = robot.description
        self.hands = list(description.hands)
        # the fingertip agents and their sets do not depend on q: built once, used by the
        # start's pre-shaping and by the laws and the QP
        self.finger_params = law_params("fingers", scenario.finger_params)
        self.fingers, self._tips = build_finger_agents(self.hands, scenario, self.finger_params)
        self.q0 = self._start_configuration() if q0 is None else self._check_q(q0)
        if q0 is not None:
            self._warn_outside_limits(self.q0)
        self.configuration = Configuration(model, q=self.q0)
        self.plane: Any = self._work_plane(description.work_plane)
        self._plane_axes = plane_axes(self.plane)  # validated once, used every tick
        self._check_headings()
        self.speeds = np.zeros(len(self.hands))  # §C speed state v_i
        # the hands' planar twist tasks also measure the hand states (§D.1)
        self.twist_tasks = [
            PlanarTwistTask(
                h.frame,
                h.heading_axis,
                self._plane_axes,
                position_cost=scenario.qp["hand_weight"],
                orientation_cost=scenario.qp["hand_weight"],
            )
            for h in self.hands
        ]
        self._build_hand_law()
        self._build_fingers()
        self._finger_dim = 3 if any(h.finger_model == "3d" for h in self.hands) else 2
        self._build_qp()
        self._rates = None
        if self.hand_law == "dynamic":
            from dualnav.navigation import ThetaNhRate

            self._rates = [ThetaNhRate() for _ in self.hand_names]

    # ------------------------------------------------------------------ set-up
    def _check_q(self, q: Any) -> np.ndarray:
        """``q`` as a fresh float array of shape ``(nq,)``, finite; else InvalidParameter."""
        try:
            q = np.array(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter(
                f"q = {q!r}: expected {self.robot.model.nq} numbers [rad or m]"
            ) from exc
        model = self.robot.model
        if q.shape != (model.nq,):
            raise InvalidParameter(f"q has shape {q.shape}: expected ({model.nq},)")
        if not np.isfinite(q).all():
            raise InvalidParameter(
                f"q contains NaN or infinite values at indices "
                f"{np.flatnonzero(~np.isfinite(q)).tolist()}"
            )
        if np.abs(q).max(initial=0.0) > MAX_JOINT_MAGNITUDE:
            raise InvalidParameter(
                f"q contains values of magnitude > {MAX_JOINT_MAGNITUDE:g} at indices "
                f"{np.flatnonzero(np.abs(q) > MAX_JOINT_MAGNITUDE).tolist()}: expected joint "
                "positions [rad or m]"
            )
        return q.copy()

    def _warn_outside_limits(self, q: np.ndarray) -> None:
        """Warn about a start beyond a joint limit.

        It is legal (a real robot starts where it is, and the bounds drive the joint back
        inside at its velocity limit), but rarely what a user meant.
        """
        model = self.robot.model
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        for j in range(1, model.njoints):
            joint = model.joints[j]
            for k in range(joint.idx_q, joint.idx_q + joint.nq):
                below, above = lower[k] - q[k], q[k] - upper[k]
                if max(below, above) > 1e-9:
                    side, limit, by = (
                        ("lower", lower[k], below) if below > 0 else ("upper", upper[k], above)
                    )
                    warnings.warn(
                        f"q0: joint {model.names[j]} = {q[k]:.6g} is beyond its {side} limit "
                        f"{limit:.6g} by {by:.3g} [rad or m]; the joint-limit bounds drive it "
                        "back inside at its velocity limit",
                        DualnavWarning,
                        stacklevel=3,
                    )

    def _start_configuration(self) -> np.ndarray:
        """The scenario's start, with fingers outside their sets pre-shaped into them."""
        sc = self.scenario
        q = initial_configuration(self.robot, sc)
        labels = [agent.label for agent in self.fingers]
        q, self._unreachable_sets = preshape_fingers(
            self.robot, self.hands, self._tips, labels, q, set(sc.initial_joints)
        )
        return q

    def _work_plane(self, default: WorkPlane) -> WorkPlane:
        spec = self.scenario.work_plane or {}
        x_axis = spec.get("x_axis", default.x_axis)
        y_axis = spec.get("y_axis", default.y_axis)
        origin = spec.get("origin", default.origin)
        try:
            plane = WorkPlane(
                origin=None if origin is None else np.asarray(origin, float),
                x_axis=np.asarray(x_axis, float),
                y_axis=np.asarray(y_axis, float),
            )
            if origin is None:
                # §D.1's default: the plane through the world origin's normal line, at the
                # hands' mean start height along the normal (for the world's horizontal
                # axes, o_w = (0, 0, mean z))
                positions = [self.configuration.get_frame_position(h.frame) for h in self.hands]
                height = float(np.mean(positions, axis=0) @ plane.normal)
                plane = WorkPlane(height * plane.normal, plane.x_axis, plane.y_axis)
            return plane
        except InvalidParameter as exc:
            raise ScenarioError(f"work_plane: {exc}") from exc

    def _check_headings(self) -> None:
        """Each hand's heading axis at the start lies along the work plane (§D.1).

        The description's plane is checked at the neutral configuration when the robot is
        loaded; a scenario's ``[work_plane]`` or start can differ. Same threshold.
        """
        normal = self.plane.normal
        for hand in self.hands:
            rotation = self.configuration.get_frame_rotation(hand.frame)
            axis = rotation @ hand.heading_axis
            projected = float(np.linalg.norm(axis - (axis @ normal) * normal))
            if projected < MIN_HEADING_PROJECTION:
                where = "work_plane" if self.scenario.work_plane else "the robot's work_plane"
                raise ScenarioError(
                    f"{where}: hand {hand.name!r} (frame {hand.frame!r}): its heading axis "
                    f"{hand.heading_axis.tolist()} is at the start {np.round(axis, 4).tolist()} "
                    f"in the world, (nearly) normal to the work plane of normal "
                    f"{np.round(normal, 4).tolist()} (projected length {projected:.3g}, "
                    f"expected >= {MIN_HEADING_PROJECTION}): the heading angle of §D.1 is "
                    "ill-defined; choose work-plane axes along the heading, or another start"
                )

    def _build_hand_law(self) -> None:
        sc = self.scenario
        self.hand_names = [h.name for h in self.hands]
        check_hand_names(self.robot.name, self.hand_names, sc)
        self.hand_states0 = self.measure_hands(self.configuration)
        self.hand_law, self.hand_nav = build_hand_navigation(sc, self.hand_names, self.hand_states0)
        for i, name in enumerate(self.hand_names):
            try:
                self._hand_control(i, self._agent_states(self.hand_states0))
            except ConstraintViolation as exc:
                raise ScenarioError(
                    f"arms: the start pose of hand {name!r} "
                    f"{np.round(self.hand_states0[i], 4).tolist()} is outside "
                    f"the allowed set: {exc}"
                ) from exc

    def _build_fingers(self) -> None:
        sc = self.scenario
        check_finger_names(self.robot.name, self.hands, sc)
        self.finger_constraint = (
            FingerConstraint(self._tips, alpha=sc.qp["barrier_alpha"]) if self._tips else None
        )
        positions = self.measure_fingers(self.configuration)
        self.finger_laws = build_finger_laws(
            self.hands, self.fingers, self.finger_params, positions, self._unreachable_sets
        )
        self._finger_goal_rows = [law.goals.tolist() for law, _ in self.finger_laws]

    def _build_qp(self) -> None:
        sc = self.scenario
        model = self.robot.model
        self.hold_tasks = [
            PlaneHoldTask.from_configuration(
                self.configuration, h.frame, self.plane, gain=sc.qp["plane_gain"]
            )
            for h in self.hands
        ]
        # All fingertips in one task (one batched evaluation, one target update per tick),
        # on the limit's own fingertips and bases (so both share one FingertipSet): planar
        # fingers track [u_j0, 0] in their finger plane (rows f_x, f_y, f_n), 3-D fingers
        # their hand-frame velocity (§D.2, §D.4).
        tips = self.finger_constraint.fingertips if self.finger_constraint is not None else ()
        weight = sc.qp["finger_weight"]
        self.finger_task = (
            FingertipTasks(
                [tip.hand_frame for tip in tips],
                [tip.tip_frame for tip in tips],
                np.array([tip.basis for tip in tips]),
                # planar fingers: weight 1 on the normal row, which holds the finger plane
                cost=np.array(
                    [[weight, weight, weight if tip.dimension == 3 else 1.0] for tip in tips]
                ),
            )
            if tips
            else None
        )
        self._finger_targets = np.zeros((len(tips), 3))
        self.posture_task = PostureTask(self.q0, cost=max(sc.qp["posture_weight"], 0.0))
        self.tasks: list[Any] = [*self.twist_tasks, *self.hold_tasks]
        if self.finger_task is not None:
            self.tasks.append(self.finger_task)
        if sc.qp["posture_weight"] > 0:
            self.tasks.append(self.posture_task)
        self.limits: list[Any] = [JointLimits(model)]
        if self.finger_constraint is not None:
            self.limits.append(self.finger_constraint)
        spacing = self.finger_params.spacing
        if spacing is not None and self.finger_constraint is not None:
            # §B.6's spacing as rows too, as the sector factors are (per hand, every pair)
            pairs = [(a, b) for _, idx in self.finger_laws for a, b in combinations(idx, 2)]
            if pairs:
                self.limits.append(
                    FingertipSpacing(
                        self.finger_constraint, pairs, spacing, alpha=sc.qp["barrier_alpha"]
                    )
                )
        if sc.obstacles and self.hand_law == "nonholonomic":
            from dualnav.kinematics.limits.plane_obstacle import PlaneObstacleLimit

            # The law keeps the agents out of the obstacles; this makes it hold for the
            # robot too, whatever the tracking error (EQUATIONS.md §D.3 style barrier rows).
            self.limits.append(
                PlaneObstacleLimit(
                    [h.frame for h in self.hands],
                    self.plane.origin,
                    self.plane.x_axis,
                    self.plane.y_axis,
                    np.array([o.center for o in sc.obstacles]),
                    np.array([o.radius for o in sc.obstacles]),
                    alpha=sc.qp["barrier_alpha"],
                )
            )
        if sc.qp["hand_separation"] > 0 and len(self.hands) >= 2:
            a, b = (self.configuration.get_frame_position(h.frame) for h in self.hands[:2])
            start = float(np.linalg.norm(a - b))
            if start <= sc.qp["hand_separation"]:
                warnings.warn(
                    f"qp.hand_separation = {sc.qp['hand_separation']:g} m is not below the "
                    f"hands' start separation {start:.4g} m: the row cannot hold at the start, "
                    "and the ticks are relaxed (slack on it) until the hands are that far apart",
                    DualnavWarning,
                    stacklevel=3,
                )
            self.limits.append(
                HandSeparation(
                    self.hands[0].frame,
                    self.hands[1].frame,
                    sc.qp["hand_separation"],
                    alpha=sc.qp["barrier_alpha"],
                )
            )

    # ------------------------------------------------------------------ measuring
    def measure_hands(self, configuration: Configuration) -> np.ndarray:
        """Each hand's ``(x, y, theta)`` in the work plane (§D.1), shape ``(H, 3)``."""
        # the twist task's measurement: its QP rows come from the same evaluation
        return np.array([task.compute_value(configuration) for task in self.twist_tasks])

    def measure_fingers(self, configuration: Configuration) -> np.ndarray:
        """Fingertips relative to their hands (finger plane, or hand frame for 3-D), ``(F, 3)``."""
        if self.finger_constraint is None:
            return np.zeros((0, 3))
        return self.finger_constraint.compute_positions(configuration)

    # ------------------------------------------------------------------ the tick
    def _agent_states(self, poses: np.ndarray) -> np.ndarray:
        """What the hands' law reads: poses ``(H, 3)``, and for §C the speeds, ``(H, 4)``."""
        if self.hand_law == "dynamic":
            return np.column_stack([poses, self.speeds])
        return poses

    def _hand_control(self, i: int, agent_states: np.ndarray) -> Any:
        """Hand ``i``'s law at the agent states (§C with a zero theta_nh rate)."""
        if self.hand_law == "dynamic":
            return self.hand_nav.control(i, agent_states, 0.0)
        return self.hand_nav.control(i, agent_states)

    def command_hands(
        self, config: Configuration, reasons: list[str], held_agents: list[str] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Stages 1-3 for the hands: measure, evaluate each hand's law, set the twist targets.

        Appends to ``reasons`` what could not be evaluated, and the hands held for it to
        ``held_agents``. Returns the hand states
        ``(H, 3)``, the laws' ``(u, omega)`` ``(H, 2)``, ``phi`` ``(H,)`` and the goals
        ``(H, 3)``.
        """
        states = self.measure_hands(config)
        n_h = len(self.hands)
        controls = np.zeros((n_h, 2))
        phi = np.ones(n_h)  # 1 where the law cannot be evaluated: outside the free space
        goals = np.zeros((n_h, 3))
        commands = np.zeros((n_h, 2))  # (speed along the heading, turn rate) sent to the QP
        agent_states = self._agent_states(states)
        dynamic = self.hand_law == "dynamic"
        damping, drive, held = np.zeros(n_h), np.zeros(n_h), np.zeros(n_h, dtype=bool)
        for i in range(n_h):
            try:
                c = self._hand_control(i, agent_states)
            except ConstraintViolation as exc:
                reasons.append(f"hand {self.hand_names[i]}: {exc}; holding it")
                if held_agents is not None:
                    held_agents.append(self.hand_names[i])
                held[i] = True
                continue
            phi[i] = c.phi
            if dynamic:
                rate = self._rates[i].update(c.theta_nh, self.dt) if self._rates else 0.0
                controls[i] = (c.u, c.omega + rate)
                damping[i], drive[i] = c.damping, c.drive
                goals[i] = self.hand_nav.goals[i]
            else:
                controls[i] = commands[i] = (c.u, c.omega)
                goals[i] = self.hand_nav.goal(i, states)
        if dynamic:
            # The speed is the controller's own state: v' = u held over the period.
            r0 = self.hand_nav.params.reading == "R0"
            self.speeds = np.where(
                held, 0.0, hold_velocity(self.speeds, damping, drive, self.dt, r0)[0]
            )
            commands[:, 0] = self.speeds
            commands[:, 1] = np.where(held, 0.0, controls[:, 1])
        for i in range(n_h):
            # saturated to what the arm can do, keeping the unicycle's path (control.targets)
            speed, turn = saturate_unicycle(
                float(commands[i, 0]),
                float(commands[i, 1]),
                self.scenario.hand_max_speed,
                self.scenario.hand_max_turn_rate,
            )
            self.twist_tasks[i].set_unicycle_command(speed, turn)
        return states, controls, phi, goals

    def command_fingers(
        self, config: Configuration, reasons: list[str], held_agents: list[str] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stages 1-3 for the fingertips: measure, evaluate law (12), set the task targets.

        Appends to ``reasons`` what could not be evaluated, and the fingertips held for it
        to ``held_agents``. Returns the positions relative
        to the hands ``(F, 3)``, the laws' velocities ``(F, 2 | 3)`` and ``phi`` ``(F,)``.
        """
        positions = self.measure_fingers(config)
        n_f = len(self.fingers)
        finger_controls = np.zeros((n_f, self._finger_dim))
        finger_phi = np.ones(n_f)  # 1 where the law cannot be evaluated (held fingers)
        max_speed = self.scenario.finger_max_speed
        targets = self._finger_targets
        for (law, idx), goal_rows in zip(self.finger_laws, self._finger_goal_rows, strict=True):
            ldim = law.goals.shape[1]
            hand = slice(idx[0], idx[0] + len(idx))  # a hand's fingers are consecutive
            rows = positions[hand, :ldim].tolist()  # Python floats: the law's hot path
            gain = -law.params.K
            commanded, sent = [], []  # law (12) and its saturation, one row per finger
            for j, i in enumerate(idx):
                try:
                    phi_j, gradient, _ = law.phi_and_gradient(j, rows)
                except ConstraintViolation as exc:
                    reasons.append(f"{exc}; holding it")  # the factor names the finger
                    if held_agents is not None:
                        held_agents.append(self.fingers[i].label)
                    commanded.append([0.0] * ldim)
                    sent.append([0.0] * ldim)
                    continue
                finger_phi[i] = phi_j
                u = [gain * g for g in gradient]
                commanded.append(u)
                # capped and checked for overshoot: the discrete-time limits of law (12)
                sent.append(fingertip_target(law, j, rows, u, goal_rows[j], max_speed, self.dt))
            finger_controls[hand, :ldim] = commanded
            targets[hand, :ldim] = sent  # planar fingers: the normal target stays 0
        if self.finger_task is not None:
            self.finger_task.set_target_velocities(targets)
        return positions, finger_controls, finger_phi

    def step(self, q: np.ndarray) -> Tick:
        """One control tick at the measured configuration ``q``; never raises on bad luck.

        Raises:
            InvalidParameter: ``q`` has the wrong shape or is not finite, or puts a hand's
                heading axis normal to the work plane (its heading is undefined, §D.1).
        """
        start = time.perf_counter()
        q = self._check_q(q)
        config = self.configuration
        config.update(q)
        reasons: list[str] = []
        held: list[str] = []
        states, controls, phi, goals = self.command_hands(config, reasons, held)
        positions, finger_controls, finger_phi = self.command_fingers(config, reasons, held)
        n_h = len(self.hands)
        dim = self._finger_dim
        result = solve_ik(
            config,
            self.tasks,
            self.limits,
            self.dt,
            solver=self.scenario.solver,
            damping=self.scenario.qp["damping"],
        )
        # the QP evaluated the constraints at this configuration: read back, no new work
        finger_margins = (
            self.finger_constraint.compute_set_margins(config)
            if self.finger_constraint is not None
            else np.zeros((0, 3))
        )
        if result.info.reason:
            reasons.append(result.info.reason)
        q_next = (
            result.q_next
            if result.q_next is not None
            else config.integrate(result.velocity, self.dt)
        )
        separation = math.inf
        if n_h >= 2:
            a = config.frame_floats(self.hands[0].frame)[0]
            b = config.frame_floats(self.hands[1].frame)[0]
            separation = math.dist(a, b)
        return Tick(
            q=q,
            velocity=result.velocity,
            q_next=q_next,
            status=result.status,
            reason="; ".join(reasons),
            hand_states=states,
            hand_speeds=self.speeds.copy(),
            hand_controls=controls,
            hand_phi=phi,
            finger_positions=positions[:, :dim],
            finger_controls=finger_controls,
            finger_phi=finger_phi,
            finger_margins=finger_margins,
            hand_separation=separation,
            elapsed_s=time.perf_counter() - start,
            hand_goals=goals,
            held=tuple(held),
        )
