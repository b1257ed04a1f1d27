"""What every estimator shares: inputs, outputs, sensor figures and the common base."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.validation import InvalidParameter, each, non_negative, positive
from friwalk_mj.controllers.walker import WalkerParams


class TruthSample(NamedTuple):
    """What the oracle passes through. ``friwalk_mj.plant.GroundTruth`` has the same fields."""

    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float


class EstimatorInput(NamedTuple):
    """The estimators' input at one control tick.

    counts_left, counts_right: encoder counts at t_k (angle = counts * encoder_resolution).
    level_left, level_right, hold: the brake command held over the period that just ended.
    truth: anything with ``wheel_speed_left/right`` and ``tau_h_left/right`` (a ``TruthSample``
        or a ``GroundTruth``); read by ``oracle`` only.
    accel_x, accel_y: the accelerometer's forward and leftward specific force, the mean over
        the period that just ended [m/s^2] (NaN: no accelerometer); gyro_z: the gyroscope's
        yaw rate at t_k [rad/s] (NaN: no gyroscope). Read by ``adaptive`` only.
    """

    counts_left: int
    counts_right: int
    level_left: float = 0.0
    level_right: float = 0.0
    hold: bool = False
    truth: Any = None
    accel_x: float = math.nan
    accel_y: float = math.nan
    gyro_z: float = math.nan


class Estimate(NamedTuple):
    """Wheel speeds [rad/s] and human wheel torques [N m], and what the estimator's model
    assumes of the walker and its floor.

    tau_h_left/right are the person's torques; tau_g_left/right the wheel torques of gravity on
    a slope (docs/method.md, section 7), which the guidance adds to the person's to get the
    thrust the brakes work against. slip: the wheels are slipping on the floor (the wheel
    model and its torques are not to be trusted this tick). payload_mass [kg], payload_x [m]:
    the load the model carries and its position ahead of the axle; slope [rad]: the floor's
    inclination, whatever its direction. The estimators with a fixed nominal model report no
    gravity, no slip, no payload and a level floor.
    """

    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float
    tau_g_left: float = 0.0
    tau_g_right: float = 0.0
    slip: bool = False
    payload_mass: float = 0.0
    payload_x: float = 0.0
    slope: float = 0.0


@dataclass(frozen=True)
class EstimatorParams:
    """Sensor figures and the process-noise design of the estimators (module docstring).

    Attributes:
        encoder_resolution: encoder quantisation step q [rad] (paper: 0.01 deg), > 0.
        encoder_noise: half-width n of the uniform encoder noise [rad] (paper: 0.01 deg).
        torque_std: standard deviation s of the person's torque variation per wheel [N m], > 0.
        push_bandwidth: bandwidth f_h of the person's push [Hz], > 0.
        accel_noise: accelerometer white-noise standard deviation per reading [m/s^2], > 0.
        gyro_noise: gyroscope white-noise standard deviation per reading [rad/s], > 0.
            Both IMU figures are the sensors' (``SensorParams``); a perfect IMU is given the
            smallest figure a real one has rather than zero, so that the slip test's gate
            stays a gate.
    """

    encoder_resolution: float = math.radians(0.01)
    encoder_noise: float = math.radians(0.01)
    torque_std: float = 0.2
    push_bandwidth: float = 1.0
    accel_noise: float = 0.05
    gyro_noise: float = 0.005

    def __post_init__(self) -> None:
        each(
            "estimator",
            positive,
            self,
            "encoder_resolution",
            "torque_std",
            "push_bandwidth",
            "accel_noise",
            "gyro_noise",
        )
        non_negative("estimator", "encoder_noise", self.encoder_noise)

    @property
    def encoder_variance(self) -> float:
        """R_enc = q^2/12 + n^2/3 [rad^2]: rounding plus uniform noise."""
        return self.encoder_resolution**2 / 12.0 + self.encoder_noise**2 / 3.0

    @property
    def torque_rate_density(self) -> float:
        """sigma_tau = s sqrt(4 pi f_h) [N m / s^(1/2)]: the random walk bounding the push's rate."""
        return self.torque_std * math.sqrt(4.0 * math.pi * self.push_bandwidth)


def encoder_speed_resolution(encoder_resolution: float, dt: float) -> float:
    """One encoder count per control period, q / dt [rad/s]: the slowest wheel speed an encoder
    read every ``dt`` [s] resolves. The one definition used by the estimators and the guidance."""
    return encoder_resolution / dt


class Estimator(Protocol):
    """One estimator instance per run; ``step`` once per control tick."""

    kind: str

    def reset(self) -> None:
        """Forget everything; the next ``step`` starts at rest."""
        ...

    def step(self, inp: EstimatorInput) -> Estimate:
        """Process the readings of one tick and return the current estimate."""
        ...


class EstimatorBase(ABC):
    """What every estimator holds: the walker, the period, the figures and the brake model."""

    kind = ""

    def __init__(
        self, walker: WalkerParams, dt: float, params: EstimatorParams, brake: BrakeModel
    ) -> None:
        positive("estimator", "dt", dt)
        self.walker, self.dt, self.params, self.brake = walker, dt, params, brake
        self.speed_resolution = encoder_speed_resolution(params.encoder_resolution, dt)

    @abstractmethod
    def reset(self) -> None:
        """Forget everything; the next ``step`` starts at rest."""

    @abstractmethod
    def step(self, inp: EstimatorInput) -> Estimate:
        """Process the readings of one tick and return the current estimate."""


def check_levels(inp: EstimatorInput) -> None:
    """Brake levels of the input in [0, 1] (InvalidParameter otherwise, NaN included)."""
    if not (0.0 <= inp.level_left <= 1.0 and 0.0 <= inp.level_right <= 1.0):
        raise InvalidParameter(
            f"brake levels must lie in [0, 1], got {inp.level_left!r}, {inp.level_right!r}"
        )
