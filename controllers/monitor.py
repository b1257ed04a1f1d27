"""Fault detection and safe degradation for the brake guidance (pure; no MuJoCo).

What a walker can check without extra sensors, every control tick:

- Encoders against the gyroscope: the yaw rate the wheel speeds imply, r (a_r' - a_l') / d, must
  match the gyro's less its bias. A dropped-out encoder (no reading), a stuck one (the count
  freezes while the walker moves) or a noise burst breaks this; ``consistency_ticks``
  consecutive ticks beyond ``consistency_threshold`` flag an encoder fault. Undetectable by this
  check: a stuck encoder while the walker is (nearly) at rest, where there is nothing to be
  inconsistent with.
- The gyro's bias, which that check removes, is the monitor's own start-up calibration
  (:func:`gyro_calibration_step`, :class:`GyroCalibration`). A cheap MEMS gyro's turn-on bias
  (0.05 to 0.2 rad/s) reaches the 0.15 rad/s threshold: taken raw, it reads as a broken
  encoder on nearly every tick and the guidance stays released for the whole walk. The walker
  starts at rest (it is switched on standing; the simulation's loop starts it at rest), so the
  gyro's readings until it first moves are its bias plus noise: their mean is the bias. The
  start-up rest lasts from the first tick while each tick is a rest reading: a valid encoder
  reading with both estimated wheel speeds within ``rest_wheel_speed``, and a finite gyro
  reading within ``gyro_rest_band`` of the first one. The first tick that is not ends it for
  the run, and the bias is frozen from then on (none: the gyro is taken as unbiased, as it
  was before the calibration, and a large bias gives false alarms, i.e. a released walker,
  the safe side). Why no more than that:

  * Nothing is learnt once the walker has moved, not even at a later stop. A stop is what a
    broken encoder shows too: an encoder stuck at a constant count while the walker pivots
    about the other wheel (whose count does not change either) reads as rest while the gyro
    sees the real turning, and the estimator's first estimate after a restart (after an
    encoder fault) is at rest whatever the walker does. Learning there would take the turning
    for bias and hide the very fault the check is for; a guard on the gyro being quiet would
    bound that, not exclude it (a steady pivot is quiet). A later stop buys nothing the check
    needs: what a turn-on bias drifts within a walk (bias instability, warming up) is
    typically below 0.01 rad/s, against the 0.15 rad/s threshold. (None of the registered
    scenarios stands again after t = 0 anyway: the stop-and-go person's wheels slow below
    0.1 rad/s for a few ticks.)
  * The band on the gyro is the guard within the start-up rest: an encoder stuck from
    switch-on and a person turning the walker at once would be taken for rest by the
    encoders, but the first reading beyond ``gyro_rest_band`` of the first one ends the
    calibration, so the bias is off by at most the band plus the first reading's noise
    (0.02 rad/s plus a few times the gyro's 0.005 rad/s), whatever the encoders do. The band
    is measured from the first reading, not from the running mean, which a slow turn could
    drag along.
  * Not the estimator's bias: ``controllers.estimation.Estimate`` carries none, and the check
    supervises the encoders as the estimator sees them; a gyro bias learnt from the encoders'
    yaw rate while moving (as the adaptive estimator's slow mean and its steady-offset
    correction do) would take a stuck encoder's steady yaw error for bias and stop flagging it.
    The start-up rest needs neither the encoders to be right nor the estimator: the wheel
    speeds only end it early.

  In every registered scenario the person pushes from the first tick, so the calibration is
  the first tick's gyro reading alone (error: one reading's noise, 0.005 rad/s by default).
- Localisation against wheel odometry: the pose may change per tick by what the wheels say
  (v dt, omega dt) plus ``pose_gate_xy`` / ``pose_gate_theta``. A jump beyond the gate is
  rejected and the pose is dead-reckoned from odometry; so is a missing pose (dropout). Dead
  reckoning longer than ``max_dead_reckoning`` is a localisation fault.
- Brakes against their drivers' feedback (the level the brake actually applies, as a real brake
  driver reports from its coil current): a mismatch beyond ``brake_mismatch`` for
  ``consistency_ticks`` ticks between the feedback and the level a healthy brake would have
  reached is a brake fault. A brake with an actuator lag tau_b reaches
  e_k = c + (e_(k-1) - c) exp(-dt / tau_b) after holding the command c over a period dt (the
  plants' exact first-order response); without a lag, e_k = c.
- Push spikes: an estimated human torque beyond ``push_spike_torque`` is reported; the guidance
  needs no change for it (its commands stay within [0, 1] whatever the push).

Safe behaviour, for a person who leans on the walker:

- Sensor faults (encoder, localisation): release the guidance, ramping both brake levels to zero
  at ``release_rate``. A released walker is an ordinary rollator, fully in the person's hands, the
  state they know; braking hard on bad data could stop the walker under a leaning person (a forward
  fall) or steer it where they do not expect. The ramp avoids a jolt. Guidance resumes
  ``recovery_time`` after the fault clears (the estimator restarts and reconverges).
- A brake fault (a brake whose feedback disagrees with its command: stuck at some level, or
  unresponsive): a small state machine, :func:`brake_response_step`, with the modes

  ``guided`` -> (fault detected) -> ``matched`` -> (every ``brake_retest_interval``) ->
  ``probing`` -> (the brake answers the probe) -> ``confirming`` -> (it keeps answering for
  ``recovery_time``) -> ``guided``; ``probing`` without an answer within the probe time, and
  ``confirming`` with ``consistency_ticks`` missed ticks, go back to ``matched``.

  * matched: the healthy brake takes the faulty one's level (its feedback), so the two sides are
    equal and the walker does not veer, but never more than the cap lambda_cap
    (:func:`brake_fault_cap`): the level at which a person pushing each handle with
    ``comfortable_push`` F_c still walks at ``walking_speed`` v_w against the walker's rolling
    resistance and the brake, F_c r = b_w w_w + tau_brake(lambda_cap, w_w), w_w = v_w / r, i.e.
    lambda_cap = (F_c r - b_w w_w) / capacity(w_w), clipped to [0, 1] (capacity: b_max w_w for
    the viscous brake, torque_max for the friction brake): 2/3 and 0.4 on the packaged walker
    (r = 0.1 m, b_w = b_max = 0.1 N m s/rad, torque_max = 1 N m). A brake stuck above the cap
    cannot be matched down: the healthy one stops at the cap, the rest of the asymmetry is the
    person's to steer (docs/reliability.md has the numbers that decided it against releasing
    the healthy brake or matching it fully).
  * probing: the faulty brake alone is commanded a probe level, 0 (release) when its feedback is
    at least 2 brake_mismatch, else 4 brake_mismatch (0.2 by default), so a brake that still
    fails stays at least 2 brake_mismatch away from the probe. A brake that still fails ignores
    the probe: re-testing it changes nothing the person feels. The probe lasts
    ``consistency_ticks`` ticks plus tau_b ln(1 / brake_mismatch), the time a healthy brake with
    lag tau_b needs to come within brake_mismatch of a command a full level away.
  * confirming: the brake answered (its feedback within brake_mismatch of the probe): both brakes
    hold the probe level (equal: no veer) for ``recovery_time``, and the guidance resumes if the
    brake kept answering. A permanent fault stays in matched/probing, with a walker that can be
    pushed.

  With the defaults and 10 ms ticks: detected 0.05 s after the fault starts, re-tested 1 s after
  detection and then every 1.05 s, the guidance back at most 0.05 + 1 + 0.01 + 1 + 0.01 = 2.07 s
  (plus 3 tau_b) after the fault ends. The brake-fault levels take precedence over a sensor
  fault's release (releasing the healthy brake beside a stuck one would veer).
- Non-finite inputs: the guidance's own outputs are then zero brake (see ``controllers.brakes``);
  ``safe_levels`` also maps any non-finite or out-of-range level to a value in [0, 1].

``Health.degraded`` is every tick the guidance is not in control: a sensor fault's release and its
recovery, and every brake-fault mode (matched, probing, confirming).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from friwalk_mj.controllers import exact
from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact
from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.validation import each, in_range, integer, positive, within
from friwalk_mj.controllers.walker import WalkerParams, body_velocity

BrakeMode = Literal["guided", "matched", "probing", "confirming"]
# The probe level is this many brake_mismatch: half of it separates a still-failing brake from
# the probe by twice the detection threshold (module docstring).
PROBE_MISMATCHES = 4.0

# Ranges of MonitorParams: thresholds within what a walker's sensors can show (a yaw rate of
# 10 rad/s, a metre or a full turn per tick, a torque of 100 N m), times within an hour, a push a
# person gives a handle (200 N) and a walking speed (3 m/s).
_LIMITS = {
    "consistency_threshold": (0.0, 10.0, "rad/s"),
    "pose_gate_xy": (0.0, 1.0, "m"),
    "pose_gate_theta": (0.0, math.pi, "rad"),
    "max_dead_reckoning": (0.0, 3600.0, "s"),
    "brake_mismatch": (0.0, 1.0, ""),
    "push_spike_torque": (0.0, 100.0, "N m"),
    "recovery_time": (0.0, 3600.0, "s"),
    "release_rate": (0.0, 1000.0, "1/s"),
    "comfortable_push": (0.0, 200.0, "N"),
    "walking_speed": (0.0, 3.0, "m/s"),
    "brake_retest_interval": (0.0, 3600.0, "s"),
    "rest_wheel_speed": (0.0, 10.0, "rad/s"),
    "gyro_rest_band": (0.0, 10.0, "rad/s"),
}


@dataclass(frozen=True)
class MonitorParams:
    """Thresholds of the fault checks and the brake-fault response.

    Attributes:
        consistency_threshold: encoder-versus-gyro yaw-rate mismatch that counts [rad/s]. The
            healthy mismatch is the estimate's noise (~0.01 rad/s with the paper's encoders and a
            0.005 rad/s gyro) plus slip and transients (a few 0.01 rad/s in MuJoCo) plus the
            error of the gyro's bias calibration; 0.15 rad/s is what a stuck wheel at 0.1 m/s
            already produces (0.1/r * r/d = 0.2 rad/s).
        consistency_ticks: consecutive ticks beyond a threshold before a fault is declared.
        pose_gate_xy: largest unexplained position change per tick [m].
        pose_gate_theta: largest unexplained heading change per tick [rad].
        max_dead_reckoning: longest dead reckoning before it is a localisation fault [s].
        brake_mismatch: largest |applied - commanded| brake level that is not a fault, in
            (0, 0.25] (the re-test probes at 4 brake_mismatch, at most a full level).
        push_spike_torque: estimated human wheel torque reported as a push spike [N m].
        recovery_time: degraded time after a sensor fault clears, and how long a faulty brake
            must answer its probe before the guidance resumes [s].
        release_rate: brake-level ramp rate while released after a sensor fault [1/s].
        comfortable_push: forward force per handle a person keeps up while walking, which a
            brake fault may ask for at most (the matched-level cap) [N]. 10 N: about 1 kgf in
            each hand, the push the default friction brake is sized to hold; the walker's own
            rolling resistance takes 6 N of it at 0.6 m/s.
        walking_speed: the speed the cap keeps reachable at ``comfortable_push`` [m/s]; 0.6 m/s,
            the desired speed ``gains.v_d`` of the guidance and of the scripted person.
        brake_retest_interval: time in the matched mode between two re-tests of a faulty
            brake [s]: the most often the person can feel the healthy brake change level while
            an intermittent fault comes and goes.
        rest_wheel_speed: the largest estimated speed of either wheel that is rest for the
            gyro's start-up calibration (module docstring) [rad/s]. 0.05 rad/s, 5 mm/s: a
            walker standing still on the paper's encoders is estimated at up to 0.035 rad/s
            (1000 ticks of dithered counts, each of the three estimators); a coarser encoder
            just ends the calibration sooner.
        gyro_rest_band: the largest departure of a gyro reading from the calibration's first
            that is rest [rad/s]: bounds the bias's error, whatever the encoders show, to it
            plus the first reading's noise. 0.02 rad/s, four times the default gyro's noise
            (2.8 times that of the difference of two readings: a walker at rest leaves it
            once in ~200 ticks, which only ends the calibration on a mean of that many).
    """

    consistency_threshold: float = 0.15
    consistency_ticks: int = 5
    pose_gate_xy: float = 0.05
    pose_gate_theta: float = 0.05
    max_dead_reckoning: float = 3.0
    brake_mismatch: float = 0.05
    push_spike_torque: float = 3.0
    recovery_time: float = 1.0
    release_rate: float = 2.0
    comfortable_push: float = 10.0
    walking_speed: float = 0.6
    brake_retest_interval: float = 1.0
    rest_wheel_speed: float = 0.05
    gyro_rest_band: float = 0.02

    def __post_init__(self) -> None:
        each(
            "monitor",
            positive,
            self,
            "consistency_threshold",
            "pose_gate_xy",
            "pose_gate_theta",
            "max_dead_reckoning",
            "brake_mismatch",
            "push_spike_torque",
            "recovery_time",
            "release_rate",
            "comfortable_push",
            "walking_speed",
            "brake_retest_interval",
            "rest_wheel_speed",
            "gyro_rest_band",
        )
        in_range("monitor", "brake_mismatch", self.brake_mismatch, 0.0, 1.0 / PROBE_MISMATCHES)
        integer("monitor", "consistency_ticks", self.consistency_ticks, 1, 1000)
        within("monitor", self, _LIMITS)

    @property
    def probe_level(self) -> float:
        """The re-test's probe level for a faulty brake that applies (almost) nothing."""
        return PROBE_MISMATCHES * self.brake_mismatch


class MonitorInputs(NamedTuple):
    """One tick of evidence.

    encoder_valid: a reading arrived; pose: localisation (x, y, theta) or None (no fix);
    gyro_z: the gyro's reading, bias and all [rad/s] (NaN: no gyro; the monitor calibrates it,
    :class:`GyroCalibration`); wheel speeds and human torques: the estimator's output;
    commanded, applied: brake levels (left, right) commanded over the period that just ended,
    and the levels the brakes applied at its end (the drivers' feedback).
    """

    encoder_valid: bool
    pose: tuple[float, float, float] | None
    gyro_z: float
    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float
    commanded: tuple[float, float]
    applied: tuple[float, float]


class BrakeResponse(NamedTuple):
    """State of the brake-fault response (module docstring).

    mode: where it is; side: the faulty brake (0 left, 1 right), meaningful outside ``guided``;
    ticks: ticks spent in the mode; misses: consecutive ticks a brake missed its command (guided:
    either brake; confirming: the faulty one); probe: the level of the current re-test.
    """

    mode: BrakeMode = "guided"
    side: int = 0
    ticks: int = 0
    misses: int = 0
    probe: float = 0.0


class GyroCalibration(NamedTuple):
    """The gyro's start-up calibration (module docstring).

    calibrating: the start-up rest goes on (every tick so far was a rest reading); readings:
    the rest readings taken; first: the first of them [rad/s], the centre of the band; bias:
    their mean [rad/s], what the encoder check takes off the gyro (0 before the first: the gyro
    is taken as unbiased).
    """

    calibrating: bool = True
    readings: int = 0
    first: float = 0.0
    bias: float = 0.0


class MonitorState(NamedTuple):
    """Counters, the last accepted pose, timers and the gyro's calibration (explicit, so the
    monitor stays pure)."""

    t: float
    pose: tuple[float, float, float] | None = None
    encoder_count: int = 0
    dead_reckoning_since: float | None = None
    sensor_fault_until: float = -math.inf
    expected: tuple[float, float] = (0.0, 0.0)
    brake: BrakeResponse = BrakeResponse()
    gyro: GyroCalibration = GyroCalibration()


class Health(NamedTuple):
    """What the monitor concluded this tick.

    pose: the pose the guidance should use (accepted localisation or dead reckoning);
    encoder_fault, localisation_fault, brake_fault, push_spike: detections (brake_fault: a brake
    is believed faulty, modes matched and probing); pose_rejected: this tick's localisation was
    not used; released: the guidance must release (sensor fault or its recovery); degraded: the
    guidance is not in control (released, or any brake-fault mode); brake_levels: in a
    brake-fault mode, the levels (left, right) to command; brake_mode: that mode.
    """

    pose: tuple[float, float, float] | None
    encoder_fault: bool
    localisation_fault: bool
    brake_fault: bool
    push_spike: bool
    pose_rejected: bool
    released: bool
    degraded: bool
    brake_levels: tuple[float, float] | None
    brake_mode: BrakeMode = "guided"


def initial_monitor_state() -> MonitorState:
    return MonitorState(t=0.0)


def _clean(value: float) -> float:
    """A brake level in [0, 1]; a non-finite one is 0."""
    return min(max(value, 0.0), 1.0) if math.isfinite(value) else 0.0


def _ticks(duration: float, dt: float) -> int:
    """Whole ticks that last at least ``duration`` [s] (0 for no duration)."""
    return max(0, math.ceil(duration / dt - 1e-9))


def gyro_calibration_step(
    params: MonitorParams, state: GyroCalibration, inputs: MonitorInputs
) -> GyroCalibration:
    """One tick of the gyro's start-up calibration (module docstring): while it goes on, a rest
    reading (a valid encoder reading, both wheel speeds within ``rest_wheel_speed``, a finite
    gyro reading within ``gyro_rest_band`` of the first) joins the mean; any other tick ends
    it for good."""
    if not state.calibrating:
        return state
    readings, gyro = state.readings, inputs.gyro_z
    rest = (
        inputs.encoder_valid
        and abs(inputs.wheel_speed_left) <= params.rest_wheel_speed
        and abs(inputs.wheel_speed_right) <= params.rest_wheel_speed
        and math.isfinite(gyro)
        and (readings == 0 or abs(gyro - state.first) <= params.gyro_rest_band)
    )
    if not rest:
        return state._replace(calibrating=False)
    readings += 1
    first = float(gyro) if readings == 1 else state.first
    return GyroCalibration(True, readings, first, state.bias + (gyro - state.bias) / readings)


def brake_fault_cap(params: MonitorParams, walker: WalkerParams, brake: BrakeModel) -> float:
    """The highest level the healthy brake takes to match a faulty one, in [0, 1].

    lambda_cap = (F_c r - b_w w_w) / capacity(w_w), w_w = v_w / r: at the cap, a person pushing
    each handle with F_c = ``comfortable_push`` [N] (a wheel torque F_c r [N m] per wheel with
    equal pushes) still walks at v_w = ``walking_speed`` [m/s] against the rolling resistance
    b_w w_w and the brake torque lambda capacity(w_w) [N m]. 0 when the rolling resistance alone
    takes the whole push.
    """
    omega = params.walking_speed / walker.r
    budget = params.comfortable_push * walker.r - walker.b_w * omega
    capacity = brake.capacity(omega)
    if not capacity > 0.0:
        return 1.0
    return min(max(budget / capacity, 0.0), 1.0)


def brake_response_step(
    params: MonitorParams,
    dt: float,
    time_constant: float,
    state: BrakeResponse,
    missed: tuple[bool, bool],
    commanded: tuple[float, float],
    applied: tuple[float, float],
    cap: float,
) -> tuple[BrakeResponse, tuple[float, float] | None]:
    """One tick of the brake-fault response: the next state and the levels (left, right) to
    command, or None while the guidance is in control.

    ``missed``: each brake's feedback is beyond ``brake_mismatch`` of what a healthy brake would
    have reached (the detection, used in ``guided``); ``commanded``, ``applied``: as in
    :class:`MonitorInputs`; ``time_constant``: the brakes' lag tau_b [s]; ``cap``: from
    :func:`brake_fault_cap`.
    """
    mode, side, ticks, count, probe = state
    ticks += 1
    if mode == "guided":
        if not (missed[0] or missed[1]):
            return (state if count == 0 else BrakeResponse()), None
        count += 1
        if count < params.consistency_ticks:
            return BrakeResponse(misses=count), None
        mode, side, ticks, count = "matched", 0 if missed[0] else 1, 0, 0
    elif mode == "matched":
        if ticks >= max(1, _ticks(params.brake_retest_interval, dt)):
            mode, ticks = "probing", 0
            held = _clean(applied[side])
            probe = 0.0 if held >= 0.5 * params.probe_level else params.probe_level
    elif mode == "probing":
        # The feedback of a period over which the probe was commanded (``ticks`` >= 1 here).
        if abs(applied[side] - probe) <= params.brake_mismatch:
            mode, ticks, count = "confirming", 0, 0
        else:
            settle = time_constant * math.log(1.0 / params.brake_mismatch)
            if ticks >= params.consistency_ticks + _ticks(settle, dt):
                mode, ticks = "matched", 0
    else:  # confirming
        answered = abs(applied[side] - commanded[side]) <= params.brake_mismatch
        count = 0 if answered else count + 1
        if count >= params.consistency_ticks:
            mode, ticks, count = "matched", 0, 0
        elif ticks >= max(1, _ticks(params.recovery_time, dt)):
            return BrakeResponse(), None
    new_state = BrakeResponse(mode, side, ticks, count, probe)
    if mode == "confirming":
        return new_state, (probe, probe)
    matched = min(_clean(applied[side]), cap)
    if mode == "probing":
        return new_state, ((probe, matched) if side == 0 else (matched, probe))
    return new_state, (matched, matched)


def monitor_step(
    params: MonitorParams,
    walker: WalkerParams,
    dt: float,
    state: MonitorState,
    inputs: MonitorInputs,
    brake: BrakeModel,
) -> tuple[MonitorState, Health]:
    """Check one tick's evidence; returns the next state and this tick's health.

    ``brake`` is the walker's brake model: its actuator lag (module docstring) and its capacity,
    for the matched-level cap.
    """
    t = state.t
    v, omega = body_velocity(inputs.wheel_speed_left, inputs.wheel_speed_right, walker.r, walker.d)
    finite_speeds = math.isfinite(v) and math.isfinite(omega)

    # This tick's reading joins the calibration first: a rest reading is checked against the
    # bias it is part of (at the first tick, the gyro reading itself: no mismatch).
    gyro = gyro_calibration_step(params, state.gyro, inputs)
    mismatch = (
        not inputs.encoder_valid
        or not finite_speeds
        or (
            math.isfinite(inputs.gyro_z)
            and abs(omega - (inputs.gyro_z - gyro.bias)) > params.consistency_threshold
        )
    )
    encoder_count = state.encoder_count + 1 if mismatch else 0
    encoder_fault = not inputs.encoder_valid or encoder_count >= params.consistency_ticks

    pose = inputs.pose
    prior = state.pose
    rejected = False
    if prior is not None and (encoder_fault or not finite_speeds):
        predicted = prior
    elif prior is not None:
        x, y, th = prior
        predicted = (
            x + v * math.cos(th) * dt,
            y + v * math.sin(th) * dt,
            wrap_angle(th + omega * dt),
        )
    else:
        predicted = None
    if pose is None or not all(math.isfinite(c) for c in pose):
        accepted, rejected = predicted, True
    elif predicted is not None and (
        math.hypot(pose[0] - predicted[0], pose[1] - predicted[1]) > params.pose_gate_xy
        or abs(wrap_angle(pose[2] - predicted[2])) > params.pose_gate_theta
    ):
        accepted, rejected = predicted, True
    else:
        accepted = pose
    dead_since = (
        (state.dead_reckoning_since if state.dead_reckoning_since is not None else t)
        if rejected
        else None
    )
    localisation_fault = accepted is None or (
        dead_since is not None and t - dead_since >= params.max_dead_reckoning
    )
    if localisation_fault and pose is not None and all(math.isfinite(c) for c in pose):
        # Dead reckoning has drifted past trust: take the fix as it is and start over from it.
        accepted, dead_since = pose, None

    (c_l, c_r), (a_l, a_r) = inputs.commanded, inputs.applied
    time_constant = brake.time_constant
    if time_constant > 0.0:
        decay = math.exp(-dt / time_constant)
        e_l, e_r = state.expected
        c_l, c_r = c_l + (e_l - c_l) * decay, c_r + (e_r - c_r) * decay
    missed_l = not abs(a_l - c_l) <= params.brake_mismatch
    missed_r = not abs(a_r - c_r) <= params.brake_mismatch
    response = state.brake
    brake_levels: tuple[float, float] | None = None
    # A guided tick with both brakes answering changes nothing (the per-tick hot path).
    if missed_l or missed_r or response.mode != "guided" or response.misses:
        response, brake_levels = brake_response_step(
            params,
            dt,
            time_constant,
            response,
            (missed_l, missed_r),
            inputs.commanded,
            inputs.applied,
            brake_fault_cap(params, walker, brake),
        )

    sensor_fault = encoder_fault or localisation_fault
    fault_until = t + params.recovery_time if sensor_fault else state.sensor_fault_until
    released = sensor_fault or t < fault_until
    # While encoders disagree with the gyro, are faulty, or the estimator reconverges, its
    # torque is not a push.
    spike = not (mismatch or released) and not (
        abs(inputs.tau_h_left) <= params.push_spike_torque
        and abs(inputs.tau_h_right) <= params.push_spike_torque
    )
    health = _health(
        accepted, encoder_fault, localisation_fault, spike, rejected, released, response,
        brake_levels,
    )  # fmt: skip
    new_state = MonitorState(
        t=t + dt,
        pose=accepted,
        encoder_count=encoder_count,
        dead_reckoning_since=dead_since,
        sensor_fault_until=fault_until,
        expected=(c_l, c_r),
        brake=response,
        gyro=gyro,
    )
    return new_state, health


def _health(
    pose: tuple[float, float, float] | None,
    encoder_fault: bool,
    localisation_fault: bool,
    push_spike: bool,
    pose_rejected: bool,
    released: bool,
    response: BrakeResponse,
    brake_levels: tuple[float, float] | None,
) -> Health:
    """The tick's health from the checks' outcomes and the brake-fault response (its mode, and
    its levels while it commands the brakes)."""
    return Health(
        pose=pose,
        encoder_fault=encoder_fault,
        localisation_fault=localisation_fault,
        brake_fault=response.mode in ("matched", "probing"),
        push_spike=push_spike,
        pose_rejected=pose_rejected,
        released=released,
        degraded=released or brake_levels is not None,
        brake_levels=brake_levels,
        brake_mode=response.mode,
    )


def safe_levels(
    params: MonitorParams,
    health: Health,
    levels: tuple[float, float],
    previous: tuple[float, float],
    dt: float,
) -> tuple[float, float]:
    """The brake levels to command, in [0, 1], given the guidance's ``levels`` and the health.

    Brake-fault mode: its levels (``Health.brake_levels``). Released: each ramps from
    ``previous`` towards 0 at ``release_rate``. Otherwise the guidance's levels. Non-finite levels
    become 0.
    """
    if health.brake_levels is not None:
        return _clean(health.brake_levels[0]), _clean(health.brake_levels[1])
    if health.released:
        step = params.release_rate * dt
        return max(_clean(previous[0]) - step, 0.0), max(_clean(previous[1]) - step, 0.0)
    return _clean(levels[0]), _clean(levels[1])


class MonitorSetup:
    """What a walker's monitor is fixed to for a run (the arguments of :func:`monitor_step`
    other than the state and the inputs), with what :func:`monitor_step_batch` takes of them.

    Args:
        params: the thresholds; walker: the walker's parameters; dt: the control period [s];
        brake: the walker's brake model.
    """

    def __init__(
        self, params: MonitorParams, walker: WalkerParams, dt: float, brake: BrakeModel
    ) -> None:
        self.params, self.walker, self.dt, self.brake = params, walker, dt, brake
        self.cap = brake_fault_cap(params, walker, brake)
        tau = brake.time_constant
        # In the order of _SETUP; the decay exp(-dt / tau_b) from math, as monitor_step takes it.
        self.row = (
            walker.r, walker.d, dt, params.consistency_threshold,
            float(params.consistency_ticks), params.pose_gate_xy, params.pose_gate_theta,
            params.max_dead_reckoning, params.brake_mismatch, params.push_spike_torque,
            params.recovery_time, math.exp(-dt / tau) if tau > 0.0 else 0.0,
            1.0 if tau > 0.0 else 0.0, params.rest_wheel_speed, params.gyro_rest_band,
        )  # fmt: skip


_NO_POSE = (0.0, 0.0, 0.0)


def monitor_step_batch(
    setups: Sequence[MonitorSetup],
    states: Sequence[MonitorState],
    inputs: Sequence[MonitorInputs],
) -> tuple[list[MonitorState], list[Health]]:
    """:func:`monitor_step` of N walkers at once, each with its own setup, state and inputs:
    the same next states and health, to the bit.

    The checks are :func:`monitor_step`'s operations in the same order on (N,) arrays, every
    branch evaluated and the one the scalar step takes selected by the same comparison; the
    dead-reckoning prediction's cosine and sine and the gate's ``hypot`` from ``math`` per
    element (``controllers.exact``), the wraps by ``wrap_angles_exact``; the gyro's calibration
    (:func:`gyro_calibration_step`) likewise, its mean's division by the readings as floats
    (what Python's float / int computes). A walker whose brake
    response has to move (a brake missed its level, or a brake-fault mode) takes
    :func:`brake_response_step` itself, as :func:`monitor_step` does.
    """
    n = len(states)
    if not (len(setups) == len(inputs) == n):
        raise ValueError(
            f"monitor_step_batch got {len(setups)} setups, {n} states and {len(inputs)} inputs"
        )
    if n == 0:
        return [], []
    with np.errstate(all="ignore"):  # Python's floats do not warn on inf - inf, nor do these
        return _monitor_step_batch(setups, states, inputs)


def _monitor_step_batch(
    setups: Sequence[MonitorSetup],
    states: Sequence[MonitorState],
    inputs: Sequence[MonitorInputs],
) -> tuple[list[MonitorState], list[Health]]:
    n = len(states)
    (r, d, dt, threshold, ticks, gate_xy, gate_theta, max_dead, brake_mismatch, spike_torque,
     recovery, decay, lagged, rest_speed, rest_band) = np.array(
        [setup.row for setup in setups]
    ).T  # fmt: skip
    (t, prior_x, prior_y, prior_th, has_prior, count, dead_since, fault_until, e_l, e_r,
     calibrating, readings, first, bias) = np.array(
        [
            (s.t, *(s.pose if s.pose is not None else _NO_POSE), s.pose is not None,
             s.encoder_count, math.nan if s.dead_reckoning_since is None
             else s.dead_reckoning_since, s.sensor_fault_until, *s.expected, *s.gyro)
            for s in states
        ]
    ).T  # fmt: skip
    (valid, x, y, th, has_pose, gyro, w_l, w_r, tau_l, tau_r, c_l, c_r, a_l, a_r) = np.array(
        [
            (i.encoder_valid, *(i.pose if i.pose is not None else _NO_POSE), i.pose is not None,
             i.gyro_z, i.wheel_speed_left, i.wheel_speed_right, i.tau_h_left, i.tau_h_right,
             *i.commanded, *i.applied)
            for i in inputs
        ]
    ).T  # fmt: skip
    valid, has_pose, has_prior = valid != 0.0, has_pose != 0.0, has_prior != 0.0

    v = r * (w_r + w_l) / 2.0  # body_velocity's operations
    omega = r * (w_r - w_l) / d
    finite_speeds = np.isfinite(v) & np.isfinite(omega)
    # gyro_calibration_step's: a rest reading joins the mean, any other tick ends the rest.
    rest = (
        (calibrating != 0.0) & valid & (np.abs(w_l) <= rest_speed) & (np.abs(w_r) <= rest_speed)
        & np.isfinite(gyro) & ((readings == 0.0) | (np.abs(gyro - first) <= rest_band))
    )  # fmt: skip
    readings = np.where(rest, readings + 1.0, readings)
    first = np.where(rest & (readings == 1.0), gyro, first)
    bias = np.where(rest, bias + (gyro - bias) / readings, bias)
    mismatch = (
        ~valid | ~finite_speeds | (np.isfinite(gyro) & (np.abs(omega - (gyro - bias)) > threshold))
    )
    count = np.where(mismatch, count + 1.0, 0.0)
    encoder_fault = ~valid | (count >= ticks)

    hold = encoder_fault | ~finite_speeds
    pred_x = np.where(hold, prior_x, prior_x + v * exact.cos(prior_th) * dt)
    pred_y = np.where(hold, prior_y, prior_y + v * exact.sin(prior_th) * dt)
    pred_th = np.where(hold, prior_th, wrap_angles_exact(prior_th + omega * dt))
    pose_ok = has_pose & np.isfinite(x) & np.isfinite(y) & np.isfinite(th)
    off_gate = has_prior & (
        (exact.hypot(x - pred_x, y - pred_y) > gate_xy)
        | (np.abs(wrap_angles_exact(th - pred_th)) > gate_theta)
    )
    rejected = ~pose_ok | off_gate
    has_accepted = ~rejected | has_prior
    acc_x, acc_y, acc_th = (
        np.where(rejected, p, m) for p, m in ((pred_x, x), (pred_y, y), (pred_th, th))
    )
    dead_since = np.where(rejected, np.where(np.isnan(dead_since), t, dead_since), math.nan)
    localisation_fault = ~has_accepted | (~np.isnan(dead_since) & (t - dead_since >= max_dead))
    # Dead reckoning has drifted past trust: take the fix as it is and start over from it.
    restart = localisation_fault & pose_ok
    acc_x, acc_y, acc_th = (
        np.where(restart, m, a) for m, a in ((x, acc_x), (y, acc_y), (th, acc_th))
    )
    dead_since = np.where(restart, math.nan, dead_since)

    c_l = np.where(lagged != 0.0, c_l + (e_l - c_l) * decay, c_l)
    c_r = np.where(lagged != 0.0, c_r + (e_r - c_r) * decay, c_r)
    missed_l = ~(np.abs(a_l - c_l) <= brake_mismatch)
    missed_r = ~(np.abs(a_r - c_r) <= brake_mismatch)
    responses = [s.brake for s in states]
    levels: list[tuple[float, float] | None] = [None] * n
    quiet = [b.mode == "guided" and not b.misses for b in responses]
    for k in np.flatnonzero(missed_l | missed_r | ~np.array(quiet)).tolist():
        setup, inp = setups[k], inputs[k]
        responses[k], levels[k] = brake_response_step(
            setup.params,
            setup.dt,
            setup.brake.time_constant,
            responses[k],
            (bool(missed_l[k]), bool(missed_r[k])),
            inp.commanded,
            inp.applied,
            setup.cap,
        )

    sensor_fault = encoder_fault | localisation_fault
    fault_until = np.where(sensor_fault, t + recovery, fault_until)
    released = sensor_fault | (t < fault_until)
    spike = ~(mismatch | released) & ~(
        (np.abs(tau_l) <= spike_torque) & (np.abs(tau_r) <= spike_torque)
    )

    new_states, healths = [], []
    # np.asarray(first): mypy takes that np.where for numpy's one-argument form (a tuple).
    for (k, response, held, t_next, has, p_x, p_y, p_th, n_enc, since, until, exp_l, exp_r,
         enc, loc, spiked, rej, rel, cal, n_rest, g_first, g_bias) in zip(
        range(n), responses, levels, (t + dt).tolist(), has_accepted.tolist(), acc_x.tolist(),
        acc_y.tolist(), acc_th.tolist(), count.astype(np.int64).tolist(), dead_since.tolist(),
        fault_until.tolist(), c_l.tolist(), c_r.tolist(), encoder_fault.tolist(),
        localisation_fault.tolist(), spike.tolist(), rejected.tolist(), released.tolist(),
        rest.tolist(), readings.astype(np.int64).tolist(), np.asarray(first).tolist(),
        bias.tolist(),
        strict=True,
    ):  # fmt: skip
        del k
        pose = (p_x, p_y, p_th) if has else None
        healths.append(_health(pose, enc, loc, spiked, rej, rel, response, held))
        new_states.append(
            MonitorState(
                t=t_next,
                pose=pose,
                encoder_count=n_enc,
                dead_reckoning_since=None if math.isnan(since) else since,
                sensor_fault_until=until,
                expected=(exp_l, exp_r),
                brake=response,
                gyro=GyroCalibration(cal, n_rest, g_first, g_bias),
            )
        )
    return new_states, healths
