"""The walker's on-board computer for one control tick: estimation, monitoring, the controller.

It sees only what a real walker measures (encoder counts, IMU, a localisation fix, the brake
drivers' feedback), after fault injection, and returns the brake command. Between the controller
and the brakes stands the safety monitor (``controllers.monitor``): whatever the controller
asks, a fault releases or equalises the brakes. The closed loop (``friwalk_mj.loop``) owns the
plant, the person, the sensors and the injected faults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import ClassVar, NamedTuple

from friwalk_mj.controllers.estimation import Estimate, Estimator, EstimatorInput, TruthSample
from friwalk_mj.controllers.interface import (
    Controller,
    ControllerContext,
    ControllerError,
    Observation,
    as_action,
    batch_from,
)
from friwalk_mj.controllers.monitor import (
    Health,
    MonitorInputs,
    MonitorParams,
    MonitorSetup,
    initial_monitor_state,
    monitor_step,
    monitor_step_batch,
    safe_levels,
)
from friwalk_mj.controllers.walker import body_velocity
from friwalk_mj.plant import BrakeCommand
from friwalk_mj.sensors import Measurement, estimator_input

RELEASED = BrakeCommand()
NO_DIAGNOSTICS: Mapping[str, float] = {}


class OnboardTick(NamedTuple):
    """One tick's command, the controller's diagnostics, the estimate and the monitor's verdict."""

    command: BrakeCommand
    diagnostics: Mapping[str, float]
    estimate: Estimate
    health: Health
    observation: Observation


class _HeldLevels:
    """The mean brake level over a period, from the drivers' feedback at its two ends.

    A brake with lag tau_b follows lambda' = (c - lambda) / tau_b, so from the levels a0 and a1
    at the ends of a period dt the command was c = (a1 - a0 e) / (1 - e), e = exp(-dt / tau_b),
    and the mean level over the period c + (a0 - c) (tau_b / dt)(1 - e): the torque the brake
    exerted on average, what the estimators need. Without a lag the level is the feedback itself.
    The feedback, not the command, so a failed brake's real level is what the estimators use.
    """

    def __init__(self, time_constant: float, dt: float) -> None:
        self.instant = time_constant == 0.0
        if not self.instant:
            x = dt / time_constant
            self._e = math.exp(-x)
            self._m = -math.expm1(-x) / x

    def held(self, start: tuple[float, float], end: tuple[float, float]) -> tuple[float, float]:
        if self.instant:
            return end
        e, m = self._e, self._m
        out = []
        for a0, a1 in zip(start, end, strict=True):
            c = (a1 - a0 * e) / (1.0 - e)
            out.append(min(max(c + (a0 - c) * m, 0.0), 1.0))
        return out[0], out[1]


class Monitor:
    """A run's safety monitor: its setup (``controllers.monitor.MonitorSetup``) and its state
    between ticks, stepped by the pure ``monitor_step`` (:meth:`step`) or, for many walkers at
    once, ``monitor_step_batch`` (:meth:`step_batch`, to the bit of :meth:`step`)."""

    batch_from: ClassVar[int | None] = None
    """:meth:`step_batch` never paid inside the batched engine, so the engine steps monitors
    by :meth:`step`: the monitor stage cost 33-34, 15-16 and 9.8-10 us per walker-tick with it
    at N = 8, 32 and 128 against 10-11, 9 and 9 us by :meth:`step` (``bench_batch``'s
    ``batch.monitor_stage_us``, two runs): a fixed ~0.2 ms per call, and gathering the states
    and inputs and building each walker's state and health cost about what the checks on
    arrays save. The form is there for the engine that keeps its walkers' state in arrays."""

    def __init__(self, setup: MonitorSetup) -> None:
        self.setup = setup
        self.state = initial_monitor_state()

    def step(self, inputs: MonitorInputs) -> Health:
        """One tick's evidence checked; this tick's health."""
        s = self.setup
        self.state, health = monitor_step(s.params, s.walker, s.dt, self.state, inputs, s.brake)
        return health

    @classmethod
    def step_batch(
        cls, monitors: Sequence[Monitor], inputs: Sequence[MonitorInputs]
    ) -> list[Health]:
        """:meth:`step` of N monitors at once, each on its own ``inputs``; the states are
        written back only once every walker's is computed."""
        states, healths = monitor_step_batch(
            [m.setup for m in monitors], [m.state for m in monitors], inputs
        )
        for monitor, state in zip(monitors, states, strict=True):
            monitor.state = state
        return healths


class Onboard:
    """Estimator, monitor and controller of one run, with their explicit states.

    Args:
        context: the walker, path, brake, period and speed resolution the controller knows
            (the context its factory was given).
        estimator: the run's estimator (``controllers.estimation.make_estimator``).
        monitor: thresholds of the fault checks.
        controller: the controller (its factory already called with ``context``).
    """

    def __init__(
        self,
        context: ControllerContext,
        estimator: Estimator,
        monitor: MonitorParams,
        controller: Controller,
    ) -> None:
        self._context = context
        self._estimator = estimator
        self._controller = controller
        self._monitor = Monitor(MonitorSetup(monitor, context.walker, context.dt, context.brake))
        # A bad batch_from fails the run here, not a tick.
        for part in (controller, estimator, self._monitor):
            batch_from(part)
        self._last_estimate = Estimate(0.0, 0.0, 0.0, 0.0)
        self._restart = False
        self._encoder_fault = False
        self._command = RELEASED
        self._lag = _HeldLevels(context.brake.time_constant, context.dt)
        self._feedback = (0.0, 0.0)
        self._diagnostic_names: frozenset[str] | None = None
        self._s: float | None = None
        self._health = Health(None, False, False, False, False, False, False, False, None)

    @property
    def context(self) -> ControllerContext:
        """The context the run's controller was made with."""
        return self._context

    @property
    def controller(self) -> Controller:
        """The run's controller (what :meth:`decide` steps)."""
        return self._controller

    def _observe(self, t: float, pose: tuple[float, float, float], est: Estimate) -> Observation:
        """The controller's view: the known pose against the closest path point."""
        path, walker = self._context.path, self._context.walker
        x, y, theta = pose
        self._s = s = path.project_start(x, y) if self._s is None else path.project(x, y, self._s)
        _, l, theta_tilde = path.frenet(x, y, theta, s)
        w_l, w_r = est.wheel_speed_left, est.wheel_speed_right
        v, omega = body_velocity(w_l, w_r, walker.r, walker.d)
        return Observation(
            t, x, y, theta, w_l, w_r, est.tau_h_left, est.tau_h_right, v, omega,
            s, l, theta_tilde, path.curvature(s), path.length,
            est.tau_g_left, est.tau_g_right, est.slip,
        )  # fmt: skip

    def observe(
        self, measured: Measurement, encoder_valid: bool, pose_valid: bool, oracle: TruthSample
    ) -> Observation:
        """The first half of a tick: estimation and monitoring on this tick's (fault-injected)
        measurements; returns the controller's observation. ``oracle`` is the plant's truth for
        the oracle estimator only. It is :meth:`estimator_input`, the estimator's step and
        :meth:`observe_estimate` (a batched engine steps many walkers' estimators between the
        two: ``friwalk_mj.batch``)."""
        inp = self.estimator_input(measured, encoder_valid, oracle)
        estimate = None if inp is None else self._estimator.step(inp)
        return self.observe_estimate(measured, encoder_valid, pose_valid, estimate)

    @property
    def monitor(self) -> Monitor:
        """The run's safety monitor (what :meth:`observe_estimate` steps on
        :meth:`monitor_inputs`)."""
        return self._monitor

    @property
    def estimator(self) -> Estimator:
        """The run's estimator (what :meth:`observe` steps on :meth:`estimator_input`)."""
        return self._estimator

    def estimator_input(
        self, measured: Measurement, encoder_valid: bool, oracle: TruthSample
    ) -> EstimatorInput | None:
        """The estimator's input this tick, or None without a valid encoder reading (the last
        estimate then stands, and the filter starts again at the next reading); restarts the
        estimator at the first reading after a fault."""
        feedback = (measured.brake_level_left, measured.brake_level_right)
        held, self._feedback = self._lag.held(self._feedback, feedback), feedback
        if not encoder_valid:
            return None
        if self._restart:
            self._estimator.reset()
            self._restart = False
        return estimator_input(measured, self._command.hold, truth=oracle, levels=held)

    def observe_estimate(
        self,
        measured: Measurement,
        encoder_valid: bool,
        pose_valid: bool,
        estimate: Estimate | None,
    ) -> Observation:
        """The rest of :meth:`observe` once the estimator has stepped on what
        :meth:`estimator_input` gave (``estimate``; None without a valid encoder reading, when
        the last estimate stands): the monitor, then the controller's observation. It is
        :meth:`monitor_inputs`, the monitor's step and :meth:`observe_health` (a batched engine
        steps many walkers' monitors between the two)."""
        inputs = self.monitor_inputs(measured, encoder_valid, pose_valid, estimate)
        return self.observe_health(measured, self._monitor.step(inputs))

    def monitor_inputs(
        self,
        measured: Measurement,
        encoder_valid: bool,
        pose_valid: bool,
        estimate: Estimate | None,
    ) -> MonitorInputs:
        """The monitor's evidence this tick: the estimate (the last one without a valid
        encoder reading, and the estimator restarts at the next), the measured pose, the gyro
        and the brakes' command and feedback."""
        if encoder_valid:
            if estimate is None:
                raise ValueError("an encoder reading came but the estimator gave no estimate")
            self._last_estimate = estimate
        else:
            estimate, self._restart = self._last_estimate, True
        return MonitorInputs(
            encoder_valid=encoder_valid,
            pose=(measured.x, measured.y, measured.theta) if pose_valid else None,
            gyro_z=measured.gyro_z,
            wheel_speed_left=estimate.wheel_speed_left,
            wheel_speed_right=estimate.wheel_speed_right,
            tau_h_left=estimate.tau_h_left,
            tau_h_right=estimate.tau_h_right,
            commanded=(self._command.level_left, self._command.level_right),
            applied=self._feedback,
        )

    def observe_health(self, measured: Measurement, health: Health) -> Observation:
        """The rest of :meth:`observe_estimate` once the monitor has checked
        :meth:`monitor_inputs` (``health``): the controller's observation from the pose the
        monitor accepted and the last estimate."""
        if self._encoder_fault and not health.encoder_fault:
            self._restart = True  # the filter saw bad counts: start it again from the next reading
        self._encoder_fault = health.encoder_fault
        self._health = health
        pose = health.pose if health.pose is not None else (measured.x, measured.y, measured.theta)
        return self._observe(measured.t, pose, self._last_estimate)

    def decide(self, obs: Observation) -> object:
        """The run's controller's output for ``obs``.

        Raises:
            ControllerError: the controller raised (naming it and the tick).
        """
        try:
            return self._controller.step(obs)
        except Exception as error:
            raise ControllerError(
                f"controller {self._context.name!r} at t = {obs.t:.2f} s raised "
                f"{type(error).__name__}: {error}"
            ) from error

    def command(self, obs: Observation, out: object) -> OnboardTick:
        """The second half of a tick: a controller's output ``out`` for ``obs`` (the run's
        controller's, or a policy's) through the safety monitor to the brake command.

        Raises:
            ControllerError: ``out`` is not a brake command, or names a diagnostic the first
                tick's did not (naming the controller and the tick).
        """
        ctx = self._context
        health = self._health
        action = as_action(ctx.name, obs, out)
        levels = safe_levels(
            self._monitor.setup.params,
            health,
            (action.level_left, action.level_right),
            (self._command.level_left, self._command.level_right),
            ctx.dt,
        )
        hold = action.hold and not health.degraded
        self._command = BrakeCommand(levels[0], levels[1], hold)
        diagnostics = action.diagnostics if action.diagnostics is not None else NO_DIAGNOSTICS
        if self._diagnostic_names is None:  # the first tick's: the run records these
            self._diagnostic_names = frozenset(diagnostics)
        elif diagnostics.keys() != self._diagnostic_names:
            extra = sorted(set(diagnostics) - self._diagnostic_names)
            if extra:
                raise ControllerError(
                    f"controller {ctx.name!r} at t = {obs.t:.2f} s: diagnostics {extra} were "
                    f"not there at the first tick ({sorted(self._diagnostic_names)}); a run "
                    "records a fixed set of diagnostics (a missing one is recorded as NaN)"
                )
        return OnboardTick(self._command, diagnostics, self._last_estimate, health, obs)

    def step(
        self, measured: Measurement, encoder_valid: bool, pose_valid: bool, oracle: TruthSample
    ) -> OnboardTick:
        """One whole tick: :meth:`observe`, the run's controller, :meth:`command`.

        Raises:
            ControllerError: the controller raised, or returned what is not a brake command
                (naming the controller and the tick).
        """
        obs = self.observe(measured, encoder_valid, pose_valid, oracle)
        return self.command(obs, self.decide(obs))
