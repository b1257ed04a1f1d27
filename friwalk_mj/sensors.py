"""Simulated walker sensors: rear-wheel encoders, a planar IMU and (optionally noisy) localisation.

One ``Sensors.read(truth)`` per control period turns the plant's ``GroundTruth`` into what a real
walker would measure. All randomness comes from the generator passed in, so a run is
deterministic for a seed. Noise models (docs/method.md, section 7):

- Encoders: per reading and per wheel, an independent uniform noise u ~ U(-n, n) is added to the
  true wheel angle *before* quantisation, and the count is the nearest integer multiple of the
  resolution q: ``counts = floor((alpha + u) / q + 1/2)``. The angle error of ``counts * q`` is the
  dither u plus the rounding error; averaged over wheel positions its mean is zero and its
  variance q^2/12 + n^2/3 (the figures the estimators use). With the paper's figures,
  q = n = 0.01 deg, the rounding is dithered: even a wheel turning slower than one count per
  period produces counts whose running mean follows the true angle.
- Accelerometer (forward and leftward axes, at the rear-axle mid-point, in the frame of the
  floor the walker stands on): the specific force f = a - g, the point's acceleration minus
  gravity, each axis the mean over the last period: with u = (v, lateral_slip) the point's
  velocity in the body frame, a_x = u_x' - omega u_y and a_y = u_y' + omega u_x, so
  f_x = (v_k - v_{k-1}) / dt - mean(omega u_y) - mean(g_x) and
  f_y = (u_y,k - u_y,{k-1}) / dt + mean(omega v) - mean(g_y), the means by the trapezoid over
  the period's two ends, and (g_x, g_y) the floor-plane gravity (``gravity``, world) turned
  into the body frame at the heading theta, g_x = g_X cos theta + g_Y sin theta,
  g_y = -g_X sin theta + g_Y cos theta: on a slope the accelerometer reads its gravity
  component (at rest, facing downhill, f_x = -g sin(slope)). Plus white Gaussian noise of
  standard deviation ``imu_accel_noise`` per reading and axis, plus a constant turn-on bias per
  axis. The first reading has no previous state and reports gravity alone (plus noise and
  bias). The chassis' pitch on its soft contacts (a few milliradians in MuJoCo) is not in the
  model: both plants produce this same measurement from their truth.
- Gyroscope (yaw axis): true yaw rate plus white Gaussian noise of standard deviation
  ``imu_gyro_noise`` per reading plus a constant turn-on bias.
- Turn-on biases: drawn once per ``Sensors`` instance, b ~ N(0, bias^2) with the ``*_bias``
  figures as standard deviations, and held for the whole run (``accel_bias``, ``gyro_bias``;
  ``accel_bias_y`` from the leftward axis' generator).
- Pose: true x, y, theta plus white Gaussian noise (``pose_noise_xy`` on each of x and y,
  ``pose_noise_theta`` on theta; theta is wrapped to (-pi, pi]).

Draw order per read (part of the seeded contract): encoder left, encoder right, accelerometer
(forward), gyroscope, x, y, theta. The leftward accelerometer axis (its bias, then one draw per
read) draws from a generator spawned from the sensors' one, so that it leaves their stream as
it was. Zero noise figures draw nothing.

``Sensors.read_batch`` reads many walkers' sensors at once, each from its own generators in
this order, to the bit of ``read`` (for an engine that holds its walkers' states in arrays; the
batched engine of today reads by ``read``, see ``Sensors.batch_from``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact
from friwalk_mj.controllers.estimation import EstimatorInput, EstimatorParams
from friwalk_mj.controllers.validation import InvalidParameter, each, non_negative, positive, within
from friwalk_mj.plant import GroundTruth
from friwalk_mj.walker_spec import GRAVITY

# The smallest IMU noise figures the estimators assume (a perfect simulated IMU is still read
# by a real one): the resolution of a 16-bit MEMS accelerometer at +-2 g [m/s^2] and gyroscope
# at +-250 deg/s [rad/s].
MIN_ACCEL_NOISE = 6e-4
MIN_GYRO_NOISE = 1.3e-4

# Ranges of SensorParams: an encoder coarser than 10 degrees or noisier, an IMU noisier than
# 10 m/s^2 or 10 rad/s (or biased by 1 rad/s), a localisation noisier than 10 m or a half turn
# is no sensor a walker is built with.
_LIMITS = {
    "encoder_resolution_deg": (0.0, 10.0, "deg"),
    "encoder_noise_deg": (0.0, 10.0, "deg"),
    "imu_accel_noise": (0.0, 10.0, "m/s^2"),
    "imu_accel_bias": (0.0, 10.0, "m/s^2"),
    "imu_gyro_noise": (0.0, 10.0, "rad/s"),
    "imu_gyro_bias": (0.0, 1.0, "rad/s"),
    "pose_noise_xy": (0.0, 10.0, "m"),
    "pose_noise_theta": (0.0, math.pi, "rad"),
}


@dataclass(frozen=True)
class SensorParams:
    """Sensor figures.

    Attributes:
        encoder_resolution_deg: encoder quantisation step q [deg] (paper: 0.01 deg), > 0.
        encoder_noise_deg: half-width n of the uniform encoder noise [deg] (paper: +-0.01 deg).
        imu_accel_noise: accelerometer white-noise standard deviation per reading [m/s^2].
        imu_accel_bias: standard deviation of the accelerometer's turn-on bias [m/s^2].
        imu_gyro_noise: gyroscope white-noise standard deviation per reading [rad/s].
        imu_gyro_bias: standard deviation of the gyroscope's turn-on bias [rad/s].
        pose_noise_xy: localisation noise standard deviation on each of x and y [m].
        pose_noise_theta: localisation noise standard deviation on theta [rad].
    """

    encoder_resolution_deg: float = 0.01
    encoder_noise_deg: float = 0.01
    imu_accel_noise: float = 0.05
    imu_accel_bias: float = 0.0
    imu_gyro_noise: float = 0.005
    imu_gyro_bias: float = 0.0
    pose_noise_xy: float = 0.0
    pose_noise_theta: float = 0.0

    def __post_init__(self) -> None:
        each(
            "sensors",
            non_negative,
            self,
            "encoder_noise_deg",
            "imu_accel_noise",
            "imu_accel_bias",
            "imu_gyro_noise",
            "imu_gyro_bias",
            "pose_noise_xy",
            "pose_noise_theta",
        )
        positive("sensors", "encoder_resolution_deg", self.encoder_resolution_deg)
        within("sensors", self, _LIMITS)

    @property
    def encoder_resolution(self) -> float:
        """Encoder quantisation step q [rad]."""
        return math.radians(self.encoder_resolution_deg)

    @property
    def encoder_noise(self) -> float:
        """Half-width n of the uniform encoder noise [rad]."""
        return math.radians(self.encoder_noise_deg)

    def estimator_params(self) -> EstimatorParams:
        """The figures the estimators derive their noise models from (SI units)."""
        return EstimatorParams(
            encoder_resolution=self.encoder_resolution,
            encoder_noise=self.encoder_noise,
            accel_noise=max(self.imu_accel_noise, MIN_ACCEL_NOISE),
            gyro_noise=max(self.imu_gyro_noise, MIN_GYRO_NOISE),
        )


class Measurement(NamedTuple):
    """One reading of all sensors at time ``t`` [s].

    encoder_counts_left, encoder_counts_right: integer counts (angle = counts * q) [-];
    accel_x: forward specific force [m/s^2]; gyro_z: yaw rate [rad/s];
    x, y [m], theta [rad]: localisation; brake_level_left, brake_level_right: the brake
    drivers' feedback, the levels the brakes have reached at the end of the period;
    accel_y: leftward specific force [m/s^2].
    """

    t: float
    encoder_counts_left: int
    encoder_counts_right: int
    accel_x: float
    gyro_z: float
    x: float
    y: float
    theta: float
    brake_level_left: float = 0.0
    brake_level_right: float = 0.0
    accel_y: float = 0.0


class Sensors:
    """The walker's sensors, read once per control period ``dt`` [s] (see the module docstring).

    ``gravity``: the world gravity vector [m/s^2] (``WalkerSpec.gravity``: tilted on a slope);
    its floor-plane part is what the accelerometer reads of it.
    """

    batch_from: ClassVar[int | None] = None
    """:meth:`read_batch` never pays inside the batched engine, so the engine reads sensors by
    :meth:`read`: the sensor stage cost 35-36, 18-19 and 13-13.5 us per walker-tick with it at
    N = 8, 32 and 128 against 12, 12 and 11.5-12 us by :meth:`read` (``bench_batch``'s
    ``batch.sensors_stage_us``, two runs). Each walker's draws stay one generator call each
    from its own stream (3.9 us of :meth:`read`'s 8 us, timed alone at N = 128), and
    gathering the truths and handing back the measurements cost what the arithmetic on arrays
    saves; the form is there for the engine that keeps its walkers' state in arrays."""

    def __init__(
        self,
        params: SensorParams,
        rng: np.random.Generator,
        dt: float,
        gravity: tuple[float, float, float] = (0.0, 0.0, -GRAVITY),
    ) -> None:
        positive("sensors", "dt", dt)
        self.params = params
        self.dt = dt
        self._rng = rng
        self._q = params.encoder_resolution
        self._n = params.encoder_noise
        # U(-n, n) as Generator.uniform draws it, low + (high - low) u, from one random() call:
        # the same value (tests/test_sensors.py), a third of uniform()'s call cost.
        self._dither = (-self._n, self._n - -self._n)
        self._gravity = (float(gravity[0]), float(gravity[1]))
        self.accel_bias = (
            float(rng.normal(0.0, params.imu_accel_bias)) if params.imu_accel_bias else 0.0
        )
        self.gyro_bias = (
            float(rng.normal(0.0, params.imu_gyro_bias)) if params.imu_gyro_bias else 0.0
        )
        # The leftward axis draws from a generator of its own, spawned from this one (which
        # leaves this one's stream as it was): the readings of the other sensors do not move
        # when an axis is added.
        self._rng_y = rng.spawn(1)[0]
        self.accel_bias_y = (
            float(self._rng_y.normal(0.0, params.imu_accel_bias)) if params.imu_accel_bias else 0.0
        )
        self._previous: tuple[float, float, float, float, float] | None = None
        # What read_batch takes of these sensors (the figures are frozen, the biases drawn):
        # the slots of read's normal draws among (accel, gyro, x, y, theta), in read's order,
        # and the constants in the order of _BATCH_CONSTANTS.
        figures = (
            params.imu_accel_noise, params.imu_gyro_noise,
            params.pose_noise_xy, params.pose_noise_xy, params.pose_noise_theta,
        )  # fmt: skip
        slots = [i for i, figure in enumerate(figures) if figure]
        self._normals = len(slots)
        self._constants = (
            self._q, *self._dither, 1.0 if self._n > 0.0 else 0.0, *self._gravity, dt,
            self.accel_bias, self.gyro_bias, self.accel_bias_y, *figures,
            *(slots.index(i) if i in slots else 0 for i in range(len(figures))),
        )  # fmt: skip

    def _specific_force(self, truth: GroundTruth) -> tuple[float, float]:
        """(f_x, f_y) [m/s^2] over the period that ends at ``truth`` (module docstring), noise
        and bias aside."""
        g_X, g_Y = self._gravity
        theta = truth.pose.theta
        if g_X or g_Y:
            c, s = math.cos(theta), math.sin(theta)
            g_x, g_y = g_X * c + g_Y * s, -g_X * s + g_Y * c
        else:  # a level floor (the common case: no trigonometry per read)
            g_x = g_y = 0.0
        v, u, omega = truth.v, truth.lateral_slip, truth.omega
        now = (v, u, omega, g_x, g_y)
        before = self._previous if self._previous is not None else now
        self._previous = now
        v0, u0, omega0, g_x0, g_y0 = before
        dt = self.dt
        f_x = (v - v0) / dt - 0.5 * (omega * u + omega0 * u0) - 0.5 * (g_x + g_x0)
        f_y = (u - u0) / dt + 0.5 * (omega * v + omega0 * v0) - 0.5 * (g_y + g_y0)
        return f_x, f_y

    def _counts(self, angle: float) -> int:
        if self._n > 0.0:
            low, width = self._dither
            angle += low + width * self._rng.random()
        return math.floor(angle / self._q + 0.5)

    @property
    def batchable(self) -> bool:
        """Whether :meth:`read_batch` reads these sensors: this class's own reading (a
        subclass that changes it is read by its own :meth:`read`)."""
        cls = type(self)
        return all(
            getattr(cls, name) is getattr(Sensors, name)
            for name in ("read", "_counts", "_specific_force")
        )

    @classmethod
    def read_batch(
        cls, sensors: Sequence[Sensors], truths: Sequence[GroundTruth]
    ) -> list[Measurement]:
        """:meth:`read` of N :attr:`batchable` sensors at once, each on its own ``truth``: the
        same measurements and the same generator streams, to the bit. The draws are each
        walker's own, from its generators in :meth:`read`'s order; the arithmetic is
        :meth:`read`'s, in the same order, on (N,) arrays (the floor-plane gravity's sines from
        ``math`` per element, the wrap of a noisy heading by ``wrap_angles_exact``).

        Raises:
            ValueError: a wheel angle is not finite (where :meth:`read` raises on its count);
                nothing has changed.
            InvalidParameter: sensors that are not batchable.
        """
        for s in sensors:
            if not s.batchable:
                raise InvalidParameter(
                    f"{type(s).__name__} changes how sensors are read: it is read by its own "
                    "read, not read_batch"
                )
        for truth in truths:
            if not (
                math.isfinite(truth.wheel_angle_left) and math.isfinite(truth.wheel_angle_right)
            ):
                raise ValueError(f"a wheel angle is not finite at t = {truth.t} s")
        return _read_batch(sensors, truths)

    def read(self, truth: GroundTruth) -> Measurement:
        """Measure ``truth``; call exactly once per control period."""
        p, rng = self.params, self._rng
        counts_l = self._counts(truth.wheel_angle_left)
        counts_r = self._counts(truth.wheel_angle_right)

        f_x, f_y = self._specific_force(truth)
        accel = f_x + self.accel_bias
        if p.imu_accel_noise:
            accel += rng.normal(0.0, p.imu_accel_noise)
        gyro = truth.omega + self.gyro_bias
        if p.imu_gyro_noise:
            gyro += rng.normal(0.0, p.imu_gyro_noise)

        pose = truth.pose
        x, y, theta = pose.x, pose.y, pose.theta
        if p.pose_noise_xy:
            x += rng.normal(0.0, p.pose_noise_xy)
            y += rng.normal(0.0, p.pose_noise_xy)
        if p.pose_noise_theta:
            theta += rng.normal(0.0, p.pose_noise_theta)
            theta = wrap_angle(theta)
        accel_y = f_y + self.accel_bias_y
        if p.imu_accel_noise:
            accel_y += self._rng_y.normal(0.0, p.imu_accel_noise)
        return Measurement(
            truth.t,
            counts_l,
            counts_r,
            float(accel),
            float(gyro),
            x,
            y,
            theta,
            truth.brake_level_left,
            truth.brake_level_right,
            float(accel_y),
        )


_BATCH_CONSTANTS = (
    "q", "low", "width", "dither", "g_X", "g_Y", "dt", "accel_bias", "gyro_bias",
    "accel_bias_y", "accel_noise", "gyro_noise", "x_noise", "y_noise", "theta_noise",
    "accel_draw", "gyro_draw", "x_draw", "y_draw", "theta_draw",
)  # fmt: skip
# The truth's fields read_batch takes, in this order.
_BATCH_TRUTH = (
    "t", "wheel_angle_left", "wheel_angle_right", "x", "y", "theta", "v", "lateral_slip",
    "omega", "brake_level_left", "brake_level_right",
)  # fmt: skip


def _read_batch(sensors: Sequence[Sensors], truths: Sequence[GroundTruth]) -> list[Measurement]:
    """:meth:`Sensors.read_batch` once its inputs are checked."""
    n = len(sensors)
    c = dict(zip(_BATCH_CONSTANTS, np.array([s._constants for s in sensors]).T, strict=True))
    t, angle_l, angle_r, x, y, theta, v, u, omega, level_l, level_r = np.array(
        [
            (tr.t, tr.wheel_angle_left, tr.wheel_angle_right, *tr.pose, tr.v, tr.lateral_slip,
             tr.omega, tr.brake_level_left, tr.brake_level_right)
            for tr in truths
        ]
    ).T  # fmt: skip
    # The draws, each walker's from its own generators in read's order (the stream is the
    # same whether a generator gives its values one by one or in one call).
    dither = np.zeros((n, 2))
    drawn = np.zeros((n, 5))  # each walker's normal draws in its order
    normal_y = np.zeros(n)
    for i, s in enumerate(sensors):
        if s._n > 0.0:
            s._rng.random(out=dither[i])
        if s._normals:
            s._rng.standard_normal(out=drawn[i, : s._normals])
        if s.params.imu_accel_noise:
            normal_y[i] = s._rng_y.standard_normal()
    draw = np.stack([c[k] for k in _BATCH_CONSTANTS[-5:]], axis=1).astype(np.int64)
    normal = np.take_along_axis(drawn, draw, axis=1)  # by slot: accel, gyro, x, y, theta
    on = c["dither"] > 0.0
    q = c["q"]
    counts_l = np.floor(
        np.where(on, angle_l + (c["low"] + c["width"] * dither[:, 0]), angle_l) / q + 0.5
    )
    counts_r = np.floor(
        np.where(on, angle_r + (c["low"] + c["width"] * dither[:, 1]), angle_r) / q + 0.5
    )
    # The floor-plane gravity in the body frame, by math's sine and cosine (read's) where the
    # floor is tilted.
    g_X, g_Y = c["g_X"], c["g_Y"]
    g_x, g_y = np.zeros(n), np.zeros(n)
    for i in np.flatnonzero((g_X != 0.0) | (g_Y != 0.0)).tolist():
        cos, sin = math.cos(theta[i]), math.sin(theta[i])
        g_x[i], g_y[i] = g_X[i] * cos + g_Y[i] * sin, -g_X[i] * sin + g_Y[i] * cos
    now = np.stack([v, u, omega, g_x, g_y], axis=1)
    before = now.copy()
    for i, s in enumerate(sensors):
        if s._previous is not None:
            before[i] = s._previous
    v0, u0, omega0, g_x0, g_y0 = before.T
    dt = c["dt"]
    f_x = (v - v0) / dt - 0.5 * (omega * u + omega0 * u0) - 0.5 * (g_x + g_x0)
    f_y = (u - u0) / dt + 0.5 * (omega * v + omega0 * v0) - 0.5 * (g_y + g_y0)

    def noisy(value: np.ndarray, slot: int, figure: str) -> np.ndarray:
        sigma = c[figure]
        return np.where(sigma != 0.0, value + (0.0 + sigma * normal[:, slot]), value)

    accel = noisy(f_x + c["accel_bias"], 0, "accel_noise")
    gyro = noisy(omega + c["gyro_bias"], 1, "gyro_noise")
    x, y = noisy(x, 2, "x_noise"), noisy(y, 3, "y_noise")
    theta = np.where(
        c["theta_noise"] != 0.0,
        wrap_angles_exact(theta + (0.0 + c["theta_noise"] * normal[:, 4])),
        theta,
    )
    sigma_y = c["accel_noise"]
    accel_y = f_y + c["accel_bias_y"]
    accel_y = np.where(sigma_y != 0.0, accel_y + (0.0 + sigma_y * normal_y), accel_y)
    for s, previous in zip(sensors, now.tolist(), strict=True):
        s._previous = tuple(previous)
    return [
        Measurement(*row)
        for row in zip(
            t.tolist(), counts_l.astype(np.int64).tolist(), counts_r.astype(np.int64).tolist(),
            accel.tolist(), gyro.tolist(), x.tolist(), y.tolist(), theta.tolist(),
            level_l.tolist(), level_r.tolist(), accel_y.tolist(), strict=True,
        )
    ]  # fmt: skip


def estimator_input(
    measurement: Measurement,
    hold: bool,
    truth: object | None = None,
    levels: tuple[float, float] | None = None,
) -> EstimatorInput:
    """The estimators' input for one tick: this tick's encoder counts, the brake levels held
    over the period that just ended (default: the drivers' feedback), whether the holding brake
    was on over it, ``truth`` for the oracle, and the IMU's readings."""
    if levels is None:
        levels = (measurement.brake_level_left, measurement.brake_level_right)
    return EstimatorInput(
        measurement.encoder_counts_left,
        measurement.encoder_counts_right,
        levels[0],
        levels[1],
        hold,
        truth,
        measurement.accel_x,
        measurement.accel_y,
        measurement.gyro_z,
    )
