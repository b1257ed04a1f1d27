"""The walker's on-board computer for one control tick: estimation, monitoring, the controller.

It sees only what a real walker measures (encoder counts, IMU, a localisation fix, the brake
drivers' feedback), after fault injection, and returns the brake command. Between the controller
and the brakes stands the safety monitor (``controllers.monitor``): whatever the controller
asks, a fault releases or equalises the brakes. The closed loop (``friwalk_mj.loop``) owns the
plant, the person, the sensors and the injected faults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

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
    initial_monitor_state,
    monitor_step,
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
        self._monitor_params = monitor
        self._controller = controller
        for part in (controller, estimator):  # a bad batch_from fails the run here, not a tick
            batch_from(part)
        self._monitor = initial_monitor_state()
        self._last_estimate = Estimate(0.0, 0.0, 0.0, 0.0)
        self._restart = False
        self._encoder_fault = False
        self._command = RELEASED
        self._lag = _HeldLevels(context.brake.time_constant, context.dt)
        self._feedback = (0.0, 0.0)
        self._s: float | None = None
        self._first = True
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
        self._s = s = path.project(x, y) if self._s is None else path.project(x, y, self._s)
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
        the last estimate stands): the monitor, then the controller's observation."""
        ctx = self._context
        feedback = self._feedback
        if encoder_valid:
            if estimate is None:
                raise ValueError("an encoder reading came but the estimator gave no estimate")
            self._last_estimate = estimate
        else:
            estimate, self._restart = self._last_estimate, True
        self._monitor, health = monitor_step(
            self._monitor_params,
            ctx.walker,
            ctx.dt,
            self._monitor,
            MonitorInputs(
                encoder_valid=encoder_valid,
                pose=(measured.x, measured.y, measured.theta) if pose_valid else None,
                gyro_z=measured.gyro_z,
                wheel_speed_left=estimate.wheel_speed_left,
                wheel_speed_right=estimate.wheel_speed_right,
                tau_h_left=estimate.tau_h_left,
                tau_h_right=estimate.tau_h_right,
                commanded=(self._command.level_left, self._command.level_right),
                applied=feedback,
            ),
            ctx.brake,
        )
        if self._encoder_fault and not health.encoder_fault:
            self._restart = True  # the filter saw bad counts: start it again from the next reading
        self._encoder_fault = health.encoder_fault
        self._health = health
        pose = health.pose if health.pose is not None else (measured.x, measured.y, measured.theta)
        return self._observe(measured.t, pose, estimate)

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
            ControllerError: ``out`` is not a brake command (naming the controller and the tick).
        """
        ctx = self._context
        health = self._health
        action = as_action(ctx.name, obs, out, check_diagnostics=self._first)
        self._first = False
        levels = safe_levels(
            self._monitor_params,
            health,
            (action.level_left, action.level_right),
            (self._command.level_left, self._command.level_right),
            ctx.dt,
        )
        hold = action.hold and not health.degraded
        self._command = BrakeCommand(levels[0], levels[1], hold)
        diagnostics = action.diagnostics if action.diagnostics is not None else NO_DIAGNOSTICS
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
