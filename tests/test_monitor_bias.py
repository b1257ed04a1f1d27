"""The safety monitor's encoder check against a biased gyroscope (``controllers/monitor.py``).

A cheap MEMS gyro's turn-on bias (0.05-0.2 rad/s; ``sensors.imu_gyro_bias`` is the standard
deviation of a per-seed draw) reaches the check's 0.15 rad/s threshold. Taken raw, it read as
a broken encoder on nearly every tick and the guidance stayed released for the whole walk; the
monitor now takes off the bias of its start-up calibration (the gyro's readings while the
walker stands at switch-on), learnt there only, so that true encoder faults stay detected.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.assembly import simulate
from friwalk_mj.controllers.brakes import ViscousBrake
from friwalk_mj.controllers.monitor import (
    GyroCalibration,
    Health,
    MonitorInputs,
    MonitorParams,
    MonitorState,
    gyro_calibration_step,
    initial_monitor_state,
    monitor_step,
)
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.loop import RunResult
from friwalk_mj.model import walker_params

WALKER = walker_params()
PARAMS = MonitorParams()
DT = 0.01
BRAKE = ViscousBrake()
# The gyro's turn-on bias the draws at sensors.imu_gyro_bias = 0.2 give seeds 1 and 2.
DRAWN = {1: -0.2673, 2: -0.1901}


def _inputs(gyro: float, w_l: float, w_r: float, valid: bool = True) -> MonitorInputs:
    return MonitorInputs(valid, None, gyro, w_l, w_r, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0))


def _step(state: MonitorState, inputs: MonitorInputs) -> tuple[MonitorState, Health]:
    return monitor_step(PARAMS, WALKER, DT, state, inputs, BRAKE)


def _yaw(w_l: float, w_r: float) -> float:
    return WALKER.r * (w_r - w_l) / WALKER.d


# --- the walks -----------------------------------------------------------------------------


def _walk(overrides: list[str]) -> RunResult:
    base = scenarios.get("paper-cooperative")
    return simulate(scenarios.with_overrides(base, ["plant=unicycle", *overrides]))


@pytest.mark.parametrize("estimator", ["coupled", "adaptive"])
@pytest.mark.parametrize("seed", [1, 2])
def test_a_biased_gyro_no_longer_releases_the_guidance(seed: int, estimator: str) -> None:
    """Bias 0.2 (draws -0.267 and -0.190 rad/s): before, an encoder fault on 99.9 % of the ticks,
    the guidance released and no braking (0 J); now no encoder fault, the guidance in control
    and braking as with an unbiased gyro (2.2-3.0 J on this path)."""
    run = _walk(["sensors.imu_gyro_bias=0.2", f"seed={seed}", f"estimator={estimator}"])
    m, faults = run.metrics, run.metrics["faults"]
    assert m["completed"]
    assert int(np.sum(run.series["detected_encoder"])) == 0
    assert faults["encoder"]["false_alarm_ticks"] == 0
    assert faults["degraded_fraction"] < 0.01
    assert m["brake_energy_J"] > 1.5


@pytest.mark.parametrize("kind", ["stuck", "dropout"])
@pytest.mark.parametrize("seed", [1, 2])
def test_encoder_faults_are_detected_as_fast_with_a_biased_gyro(seed: int, kind: str) -> None:
    """A stuck or dropped-out encoder at t = 10 s with the gyro biased by 0.2 rad/s: detected
    as soon as with an unbiased gyro (within a tick), and no false alarm before."""
    base = ["duration=16", f"faults.encoder.kind={kind}", "faults.encoder.start=10", f"seed={seed}"]
    detected = {}
    for bias in (0.0, 0.2):
        report = _walk([*base, f"sensors.imu_gyro_bias={bias}"]).metrics["faults"]["encoder"]
        assert report["injected_from_s"] == pytest.approx(10.0, abs=0.011)
        assert report["detected_s"] is not None
        assert report["false_alarm_ticks"] == 0
        detected[bias] = report["detected_s"] - report["injected_from_s"]
    assert detected[0.2] <= 0.1
    assert detected[0.2] == pytest.approx(detected[0.0], abs=DT + 1e-9)


# --- the calibration, tick by tick ---------------------------------------------------------


def test_the_bias_is_the_mean_of_the_start_up_rest_and_frozen_once_the_walker_moves() -> None:
    """50 ticks at rest (the estimate's wheel speeds within noise), then a straight walk: the
    bias is the rest readings' mean, and the biased gyro agrees with the encoders."""
    rng = np.random.default_rng(0)
    bias = 0.2
    state = initial_monitor_state()
    readings = []
    for _ in range(50):
        g = bias + float(rng.normal(0.0, 0.003))
        readings.append(g)
        state, health = _step(state, _inputs(g, *rng.uniform(-0.03, 0.03, 2).tolist()))
        assert not health.encoder_fault
    assert state.gyro.calibrating and state.gyro.readings == 50
    assert state.gyro.first == readings[0]
    assert state.gyro.bias == pytest.approx(np.mean(readings), abs=1e-12)
    learnt = state.gyro.bias
    for _ in range(300):
        state, health = _step(state, _inputs(bias + float(rng.normal(0.0, 0.005)), 6.0, 6.0))
        assert not health.encoder_fault
    assert state.gyro == GyroCalibration(False, 50, readings[0], learnt)


def test_a_stop_after_moving_teaches_nothing_and_a_stuck_pivot_is_flagged() -> None:
    """After the walk has started, the encoders reading rest while the gyro turns is what a
    stuck encoder shows when the walker pivots about the other wheel (whose count does not move
    either): the bias stays what the start-up rest gave, and the check flags the encoder."""
    bias = -0.19
    state, _ = _step(initial_monitor_state(), _inputs(bias, 0.0, 0.0))
    state, _ = _step(state, _inputs(bias + _yaw(5.0, 6.0), 5.0, 6.0))  # it moves
    frozen = state.gyro
    assert frozen == GyroCalibration(False, 1, bias, bias)
    pivot = _yaw(0.0, 4.0)  # 0.8 rad/s about the left wheel, the right encoder stuck
    flagged = []
    for _ in range(20):
        state, health = _step(state, _inputs(bias + pivot, 0.0, 0.0))
        flagged.append(health.encoder_fault)
        assert state.gyro == frozen
    assert flagged.index(True) == PARAMS.consistency_ticks - 1
    # A quiet stop is no different: nothing is learnt after the first motion.
    for _ in range(200):
        state, health = _step(state, _inputs(bias + 0.01, 0.0, 0.0))
        assert state.gyro == frozen


def test_an_encoder_stuck_from_switch_on_cannot_teach_the_turning() -> None:
    """The encoders read rest from the first tick (stuck) while the person turns the walker at
    once (the gyro ramps at 1.5 rad/s^2): the calibration ends when the gyro leaves its band, so
    the bias is off by less than the band, and the check flags the encoder once the turn is
    beyond the threshold plus that."""
    bias = 0.15
    state = initial_monitor_state()
    flagged_at = None
    for k in range(60):
        omega = 1.5 * k * DT
        state, health = _step(state, _inputs(bias + omega, 0.0, 0.0))
        if health.encoder_fault and flagged_at is None:
            flagged_at = k
    assert not state.gyro.calibrating
    assert abs(state.gyro.bias - bias) <= PARAMS.gyro_rest_band
    assert state.gyro.readings == 2  # 0 and 0.015 rad/s; 0.03 leaves the band
    # |0 - (omega + bias - learnt)| > 0.15 from omega > 0.1575, k = 11; flagged 4 ticks later.
    assert flagged_at == 11 + PARAMS.consistency_ticks - 1


def test_the_first_tick_alone_calibrates_a_walk_that_starts_at_once() -> None:
    """Every registered scenario's person pushes from the first tick: the bias is the first
    reading; a second tick whose wheels move, or whose gyro leaves the band, ends the rest."""
    g0 = -0.2658
    cal = gyro_calibration_step(PARAMS, GyroCalibration(), _inputs(g0, 0.0, 0.0))
    assert cal == GyroCalibration(True, 1, g0, g0)
    moving = gyro_calibration_step(PARAMS, cal, _inputs(g0, 0.08, -0.03))
    turning = gyro_calibration_step(PARAMS, cal, _inputs(g0 - 0.03, 0.0, 0.0))
    assert moving == turning == GyroCalibration(False, 1, g0, g0)


@pytest.mark.parametrize(
    "first",
    [
        _inputs(math.nan, 0.0, 0.0),
        _inputs(0.2, 0.0, 0.0, valid=False),
        _inputs(0.2, math.nan, 0.0),
        _inputs(0.2, 0.0, 1.0),
    ],
    ids=["no gyro", "no encoder reading", "no wheel speed", "moving"],
)
def test_without_a_rest_reading_the_gyro_is_taken_as_unbiased(first: MonitorInputs) -> None:
    """No rest reading at the first tick: no calibration for the run, and the check takes the
    gyro raw, as before (a bias beyond the threshold then gives false alarms: a released
    walker, the safe side)."""
    state, _ = _step(initial_monitor_state(), first)
    assert state.gyro == GyroCalibration(False, 0, 0.0, 0.0)
    for _ in range(PARAMS.consistency_ticks):
        state, health = _step(state, _inputs(0.2, 6.0, 6.0))
    assert state.gyro.bias == 0.0 and health.encoder_fault


@pytest.mark.parametrize("name", ["rest_wheel_speed", "gyro_rest_band"])
@pytest.mark.parametrize("value", [0.0, -0.1, math.nan, 11.0])
def test_bad_calibration_parameters_are_refused(name: str, value: float) -> None:
    with pytest.raises(InvalidParameter, match=name):
        MonitorParams(**{name: value})


def test_the_draws_the_walks_rely_on() -> None:
    """The walks above are at bias 0.2 with the draws of seeds 1 and 2 beyond the threshold."""
    from friwalk_mj.assembly import make_loop

    for seed, want in DRAWN.items():
        scenario = scenarios.with_overrides(
            scenarios.get("paper-cooperative"),
            ["plant=unicycle", "sensors.imu_gyro_bias=0.2", f"seed={seed}"],
        )
        drawn = make_loop(scenario).sensors.gyro_bias
        assert drawn == pytest.approx(want, abs=1e-4)
        assert abs(drawn) > PARAMS.consistency_threshold
