"""The vectorised sensors (``Sensors.read_batch``) equal their scalar ``read`` walker by walker
and tick by tick to the bit: every measurement, the generators' streams after each tick, with
random figures (zero ones included, which draw nothing), turn-on biases, tilted floors (whose
gravity the accelerometer reads), noisy headings that need wrapping, and readings taken in
groups that change from tick to tick. A non-finite wheel angle and a subclass are refused, and
the refusal changes nothing."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest

from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.plant import GroundTruth, Pose
from friwalk_mj.sensors import Measurement, SensorParams, Sensors
from friwalk_mj.walker_spec import GRAVITY

DT = 0.01


def _bits(measurement: Measurement) -> list[Any]:
    return [v if isinstance(v, int) else struct.pack("<d", v) for v in measurement]


def _params(rng: np.random.Generator) -> SensorParams:
    def figure(scale: float) -> float:
        return float(rng.choice([0.0, scale, rng.uniform(0.0, 3.0 * scale)]))

    return SensorParams(
        encoder_resolution_deg=float(rng.choice([0.01, rng.uniform(0.001, 2.0)])),
        encoder_noise_deg=figure(0.01),
        imu_accel_noise=figure(0.05),
        imu_accel_bias=figure(0.02),
        imu_gyro_noise=figure(0.005),
        imu_gyro_bias=figure(0.01),
        pose_noise_xy=figure(0.01),
        pose_noise_theta=figure(1.0),  # up to 3 rad: headings that need wrapping
    )


def _gravity(rng: np.random.Generator) -> tuple[float, float, float]:
    if rng.uniform() < 0.4:
        return (0.0, 0.0, -GRAVITY)
    slope, direction = rng.uniform(-0.15, 0.15), rng.uniform(-math.pi, math.pi)
    g = GRAVITY * math.sin(slope)
    return (g * math.cos(direction), g * math.sin(direction), -GRAVITY * math.cos(slope))


def _truth(rng: np.random.Generator, tick: int) -> GroundTruth:
    def value(scale: float) -> float:
        return float(rng.choice([0.0, -0.0, rng.normal(0.0, scale)]))

    theta = float(rng.choice([math.pi, -math.pi, rng.uniform(-math.pi, math.pi)]))
    return GroundTruth(
        tick * DT,
        Pose(value(5.0), value(5.0), theta),
        value(1.0),
        value(1.0),
        value(100.0),
        value(100.0),
        value(10.0),
        value(10.0),
        0.0,
        0.0,
        0.0,
        0.0,
        float(rng.uniform()),
        float(rng.uniform()),
        value(0.05),
    )


def _twins(seed: int, n: int) -> tuple[list[Sensors], list[Sensors]]:
    rng = np.random.default_rng(seed)
    specs = [(_params(rng), _gravity(rng), int(rng.integers(2**32))) for _ in range(n)]
    silent = SensorParams(encoder_noise_deg=0.0, imu_accel_noise=0.0, imu_gyro_noise=0.0)
    specs[-1] = (silent, *specs[-1][1:])  # a walker whose sensors draw nothing
    return tuple(  # type: ignore[return-value]
        [Sensors(p, np.random.default_rng(s), DT, g) for p, g, s in specs] for _ in range(2)
    )


@pytest.mark.parametrize("seed", range(4))
def test_read_batch_equals_read_to_the_bit(seed: int) -> None:
    scalar, batched = _twins(seed, 24)
    rng = np.random.default_rng(100 + seed)
    for tick in range(40):
        # A changing group: walkers that finish or skip a tick leave it, as in the engine.
        group = [i for i in range(len(scalar)) if rng.uniform() < 0.8]
        truths = [_truth(rng, tick) for _ in group]
        expected = [scalar[i].read(truth) for i, truth in zip(group, truths, strict=True)]
        got = Sensors.read_batch([batched[i] for i in group], truths)
        for want, have in zip(expected, got, strict=True):
            assert type(have.encoder_counts_left) is int and type(have.accel_x) is float
            assert _bits(have) == _bits(want), (tick, want, have)
    for one, two in zip(scalar, batched, strict=True):  # the streams are where read left them
        assert one._rng.random() == two._rng.random()
        assert one._rng_y.random() == two._rng_y.random()


def test_a_tilted_floor_and_wrapped_headings_are_among_the_cases() -> None:
    """The equality test above covers the branches it is meant to: tilted floors, headings
    that the noise takes past pi, walkers without dither and without any noise."""
    scalar, _ = _twins(0, 24)
    assert any(s._gravity != (0.0, 0.0) for s in scalar)
    assert any(s._gravity == (0.0, 0.0) for s in scalar)
    assert any(s.params.pose_noise_theta > 1.0 for s in scalar)
    assert any(s.params.encoder_noise_deg == 0.0 for s in scalar)
    assert any(s._normals == 0 for s in scalar)
    assert any(s.params.imu_accel_noise == 0.0 and s.params.imu_gyro_noise > 0.0 for s in scalar)


def test_a_non_finite_wheel_angle_is_refused_and_changes_nothing() -> None:
    untouched, batched = _twins(7, 3)
    rng = np.random.default_rng(3)
    truths = [_truth(rng, 0) for _ in range(3)]
    bad = truths[1]._replace(wheel_angle_right=math.nan)
    with pytest.raises(ValueError, match="wheel angle"):
        Sensors.read_batch(batched, [truths[0], bad, truths[2]])
    for one, two in zip(untouched, batched, strict=True):
        assert one._rng.random() == two._rng.random()
        assert two._previous is None
    with pytest.raises(ValueError):  # read refuses it too (its count)
        Sensors(SensorParams(), np.random.default_rng(0), DT).read(bad)


def test_a_subclass_that_reads_otherwise_is_not_batchable() -> None:
    class Stuck(Sensors):
        def read(self, truth: GroundTruth) -> Measurement:
            return super().read(truth._replace(wheel_angle_left=0.0))

    stuck = Stuck(SensorParams(), np.random.default_rng(0), DT)
    plain = Sensors(SensorParams(), np.random.default_rng(0), DT)
    assert plain.batchable and not stuck.batchable
    with pytest.raises(InvalidParameter, match="read_batch"):
        Sensors.read_batch([plain, stuck], [_truth(np.random.default_rng(1), 0)] * 2)
