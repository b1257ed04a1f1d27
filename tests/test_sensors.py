"""Sensor models (friwalk_mj.sensors): encoder quantisation and noise, IMU, pose, determinism.

Statistical checks use N independent readings and bounds of 5 standard errors, so a correct
model fails them with probability < 1e-6: a sample mean has standard error sigma / sqrt(N), a
sample variance (mu_4 - sigma^4)^(1/2) / sqrt(N) (Gaussian: sigma^2 sqrt(2 / N)).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from friwalk_mj.controllers.estimation import EstimatorInput, EstimatorParams
from friwalk_mj.plant import GroundTruth, Pose
from friwalk_mj.sensors import Measurement, SensorParams, Sensors, estimator_input

DT = 0.01
Q = math.radians(0.01)


def _truth(
    angle_l=0.0, angle_r=0.0, v=0.0, omega=0.0, t=0.0, pose=(0.0, 0.0, 0.0), levels=(0.0, 0.0)
) -> GroundTruth:
    return GroundTruth(
        t=t,
        pose=Pose(*pose),
        v=v,
        omega=omega,
        wheel_angle_left=angle_l,
        wheel_angle_right=angle_r,
        wheel_speed_left=0.0,
        wheel_speed_right=0.0,
        tau_h_left=0.0,
        tau_h_right=0.0,
        tau_b_left=0.0,
        tau_b_right=0.0,
        brake_level_left=levels[0],
        brake_level_right=levels[1],
    )


def test_defaults_are_the_papers_figures() -> None:
    p = SensorParams()
    assert p.encoder_resolution_deg == 0.01 and p.encoder_noise_deg == 0.01
    assert p.encoder_resolution == pytest.approx(Q)
    assert p.pose_noise_xy == 0.0 and p.pose_noise_theta == 0.0
    figures = p.estimator_params()
    assert isinstance(figures, EstimatorParams)
    assert figures.encoder_resolution == pytest.approx(Q)
    assert figures.encoder_noise == pytest.approx(Q)
    coarse = SensorParams(encoder_resolution_deg=0.1, encoder_noise_deg=0.05).estimator_params()
    assert coarse.encoder_resolution == pytest.approx(math.radians(0.1), rel=1e-15)
    assert coarse.encoder_noise == pytest.approx(math.radians(0.05), rel=1e-15)


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(SensorParams)])
@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf])
def test_figures_are_validated(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=rf"sensors\.{field} must be finite and >=? 0"):
        SensorParams(**{field: bad})


def test_zero_resolution_is_rejected() -> None:
    with pytest.raises(ValueError, match="encoder_resolution_deg"):
        SensorParams(encoder_resolution_deg=0.0)
    with pytest.raises(ValueError, match="dt"):
        Sensors(SensorParams(), np.random.default_rng(0), 0.0)


def test_counts_are_integers_on_the_quantisation_grid() -> None:
    """Without noise, counts = nearest multiple of q: exact on grid points, +-q/2 elsewhere."""
    sensors = Sensors(SensorParams(encoder_noise_deg=0.0), np.random.default_rng(0), DT)
    for k in (-123456, -1, 0, 1, 7, 10**6):
        m = sensors.read(_truth(k * Q, -k * Q))
        assert type(m.encoder_counts_left) is int and type(m.encoder_counts_right) is int
        assert (m.encoder_counts_left, m.encoder_counts_right) == (k, -k)
    rng = np.random.default_rng(1)
    for angle in rng.uniform(-100.0, 100.0, 500):
        m = sensors.read(_truth(angle, angle))
        assert abs(m.encoder_counts_left * Q - angle) <= Q / 2 * (1 + 1e-9)
    # A coarser encoder: the step scales with the resolution.
    coarse = Sensors(SensorParams(1.0, 0.0), np.random.default_rng(0), DT)
    assert coarse.read(_truth(math.radians(2.4), math.radians(-2.6))).encoder_counts_left == 2
    assert coarse.read(_truth(math.radians(2.6), math.radians(-2.6))).encoder_counts_right == -3


def test_encoder_error_statistics_match_the_figures() -> None:
    """Error of counts * q: mean 0, variance q^2/12 + n^2/3 (random positions), |error| <= n + q/2.

    For the uniform dither plus rounding error, the fourth central moment is bounded by
    (n + q/2)^4, which gives the standard error of the sample variance used for the bound.
    """
    p = SensorParams()
    n = p.encoder_noise
    sensors = Sensors(p, np.random.default_rng(5), DT)
    angles = np.random.default_rng(6).uniform(-50.0, 50.0, 20000)
    err = np.array([sensors.read(_truth(a, -a)).encoder_counts_left * Q - a for a in angles])
    var = Q**2 / 12 + n**2 / 3
    N = len(err)
    assert np.max(np.abs(err)) <= (n + Q / 2) * (1 + 1e-9)
    assert abs(err.mean()) < 5 * math.sqrt(var / N)
    se_var = math.sqrt(((n + Q / 2) ** 4 - var**2) / N)
    assert abs(err.var() - var) < 5 * se_var
    # Without the dither the error is the rounding error alone: q^2 / 12.
    plain = Sensors(SensorParams(encoder_noise_deg=0.0), np.random.default_rng(5), DT)
    err0 = np.array([plain.read(_truth(a, a)).encoder_counts_left * Q - a for a in angles])
    assert err0.var() == pytest.approx(Q**2 / 12, rel=5 * math.sqrt(0.8 / N))


def test_dither_makes_slow_motion_visible() -> None:
    """A wheel held at 0.3 q: without noise the count never moves; with the dither its mean is 0.3."""
    angle = 0.3 * Q
    noisy = Sensors(SensorParams(), np.random.default_rng(2), DT)
    counts = np.array([noisy.read(_truth(angle, angle)).encoder_counts_left for _ in range(4000)])
    assert set(np.unique(counts)) <= {-1, 0, 1}
    assert abs(counts.mean() - 0.3) < 5 * counts.std() / math.sqrt(len(counts))
    plain = Sensors(SensorParams(encoder_noise_deg=0.0), np.random.default_rng(2), DT)
    assert plain.read(_truth(angle, angle)).encoder_counts_left == 0


def test_imu_readings() -> None:
    """accel_x = finite difference of v over the period (+ noise); gyro_z = omega + noise."""
    p = SensorParams()
    sensors = Sensors(p, np.random.default_rng(3), DT)
    first = sensors.read(_truth(v=0.5, omega=0.2))
    assert abs(first.accel_x) < 6 * p.imu_accel_noise  # no previous speed: zero-mean
    accel, gyro = [], []
    for k in range(1, 20001):
        m = sensors.read(_truth(v=0.5 + 0.3 * k * DT, omega=0.2, t=k * DT))
        accel.append(m.accel_x)
        gyro.append(m.gyro_z)
    accel, gyro = np.array(accel), np.array(gyro)
    N = len(accel)
    assert abs(accel.mean() - 0.3) < 5 * p.imu_accel_noise / math.sqrt(N)
    assert accel.std() == pytest.approx(p.imu_accel_noise, rel=5 * math.sqrt(0.5 / N))
    assert abs(gyro.mean() - 0.2) < 5 * p.imu_gyro_noise / math.sqrt(N)
    assert gyro.std() == pytest.approx(p.imu_gyro_noise, rel=5 * math.sqrt(0.5 / N))
    # Noise-free IMU: exactly the finite difference and the true rate.
    exact = Sensors(
        SensorParams(imu_accel_noise=0.0, imu_gyro_noise=0.0), np.random.default_rng(0), DT
    )
    exact.read(_truth(v=1.0))
    m = exact.read(_truth(v=1.02, omega=-0.7))
    assert m.accel_x == pytest.approx(2.0) and m.gyro_z == -0.7
    # A fresh instance has no previous speed: its first reading is exactly zero acceleration.
    fresh = Sensors(exact.params, np.random.default_rng(0), DT)
    assert fresh.read(_truth(v=3.0)).accel_x == 0.0


def test_biases_are_constant_per_instance_and_spread_as_stated() -> None:
    p = SensorParams(
        imu_accel_noise=0.0, imu_gyro_noise=0.0, imu_accel_bias=0.02, imu_gyro_bias=0.001
    )
    sensors = Sensors(p, np.random.default_rng(9), DT)
    readings = [sensors.read(_truth(v=0.4, omega=0.1)) for _ in range(5)]
    assert {r.gyro_z for r in readings} == {0.1 + sensors.gyro_bias}
    assert {r.accel_x for r in readings} == {sensors.accel_bias}
    rng = np.random.default_rng(10)
    biases = np.array([Sensors(p, rng, DT).gyro_bias for _ in range(4000)])
    assert biases.std() == pytest.approx(0.001, rel=5 * math.sqrt(0.5 / 4000))


def test_pose_noise() -> None:
    p = SensorParams(pose_noise_xy=0.02, pose_noise_theta=0.01)
    sensors = Sensors(p, np.random.default_rng(4), DT)
    rows = np.array(
        [sensors.read(_truth(pose=(1.0, -2.0, math.pi - 0.005)))[5:8] for _ in range(10000)]
    )
    N = len(rows)
    assert rows[:, 0].std() == pytest.approx(0.02, rel=5 * math.sqrt(0.5 / N))
    assert rows[:, 1].std() == pytest.approx(0.02, rel=5 * math.sqrt(0.5 / N))
    assert abs(rows[:, 0].mean() - 1.0) < 5 * 0.02 / math.sqrt(N)
    theta = rows[:, 2]
    assert np.all((theta > -math.pi) & (theta <= math.pi))  # wrapped
    unwrapped = np.where(theta < 0.0, theta + 2 * math.pi, theta)
    assert unwrapped.std() == pytest.approx(0.01, rel=5 * math.sqrt(0.5 / N))
    exact = Sensors(SensorParams(), np.random.default_rng(0), DT).read(_truth(pose=(1.0, 2.0, 0.3)))
    assert (exact.x, exact.y, exact.theta) == (1.0, 2.0, 0.3)


def test_seeded_determinism() -> None:
    p = SensorParams(
        imu_accel_bias=0.01, imu_gyro_bias=0.001, pose_noise_xy=0.01, pose_noise_theta=0.01
    )

    def run(seed: int) -> list[Measurement]:
        sensors = Sensors(p, np.random.default_rng(seed), DT)
        return [
            sensors.read(_truth(0.01 * k, 0.02 * k, v=0.1 * k, omega=0.01 * k, t=k * DT))
            for k in range(200)
        ]

    assert run(42) == run(42)
    assert run(42) != run(43)


def test_brake_feedback_is_read_from_the_truth() -> None:
    """The drivers report the levels the brakes applied (GroundTruth), noise-free, no draws."""
    sensors = Sensors(SensorParams(), np.random.default_rng(7), DT)
    twin = Sensors(SensorParams(), np.random.default_rng(7), DT)
    m = sensors.read(_truth(0.1, 0.2, v=0.3, levels=(0.25, 0.75)))
    assert (m.brake_level_left, m.brake_level_right) == (0.25, 0.75)
    plain = twin.read(_truth(0.1, 0.2, v=0.3))
    assert m[:8] == plain[:8]  # the feedback draws nothing from the generator
    assert (plain.brake_level_left, plain.brake_level_right) == (0.0, 0.0)


def test_estimator_input_carries_the_brake_feedback_and_the_hold() -> None:
    m = Measurement(0.5, 12, -3, 0.1, 0.02, 1.0, 2.0, 0.3, 0.25, 1.0, -0.4)
    inp = estimator_input(m, True, truth="t")
    assert inp == EstimatorInput(12, -3, 0.25, 1.0, True, "t", 0.1, -0.4, 0.02)
    released = estimator_input(m, False)
    assert released == EstimatorInput(12, -3, 0.25, 1.0, False, None, 0.1, -0.4, 0.02)


def test_the_encoder_dither_is_the_generators_uniform_draw() -> None:
    """The dither u ~ U(-n, n) of each count is what ``Generator.uniform(-n, n)`` draws from
    the sensors' stream, draw for draw (the seeded contract): the counts of 2000 reads equal
    those made with uniform() itself."""
    params = SensorParams(encoder_noise_deg=0.37, imu_accel_noise=0.0, imu_gyro_noise=0.0)
    sensors = Sensors(params, np.random.default_rng(11), 0.01)
    reference = np.random.default_rng(11)
    reference.spawn(1)  # as Sensors does for the leftward accelerometer axis
    q, n = params.encoder_resolution, params.encoder_noise
    for angle in np.random.default_rng(12).uniform(-30.0, 30.0, 2000).tolist():
        m = sensors.read(_truth(angle, -angle))
        want = [math.floor((a + reference.uniform(-n, n)) / q + 0.5) for a in (angle, -angle)]
        assert [m.encoder_counts_left, m.encoder_counts_right] == want
    # The identity the sensors rely on, to the bit (the floor above would hide a last bit).
    for width in (n, 1e-9, 3.7, 1e3):
        a, b = np.random.default_rng(13), np.random.default_rng(13)
        drawn = [a.uniform(-width, width) for _ in range(5000)]
        assert drawn == [-width + (width - -width) * b.random() for _ in range(5000)]
