r"""Closed-loop simulation of the planar laws (SCENARIOS.md §1, ``dualnav simulate``).

Integration methods, chosen per law:

* **§A nonholonomic and §B fingers (stateless laws): steps with a displacement limit;
  explicit Euler for §A, Heun's method for §B.** Each step recomputes every agent's control
  at the current state and takes
  ``h = min(time to the next output sample, d_max/|v|, rot_max/|omega|, 2 h_previous)``,
  the method of EQUATIONS.md §V-A (<= 1 mm, <= 0.01 rad). Law (7) switches sign on the
  surface S = 0 and between the two branches of (7b); the displacement limit bounds each
  chattering step, so a sliding motion costs steps of bounded size and never blows up. The
  factor 2 on the last accepted step lets a step grow back over a few steps after a
  halving; in a chattering run the path depends on the step sequence, so this rule is part
  of the method. Law (12) is smooth (Heun: second order; a step whose predictor reverses a
  finger's velocity is halved, see :meth:`_FingerRun.accept`). A step whose end state
  leaves the free space (a factor of the navigation function <= 0) is rejected and halved:
  the simulated agents never cross an obstacle or a finger constraint. The step ends
  exactly on every output time, where the logged control is the law at the logged state.
* **§C dynamic (stateful law): sample and hold at a control period of at most 2 ms**
  (:data:`MAX_CONTROL_PERIOD`, the fixed step of EQUATIONS.md §V-C; ``dt`` divided into
  equal periods), as on a robot. At each sample the law is evaluated, with
  :math:`\dot\theta_{nh}` the backward difference of the sampled :math:`\theta_{nh}`
  (§C.3); the logged control is the one sampled at the row's time. Over the period the velocity
  equation :math:`\dot v = -a v + b` is integrated exactly (it is stiff: a = |S|+M+g ~ 200/s),
  for R0 with the set-valued sgn(v) (v stops at 0 and stays there), and the position by
  sub-steps of at most the displacement limit.

Every run returns what it gathered so far, also when it stopped early (collision, Ctrl-C).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dualnav.control.dynamic_substeps import COLLISION, STORE, substeps
from dualnav.control.planar_records import MinimaTracker, PlanarResult, Recorder, output_times
from dualnav.control.planar_scenario import (
    MAX_OUTPUT_ROWS,
    PlanarScenario,
    load_planar_scenario,
)
from dualnav.control.schema import check_run_arguments
from dualnav.errors import ConstraintViolation, InvalidParameter
from dualnav.navigation.core import frozen_from_fields, wrap_angle

ProgressCallback = Callable[[float, float], None]

_MAX_HALVINGS = 60
#: Integration steps allowed between two output samples before the run is stopped as
#: diverging (the papers' scenarios need at most a few hundred; a closed loop whose speed
#: grows without bound, e.g. §A with k not above the number of factors, needs ever more).
MAX_STEPS_PER_SAMPLE = 100_000
#: Simulated time [s] per :data:`MAX_STEPS_PER_SAMPLE` steps allowed beyond the first
#: budget within one output interval.
DIVERGENCE_WINDOW = 0.01
_DIVERGENCE_HINTS = {
    "nonholonomic": "check that k is above the number of factors of G_i",
    "fingers": "a goal on the boundary of the allowed set, e.g. at the hand with d_min = 0, "
    "makes the law stiff there",
    "dynamic": "check the gains against dt",
}
#: Longest period [s] over which the §C law is held: EQUATIONS.md §V-C's fixed step. An
#: output interval ``dt`` longer than this is split into equal control periods, so that the
#: motion does not depend on ``dt`` (SCENARIOS.md §1: ``dt`` is the output interval).
MAX_CONTROL_PERIOD = 2e-3
#: Wall time [s] between two progress reports of a run.
PROGRESS_INTERVAL = 0.5


def simulate_planar(
    scenario: PlanarScenario | str | os.PathLike[str],
    progress: ProgressCallback | None = None,
    duration: float | None = None,
) -> PlanarResult:
    """Run ``scenario`` and return its samples; Ctrl-C stops early with what was gathered.

    Args:
        scenario: a validated planar scenario (or a file or built-in name, loaded with
            :func:`~dualnav.control.load_planar_scenario`).
        progress: called as ``progress(t, duration)`` about every 0.5 s of wall time.
        duration: override of the scenario's duration [s].
    """
    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_planar_scenario(os.fspath(scenario))
    if not isinstance(scenario, PlanarScenario):
        raise InvalidParameter(
            f"simulate_planar: scenario is a {type(scenario).__name__}: expected a "
            "PlanarScenario (from load_planar_scenario), a scenario file or a built-in name"
        )
    length = check_run_arguments(
        "simulate_planar",
        duration,
        scenario.duration,
        scenario.dt,
        MAX_OUTPUT_ROWS,
        "output rows",
        progress=progress,
    )
    run = _LAW_RUNNERS[scenario.law](scenario, length, progress)
    return run.execute()


class _Run:
    """Shared bookkeeping of one planar run."""

    state_dim = 3
    goal_dim = 3

    def __init__(
        self, scenario: PlanarScenario, duration: float, progress: ProgressCallback | None
    ) -> None:
        self.scenario = scenario
        self.law = scenario.build_law()
        self.duration = duration
        self.times = output_times(duration, scenario.dt)
        self.n = len(scenario.agents)
        self.recorder = Recorder(len(self.times), self.n, self.state_dim, self.goal_dim)
        self.tracker = MinimaTracker(scenario, self.law)
        self.progress = progress
        self.steps = 0
        self.status = "completed"
        self.message = ""
        self._last_progress = time.perf_counter()

    def execute(self) -> PlanarResult:
        start = time.perf_counter()
        try:
            self.loop()
        except KeyboardInterrupt:
            self.status = "interrupted"
            self.message = "interrupted (Ctrl-C or SIGTERM)"
        wall = time.perf_counter() - start
        r = self.recorder.rows
        return PlanarResult(
            times=self.recorder.times[:r],
            states=self.recorder.states[:r],
            phi=self.recorder.phi[:r],
            controls=self.recorder.controls[:r],
            goals=self.recorder.goals[:r],
            status=self.status,
            message=self.message,
            steps=self.steps,
            wall_time_s=wall,
            tracker=self.tracker,
        )

    def report(self, t: float) -> None:
        if self.progress is None:
            return
        now = time.perf_counter()
        if now - self._last_progress >= PROGRESS_INTERVAL:
            self._last_progress = now
            self.progress(t, self.duration)

    def loop(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _diverged(self, t: float, states: np.ndarray, controls: np.ndarray) -> None:
        """Stop the run: the step count per output sample ran past its budget."""
        law = self.scenario.law
        magnitude = np.max(np.abs(controls), axis=1)
        i = int(np.argmax(magnitude))
        self.status = "diverged"
        self.message = (
            f"at t = {t:.6g} s more than {MAX_STEPS_PER_SAMPLE} integration steps were needed "
            f"(per {DIVERGENCE_WINDOW:g} s of simulated time) before the next output sample: "
            f"agent {self.scenario.agents[i].name!r} at "
            f"{np.round(states[i], 6).tolist()} has control {np.round(controls[i], 6).tolist()}; "
            "the closed loop diverges or is too stiff for its gains "
            f"({_DIVERGENCE_HINTS.get(law, 'check the gains against dt')})"
        )


class _StepRejected(Exception):
    """A step too long to be stable: halve it."""


class _SteppedRun(_Run):
    """Steps with a displacement limit for the stateless laws: Euler (§A), Heun (§B)."""

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, list[float]]:
        """Controls ``(N, 2)`` and phi of every agent; raises ConstraintViolation outside."""
        raise NotImplementedError

    def goals(self, states: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def step(self, states: np.ndarray, controls: np.ndarray, h: float) -> np.ndarray:
        raise NotImplementedError

    def step_limit(self, states: np.ndarray, controls: np.ndarray) -> float:
        raise NotImplementedError

    def accept(self, controls: np.ndarray, new_controls: np.ndarray) -> bool:
        """Whether a step that keeps the agents free is also accurate enough."""
        return True

    def loop(self) -> None:
        states = self.scenario.start_states()
        controls, phi = self.evaluate(states)
        self.tracker.update(states[:, :2], None)
        t = 0.0
        self.recorder.add(0.0, states, phi, controls, self.goals(states))
        hint = math.inf  # step size that last passed accept(); grows back after success
        for target in self.times[1:]:
            steps_before, t_before = self.steps, t
            while t < target:
                # the budget grows with the simulated time covered, so a coarse output
                # interval (dt = 10 s) does not read as divergence; a loop whose speed
                # grows without bound covers no time and still stops after the budget
                budget = MAX_STEPS_PER_SAMPLE * (1.0 + (t - t_before) / DIVERGENCE_WINDOW)
                if self.steps - steps_before > budget:
                    self._diverged(t, states, controls)
                    return
                h = min(float(target - t), self.step_limit(states, controls), 2.0 * hint)
                free = None
                for _ in range(_MAX_HALVINGS):
                    try:
                        candidate = self.step(states, controls, h)
                        new_controls, new_phi = self.evaluate(candidate)
                    except (ConstraintViolation, _StepRejected):
                        h *= 0.5
                        continue
                    free = (candidate, new_controls, new_phi, h)
                    if self.accept(controls, new_controls):
                        break
                    h *= 0.5
                if free is None:
                    self.status = "collision"
                    self.message = f"no step keeps the agents in the free space at t = {t:.6g} s"
                    return
                candidate, new_controls, new_phi, h = free
                hint = h
                self.tracker.update(candidate[:, :2], states[:, :2])
                states, controls, phi = candidate, new_controls, new_phi
                t = float(target) if target - (t + h) < 1e-12 else t + h
                self.steps += 1
                self.report(t)
            self.recorder.add(float(target), states, phi, controls, self.goals(states))


class _NonholonomicRun(_SteppedRun):
    state_dim = 3
    goal_dim = 3

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        opts = self.scenario.integrator
        self.max_disp = opts.max_displacement or 1e-3
        self.max_rot = opts.max_rotation

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, list[float]]:
        controls = np.empty((self.n, 2))
        phi = [0.0] * self.n
        for i in range(self.n):
            c = self.law.control(i, states)
            controls[i, 0] = c.u
            controls[i, 1] = c.omega
            phi[i] = c.phi
        return controls, phi

    def goals(self, states: np.ndarray) -> np.ndarray:
        return np.array([self.law.goal(i, states) for i in range(self.n)])

    def step_limit(self, states: np.ndarray, controls: np.ndarray) -> float:
        speed = float(np.max(np.abs(controls[:, 0])))
        rate = float(np.max(np.abs(controls[:, 1])))
        return min(
            self.max_disp / speed if speed > 0 else math.inf,
            self.max_rot / rate if rate > 0 else math.inf,
        )

    def step(self, states: np.ndarray, controls: np.ndarray, h: float) -> np.ndarray:
        out = states.copy()
        theta = states[:, 2]
        out[:, 0] += h * controls[:, 0] * np.cos(theta)
        out[:, 1] += h * controls[:, 0] * np.sin(theta)
        out[:, 2] = [wrap_angle(a) for a in theta + h * controls[:, 1]]
        return out


class _FingerRun(_SteppedRun):
    state_dim = 2
    goal_dim = 2

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        d_max = min(a.sector.d_max for a in self.scenario.agents if a.sector is not None)
        self.max_disp = self.scenario.integrator.max_displacement or 1e-3 * d_max
        self._goals = np.array([a.goal for a in self.scenario.agents], dtype=float)

    def evaluate(self, states: np.ndarray) -> tuple[np.ndarray, list[float]]:
        controls = np.empty((self.n, 2))
        phi = [0.0] * self.n
        for i in range(self.n):
            value = self.law.evaluate(i, states)
            controls[i] = -self.law.params.K * value.gradient
            phi[i] = value.phi
        return controls, phi

    def goals(self, states: np.ndarray) -> np.ndarray:
        return self._goals

    def step_limit(self, states: np.ndarray, controls: np.ndarray) -> float:
        speed = float(np.max(np.linalg.norm(controls, axis=1)))
        return self.max_disp / speed if speed > 0 else math.inf

    def step(self, states: np.ndarray, controls: np.ndarray, h: float) -> np.ndarray:
        # Heun's method (explicit trapezoid): law (12) is smooth, so the second-order step
        # follows the curved paths around the d_min disc far closer than Euler (8e-5 m off
        # a converged RK4 path at 2e-5 m per step in s0-fingers-dmin; 6e-7 m now). Raises
        # ConstraintViolation when the predictor leaves the free space (the step is halved).
        predicted, _ = self.evaluate(states + h * controls)
        if not self.accept(controls, predicted):
            # the Euler predictor is past the stability limit; Heun's own amplification
            # (1 - h L + (h L)^2 / 2) never turns negative, so accept() could not see it
            raise _StepRejected
        return states + (0.5 * h) * (controls + predicted)

    def accept(self, controls: np.ndarray, new_controls: np.ndarray) -> bool:
        # Law (12) is a smooth gradient flow, stiff near the barriers: an Euler step past
        # the stability limit reverses the velocity. Rejecting it (and halving) keeps the
        # step stable and stops the fingers' numerical chattering at an interior minimum.
        return bool(np.all(np.einsum("ij,ij->i", controls, new_controls) >= 0.0))


class _DynamicRun(_Run):
    """Sample and hold at ``dt`` with exact velocity integration (module docstring)."""

    state_dim = 4
    goal_dim = 3

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        from dualnav.navigation.dynamic import ThetaNhRate

        self.rates = [ThetaNhRate() for _ in range(self.n)]
        self.max_disp = self.scenario.integrator.max_displacement or 1e-3
        self.reading = self.law.params.reading
        self._goals = np.array([a.goal for a in self.scenario.agents], dtype=float)
        self._radii = np.array([a.radius for a in self.scenario.agents], dtype=float)
        self._r_w = self.law.params.workspace_radius
        # control periods per output row, and the period [s]: dt split into equal parts
        self.holds = max(1, math.ceil(self.scenario.dt / MAX_CONTROL_PERIOD - 1e-9))
        self.period = self.scenario.dt / self.holds

    def sample(self, states: np.ndarray) -> list[Any]:
        out = []
        for i in range(self.n):
            # omega is affine in the rate (law 6): one evaluation gives theta_nh and the rest.
            c = self.law.control(i, states, 0.0)
            rate = self.rates[i].update(c.theta_nh, self.period)
            if rate:  # dataclasses.replace, without its field-by-field __init__
                c = frozen_from_fields(type(c), {**vars(c), "omega": c.omega + rate})
            out.append(c)
        return out

    def loop(self) -> None:
        states = self.scenario.start_states()
        self.tracker.update(states[:, :2], None)
        for row, t in enumerate(self.times):
            for k in range(self.holds):
                now = float(t) + k * self.period
                try:
                    controls = self.sample(states)
                except ConstraintViolation as exc:
                    self.status = "collision"
                    self.message = f"at t = {now:.6g} s: {exc}"
                    return
                if k == 0:
                    self.recorder.add(
                        float(t),
                        states,
                        [c.phi for c in controls],
                        np.array([[c.u, c.omega] for c in controls]),
                        self._goals,
                    )
                    if row + 1 == len(self.times):
                        return
                states = self.hold(states, controls, now, self.period)
                if self.status != "completed":
                    return
                self.report(now + self.period)  # within a row too: dt may be long

    def hold(self, states: np.ndarray, controls: list[Any], t: float, period: float) -> np.ndarray:
        """Integrate one control period from ``t`` [s] with the control held (velocity exactly)."""
        v = states[:, 3].copy()
        a = np.array([c.damping for c in controls])
        b = np.array([c.drive for c in controls])
        omega = np.array([c.omega for c in controls])
        v_inf = np.where(a > 0, b / np.where(a > 0, a, 1.0), 0.0)
        speed_bound = float(np.max(np.maximum(np.abs(v), np.abs(v_inf)) + np.abs(b) * period))
        sub_steps = max(
            speed_bound * period / self.max_disp,
            float(np.max(np.abs(omega))) * period / 0.01,
        )
        if not sub_steps <= MAX_STEPS_PER_SAMPLE:  # also inf and NaN: no ceil of those
            self._diverged(t, states, np.column_stack([v, omega]))
            return states
        n_sub = max(1, math.ceil(sub_steps))
        tau = period / n_sub
        x = states.copy()
        tracker = self.tracker
        last = np.array(tracker._last_stored, dtype=float)
        done = 0
        while done < n_sub:  # compiled, interrupted only to store a plot point or stop
            reached, flags = substeps(
                x, a, b, omega, tau, done, n_sub, self.reading == "R0", self._r_w**2,
                self._radii, tracker._centers, tracker._obstacle_radii, tracker.path_length,
                tracker.min_agent_distance, tracker.min_obstacle_clearance, last,
                tracker._store_distance,
            )  # fmt: skip
            self.steps += reached - done
            done = reached
            if flags & STORE:
                tracker._last_stored = last.copy()
                tracker.dense_path.append(tracker._last_stored)
            if flags & COLLISION:
                self.status = "collision"
                self.message = "two agents collided or an agent left the workspace"
                return x
        return x


_LAW_RUNNERS: dict[str, type[_Run]] = {
    "nonholonomic": _NonholonomicRun,
    "fingers": _FingerRun,
    "dynamic": _DynamicRun,
}
