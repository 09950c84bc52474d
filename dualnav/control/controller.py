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
from dataclasses import dataclass, field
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
from dualnav.control.flat_start import warn_flat_fingers
from dualnav.control.qp_terms import QPTasks, build_limits
from dualnav.control.robot_scenario import RobotScenario, initial_configuration
from dualnav.control.start_checks import (
    check_headings,
    checked_configuration,
    warn_outside_limits,
    work_plane,
)
from dualnav.control.targets import (
    HANDS_DONE,
    finger_commands,
    hand_commands,
    saturate_unicycle,
)
from dualnav.control.tick_kernel import CompiledTick
from dualnav.control.velocity_hold import hold_velocity
from dualnav.errors import ConstraintViolation, InvalidParameter, ScenarioError
from dualnav.kinematics import (
    Configuration,
    FingerConstraint,
    PlanarTwistTask,
    PreparedIK,
    plane_axes,
    prepared_ik,
)
from dualnav.kinematics.tasks.planar_twist_task import HandStates
from dualnav.robot_models import Robot

__all__ = ["Controller", "FingerAgent", "Tick"]  # FingerAgent: built in control.agents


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
        if q0 is None:
            self.q0 = self._start_configuration()
        else:
            self.q0 = checked_configuration(q0, model)
            warn_outside_limits(model, self.q0)
        self.configuration = Configuration(model, q=self.q0)
        self.plane: Any = work_plane(
            scenario.work_plane, description.work_plane, self.configuration, self.hands
        )
        self._plane_axes = plane_axes(self.plane)  # validated once, used every tick
        check_headings(self.configuration, self.hands, self.plane, bool(scenario.work_plane))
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
        self._hand_states = HandStates(self.twist_tasks)
        # the hand separation of each Tick: between the first two hands' frames
        frames = [self.configuration.get_frame_id(h.frame) for h in self.hands[:2]]
        self._separation_frames = tuple(frames)
        self._build_hand_law()
        # law (7) with the built-in twist tasks: the hands' stage in one compiled call
        compiled = self.hand_law == "nonholonomic" and self._hand_states.compiled
        self._hand_ids = self._hand_states.frame_ids(self.configuration) if compiled else None
        self._build_fingers()
        self._finger_dim = 3 if any(h.finger_model == "3d" for h in self.hands) else 2
        self._build_qp()
        self._rates = None
        if self.hand_law == "dynamic":
            from dualnav.navigation import ThetaNhRate

            self._rates = [ThetaNhRate() for _ in self.hand_names]

    # ------------------------------------------------------------------ set-up
    def _start_configuration(self) -> np.ndarray:
        """The scenario's start, with fingers outside their sets pre-shaped into them."""
        sc = self.scenario
        q = initial_configuration(self.robot, sc)
        labels = [agent.label for agent in self.fingers]
        q, self._unreachable_sets = preshape_fingers(
            self.robot, self.hands, self._tips, labels, q, set(sc.initial_joints)
        )
        return q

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
        # each hand's fingertips, rows first to last of the positions (consecutive)
        self._finger_spans = np.array(
            [(idx[0], idx[0] + len(idx)) for _, idx in self.finger_laws], dtype=np.int64
        ).reshape(-1, 2)
        n_f = len(self.fingers)
        # the outputs of control.targets.finger_commands besides the positions, controls and
        # targets: phi, status, the failed factor's value, the other finger of a spacing one
        self._finger_status = (
            np.ones(n_f),
            np.zeros(n_f, dtype=np.int64),
            np.zeros(n_f),
            np.zeros(n_f, dtype=np.int64),
        )
        for law, idx in self.finger_laws:
            rows = positions[idx[0] : idx[0] + len(idx), : law.goals.shape[1]].tolist()
            labels = [self.fingers[i].label for i in idx]
            warn_flat_fingers(law, rows, labels, sc.duration, stacklevel=4)

    def _build_qp(self) -> None:
        """The QP's tasks and limits (:mod:`~dualnav.control.qp_terms`)."""
        constraint = self.finger_constraint
        tasks = QPTasks(
            self.scenario,
            self.configuration,
            self.hands,
            self.plane,
            self.twist_tasks,
            constraint,
            self.q0,
        )
        self.hold_tasks, self.finger_task, self.posture_task = (
            tasks.hold,
            tasks.fingertips,
            tasks.posture,
        )
        self.tasks: list[Any] = tasks.all
        self._compiled_tick = CompiledTick(self)
        # what control.targets.finger_commands measures the fingertips with (their frames)
        self._tip_ids = (
            constraint.fingertip_set.indices(self.configuration)[:2] if constraint else None
        )
        self.limits: list[Any] = build_limits(
            self.scenario,
            self.robot.model,
            self.configuration,
            self.hands,
            self.plane,
            constraint,
            [idx for _, idx in self.finger_laws],
            self.finger_params.spacing,
            self.hand_law,
        )

    # ------------------------------------------------------------------ measuring
    def measure_hands(self, configuration: Configuration) -> np.ndarray:
        """Each hand's ``(x, y, theta)`` in the work plane (§D.1), shape ``(H, 3)``."""
        # the twist task's measurement: its QP rows come from the same evaluation
        return self._hand_states.measure(configuration)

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
        n_h = len(self.hands)
        controls = np.zeros((n_h, 2))
        phi = np.ones(n_h)  # 1 where the law cannot be evaluated: outside the free space
        goals = np.zeros((n_h, 3))
        max_speed, max_turn_rate = self.scenario.hand_max_speed, self.scenario.hand_max_turn_rate
        if self._hand_ids is not None:  # law (7), built-in twist tasks: one compiled call
            states, status = np.empty((n_h, 3)), np.zeros(n_h, dtype=np.int64)
            done = hand_commands(
                config.placements(),
                self._hand_ids,
                tuple(task.compiled_parameters for task in self.twist_tasks),
                self.hand_nav.kernel_args,
                max_speed,
                max_turn_rate,
                states,
                controls,
                phi,
                goals,
                status,
            )
            if done == HANDS_DONE:  # else the Python methods below raise the reason
                failed = np.flatnonzero(status).tolist() if status.any() else []
                for i in self._held_hands(
                    failed, states, controls, phi, goals, reasons, held_agents
                ):
                    speed, turn = controls[i].tolist()  # evaluated after all: commanded
                    self.twist_tasks[i].set_unicycle_command(
                        *saturate_unicycle(speed, turn, max_speed, max_turn_rate)
                    )
                return states, controls, phi, goals
            controls[:], phi[:], goals[:] = 0.0, 1.0, 0.0
        states = self.measure_hands(config)
        if self.hand_law == "dynamic":
            commands = self._dynamic_commands(states, controls, phi, goals, reasons, held_agents)
        else:
            # law (7) for every hand in one call; a hand it cannot evaluate is held, for the
            # reason its own evaluation raises
            failed = self.hand_nav.commands_into(states, controls, phi, goals)
            self._held_hands(failed, states, controls, phi, goals, reasons, held_agents)
            commands = controls  # (speed along the heading, turn rate) sent to the QP
        for task, (speed, turn) in zip(self.twist_tasks, commands.tolist(), strict=True):
            # saturated to what the arm can do, keeping the unicycle's path (control.targets)
            task.set_unicycle_command(*saturate_unicycle(speed, turn, max_speed, max_turn_rate))
        return states, controls, phi, goals

    def _held_hands(
        self,
        failed: list[int],
        states: np.ndarray,
        controls: np.ndarray,
        phi: np.ndarray,
        goals: np.ndarray,
        reasons: list[str],
        held_agents: list[str] | None,
    ) -> list[int]:
        """Name the hands law (7) could not evaluate (they are held); returns any it could."""
        evaluated = []
        for i in failed:
            try:
                c = self.hand_nav.control(i, states)
            except ConstraintViolation as exc:
                reasons.append(f"hand {self.hand_names[i]}: {exc}; holding it")
                if held_agents is not None:
                    held_agents.append(self.hand_names[i])
                continue
            controls[i], phi[i], goals[i] = (c.u, c.omega), c.phi, self.hand_nav.goal(i, states)
            evaluated.append(i)
        return evaluated

    def _dynamic_commands(
        self,
        states: np.ndarray,
        controls: np.ndarray,
        phi: np.ndarray,
        goals: np.ndarray,
        reasons: list[str],
        held_agents: list[str] | None,
    ) -> np.ndarray:
        """§C for every hand: fills ``controls``, ``phi``, ``goals``, advances the speeds.

        Returns the commands ``(speed, turn rate)`` sent to the QP, ``(H, 2)``.
        """
        n_h = len(self.hands)
        agent_states = self._agent_states(states)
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
            rate = self._rates[i].update(c.theta_nh, self.dt) if self._rates else 0.0
            controls[i] = (c.u, c.omega + rate)
            damping[i], drive[i] = c.damping, c.drive
            goals[i] = self.hand_nav.goals[i]
        # The speed is the controller's own state: v' = u held over the period.
        r0 = self.hand_nav.params.reading == "R0"
        self.speeds = np.where(
            held, 0.0, hold_velocity(self.speeds, damping, drive, self.dt, r0)[0]
        )
        commands = np.zeros((n_h, 2))
        commands[:, 0] = self.speeds
        commands[:, 1] = np.where(held, 0.0, controls[:, 1])
        return commands

    def command_fingers(
        self, config: Configuration, reasons: list[str], held_agents: list[str] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stages 1-3 for the fingertips: measure, evaluate law (12), set the task targets.

        Appends to ``reasons`` what could not be evaluated, and the fingertips held for it
        to ``held_agents``. Returns the positions relative
        to the hands ``(F, 3)``, the laws' velocities ``(F, 2 | 3)`` and ``phi`` ``(F,)``.
        """
        constraint, task = self.finger_constraint, self.finger_task
        finger_controls = np.zeros((len(self.fingers), self._finger_dim))
        if constraint is None or task is None or self._tip_ids is None:
            return np.zeros((0, 3)), finger_controls, np.ones(0)
        positions = np.empty((len(self.fingers), 3))
        phi, status, values, others = self._finger_status
        # measured, law (12), capped and checked for overshoot (the discrete-time limits of
        # the law), written into the fingertip task's feed-forward (planar: normal row 0)
        if finger_commands(
            config.placements(),
            *self._tip_ids,
            constraint.fingertip_set.bases,
            self._finger_spans,
            tuple(law.packed_args for law, _ in self.finger_laws),
            tuple(-law.params.K for law, _ in self.finger_laws),
            self.scenario.finger_max_speed,
            self.dt,
            positions,
            finger_controls,
            task._feedforward.reshape(-1, 3),
            phi,
            status,
            values,
            others,
        ):
            self._report_fingers(positions, reasons, held_agents)
        return positions, finger_controls, self._finger_status[0].copy()

    def _report_fingers(
        self, positions: np.ndarray, reasons: list[str], held_agents: list[str] | None
    ) -> None:
        """Name the fingertips law (12) could not be evaluated for (they are held)."""
        _, status, values, others = self._finger_status
        for law, idx in self.finger_laws:
            first = idx[0]
            rows = positions[first : first + len(idx), : law.goals.shape[1]]
            for j in np.flatnonzero(status[first : first + len(idx)]).tolist():
                try:
                    law.raise_violation(
                        j,
                        rows,
                        int(status[first + j]),
                        float(values[first + j]),
                        int(others[first + j]),
                    )
                except ConstraintViolation as exc:
                    reasons.append(f"{exc}; holding it")  # the factor names the finger
                    if held_agents is not None:
                        held_agents.append(self.fingers[idx[j]].label)

    def _commands_and_qp(self, config: Configuration, ik: PreparedIK) -> tuple[Any, ...] | None:
        """Stages 1-3 and the QP's assembly in one compiled call (:class:`.CompiledTick`).

        Returns what :meth:`command_hands` and :meth:`command_fingers` return and the QP's
        solution (or ``None`` for the solver to find it); ``None`` when the call does not
        apply or an agent must be held (the stages then run one by one).
        """
        return self._compiled_tick.commands(config, ik)

    def step(self, q: np.ndarray) -> Tick:
        """One control tick at the measured configuration ``q``; never raises on bad luck.

        Raises:
            InvalidParameter: ``q`` has the wrong shape or is not finite, or puts a hand's
                heading axis normal to the work plane (its heading is undefined, §D.1);
                ``dt`` (if changed after construction) is not a finite period > 0.
        """
        start = time.perf_counter()
        dt = self.dt  # the laws divide by it before the QP checks it
        if not (type(dt) is float and 0.0 < dt < math.inf):
            if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
                raise InvalidParameter(f"dt = {dt!r}: expected a finite control period > 0 [s]")
        q = checked_configuration(q, self.robot.model)
        config = self.configuration
        config.update(q)
        reasons: list[str] = []
        held: list[str] = []
        ik = prepared_ik(config, self.tasks, self.limits)  # the QP of these tasks and limits
        commanded = self._commands_and_qp(config, ik)
        solution = None
        if commanded is None:  # stage by stage: each names and holds what it cannot evaluate
            states, controls, phi, goals = self.command_hands(config, reasons, held)
            positions, finger_controls, finger_phi = self.command_fingers(config, reasons, held)
        else:
            states, controls, phi, goals, positions, finger_controls, finger_phi = commanded[:7]
            solution = commanded[7]
        n_h = len(self.hands)
        dim = self._finger_dim
        result = ik.solve(  # solve_ik's
            config,
            self.dt,
            solver=self.scenario.solver,
            damping=self.scenario.qp["damping"],
            assembled=commanded is not None,
            solution=solution,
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
            placements, (first, second) = config.placements(), self._separation_frames
            separation = math.dist(  # floats: 5x faster, same value
                placements[first, 9:12].tolist(), placements[second, 9:12].tolist()
            )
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
