"""The adaptive estimator (controllers/estimation/adaptive.py, docs/method.md section 7).

Synthetic runs integrate the exact wheel-coordinate model of docs/method.md 2.2 (the ideal
plant's equations: the centre-of-mass terms, a slope's force on the centre of mass, viscous
brakes at known levels) by classical RK4 at dt/10, with a payload that may change at any tick;
the readings are the project's sensors (``friwalk_mj.sensors``, the paper's encoders and the
default IMU). Closed-loop runs use the scenarios on the ideal plant (where the estimator's model
is the truth) and on MuJoCo for slip (whose contacts slip; the ideal plant's never do).

Tolerances come from the estimator's own covariances and the sensor figures; each test says
which.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from friwalk_mj import scenarios
from friwalk_mj.assembly import make_loop, simulate
from friwalk_mj.controllers.brakes import ViscousBrake
from friwalk_mj.controllers.estimation import (
    AdaptiveEstimator,
    AdaptiveParams,
    EstimatorInput,
    make_estimator,
)
from friwalk_mj.controllers.estimation.adaptive import ENCODERS_IMU
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.model import walker_params
from friwalk_mj.plant import GroundTruth, Pose
from friwalk_mj.sensors import SensorParams, Sensors, estimator_input
from friwalk_mj.walker_spec import GRAVITY, WalkerSpec, with_payload

DT = 0.01
NOMINAL = walker_params(WalkerSpec())
SENSORS = SensorParams()
BRAKE = ViscousBrake(b_max=NOMINAL.b_max)


def _estimator(design: AdaptiveParams | None = None) -> AdaptiveEstimator:
    return AdaptiveEstimator(NOMINAL, DT, SENSORS.estimator_params(), BRAKE, design)


Profile = Callable[[float], tuple[float, float]]


def _rates(
    q: np.ndarray,
    w: WalkerParams,
    M_inv: np.ndarray,
    torque: np.ndarray,
    levels: tuple[float, float],
    g_force: float,
) -> np.ndarray:
    """d/dt (x, y, theta, alpha_l, alpha_r, alpha_l', alpha_r') of the ideal plant's model
    (friwalk_mj.unicycle): M q'' = tau^h - (b_w + level b_max) q' + c + Q_g."""
    r, d = w.r, w.d
    w_l, w_r = q[5], q[6]
    v, om = r * (w_l + w_r) / 2, r * (w_r - w_l) / d
    k_c = w.m_body * w.a * om * r
    f_x, f_y = w.m_body * g_force * math.cos(q[2]), -w.m_body * g_force * math.sin(q[2])
    Q = torque + np.array(
        [
            -(w.b_w + levels[0] * w.b_max) * w_l + k_c * (om / 2 + v / d)
            + f_x * r / 2 - f_y * w.a * r / d,
            -(w.b_w + levels[1] * w.b_max) * w_r + k_c * (om / 2 - v / d)
            + f_x * r / 2 + f_y * w.a * r / d,
        ]
    )  # fmt: skip
    return np.array([v * math.cos(q[2]), v * math.sin(q[2]), om, w_l, w_r, *M_inv @ Q])


def synthetic_walk(
    duration: float,
    tau: Profile,
    levels: Profile,
    payload: Callable[[float], tuple[float, float]] = lambda t: (0.0, 0.2),
    slope: float = 0.0,
    seed: int = 0,
    sensor_params: SensorParams = SENSORS,
) -> dict[str, np.ndarray]:
    """Truth and the estimator's inputs at t_k = k DT (module docstring).

    ``tau`` and ``levels`` give the torques and brake levels held over [t_k, t_(k+1)];
    ``payload(t)`` the (mass [kg], position [m]) carried from t on; ``sensor_params`` the
    sensors' figures (their turn-on biases drawn first from the ``seed``'s generator).
    """
    n_sub = 10
    h = DT / n_sub
    g_force = GRAVITY * math.sin(slope)
    sensors = Sensors(
        sensor_params, np.random.default_rng(seed), DT, WalkerSpec(slope=slope).gravity
    )
    s = np.zeros(7)  # x, y, theta, alpha_l, alpha_r, alpha_l', alpha_r'
    held_levels = (0.0, 0.0)
    rows: dict[str, list] = {k: [] for k in ("t", "tau", "inp", "mass", "x_p", "theta")}
    for k in range(round(duration / DT)):
        t = k * DT
        m_p, x_p = payload(t)
        w = with_payload(NOMINAL, WalkerSpec(payload_mass=m_p, payload_x=x_p))
        r, d = w.r, w.d
        M_inv = np.linalg.inv(w.wheel_mass_matrix)
        v, om = r * (s[5] + s[6]) / 2, r * (s[6] - s[5]) / d
        truth = GroundTruth(
            t, Pose(s[0], s[1], s[2]), v, om, s[3], s[4], s[5], s[6],
            0.0, 0.0, 0.0, 0.0, *held_levels,
        )  # fmt: skip
        rows["inp"].append(estimator_input(sensors.read(truth), False, levels=held_levels))
        rows["t"].append(t)
        rows["mass"].append(m_p)
        rows["x_p"].append(x_p)
        rows["theta"].append(s[2])
        torque, lv = np.asarray(tau(t)), levels(t)
        rows["tau"].append(torque)  # over the coming period: the estimate at t_(k+1) sees it

        args = (w, M_inv, torque, lv, g_force)
        for _ in range(n_sub):
            k1 = _rates(s, *args)
            k2 = _rates(s + 0.5 * h * k1, *args)
            k3 = _rates(s + 0.5 * h * k2, *args)
            k4 = _rates(s + h * k3, *args)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        held_levels = lv
    return {k: (v if k == "inp" else np.array(v)) for k, v in rows.items()}


def run(est: AdaptiveEstimator, walk: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The estimates of a synthetic walk, with the payload's standard deviation per tick."""
    est.reset()
    out: dict[str, list] = {k: [] for k in ("tau", "mass", "x_p", "mass_std", "slope", "slip")}
    for inp in walk["inp"]:
        e = est.step(inp)
        out["tau"].append((e.tau_h_left, e.tau_h_right))
        out["mass"].append(e.payload_mass)
        out["x_p"].append(e.payload_x)
        out["mass_std"].append(math.sqrt(est.theta_covariance[0, 0]))
        out["slope"].append(e.slope)
        out["slip"].append(e.slip)
    return {k: np.array(v) for k, v in out.items()}


def walking_push(t: float) -> tuple[float, float]:
    """A push that starts smoothly, holds a walking pace and turns, with a person's sway [N m]."""
    base = 0.6 * min(1.0, t / 1.0)
    turn = 0.25 * math.sin(0.3 * math.pi * t)
    sway = 0.08 * math.sin(2.0 * math.pi * 0.9 * t)
    return base - turn + sway, base + turn - sway


def brake_steps(t: float) -> tuple[float, float]:
    """Brake levels stepping between off and on every second, both together (the forward
    channel, where the mass shows) then one at a time (the yaw channel, for its position): the
    known torque changes the payload shows in, independent of the estimate (open loop)."""
    step = int(t) % 4
    return ((0.0, 0.0), (0.6, 0.6), (0.0, 0.0), (0.6, 0.0) if int(t) % 8 < 4 else (0.0, 0.6))[step]


# ------------------------------------------------------------------------------ API


def test_is_an_estimator_kind_with_validated_design() -> None:
    est = make_estimator("adaptive", NOMINAL, DT, SENSORS.estimator_params(), BRAKE)
    assert isinstance(est, AdaptiveEstimator) and est.kind == "adaptive"
    assert est.design == AdaptiveParams()
    assert AdaptiveParams().slip_gate == pytest.approx(4.4172, abs=1e-4)  # two-sided 1e-5
    for field, bad in (
        ("payload_mass_std", 0.0),
        ("payload_x", 1.5),
        ("slope_time_constant", -1.0),
        ("slip_false_alarm", 0.0),
        ("slip_hold", math.nan),
        ("bias_check_time", 0.0),
        ("push_jump_std", math.inf),
    ):
        with pytest.raises(InvalidParameter, match=f"adaptive.{field}"):
            AdaptiveParams(**{field: bad})
    with pytest.raises(InvalidParameter, match="AdaptiveParams"):
        AdaptiveEstimator(NOMINAL, DT, SENSORS.estimator_params(), BRAKE, design="x")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameter, match="brake levels"):
        est.step(EstimatorInput(0, 0, 1.5, 0.0))


def test_filter_step_equals_filterpy() -> None:
    """With the payload held (no prior uncertainty, no random walk) the filter is the steady-state
    Kalman filter of its model: filterpy's ``KalmanFilter``, started at the steady-state
    covariance and given the same prediction (the RK4 of the known torques), updates to the
    same estimates, encoders and accelerometer alike."""
    held = AdaptiveParams(
        payload_mass_std=1e-12, payload_x_std=1e-12, payload_mass_rate=1e-12, payload_x_rate=1e-12
    )
    est = _estimator(held)
    walk = synthetic_walk(4.0, walking_push, brake_steps)
    model = est.models[ENCODERS_IMU]
    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.F, kf.Q, kf.H, kf.R = est.F, est.Q, model.H, model.R
    kf.P = model.prior_covariance - model.gain @ model.innovation_covariance @ model.gain.T
    est.reset()
    checked = 0
    half = 0.5 * NOMINAL.r / DT
    for inp in walk["inp"]:
        before = list(est.state)
        ready = est._readings >= 2 and est._imu_ready
        prior = est._prediction((inp.level_left, inp.level_right))[0]
        g_x = est.gravity[0]
        e = est.step(inp)
        assert not est.push_jump, "the smooth push must not look like a jump"
        if not ready:
            kf.x = np.array(est.state).reshape(-1, 1)
            continue
        # filterpy: predict the covariance, take our prediction for the state, update.
        kf.predict()
        kf.x = prior.reshape(-1, 1)
        z_l, z_r = ((c - o) * est.params.encoder_resolution for c, o in zip(
            (inp.counts_left, inp.counts_right), est._origin, strict=True))  # fmt: skip
        # The accelerometer's reading less the known part of the predicted mean acceleration.
        known = half * (prior[2] + prior[3] - before[2] - before[3]) - 0.5 * NOMINAL.r * (
            prior[4] + prior[5]
        )
        kf.update(np.array([[z_l], [z_r], [inp.accel_x + g_x - known]]))
        assert kf.x.ravel()[2:4] == pytest.approx(
            [e.wheel_speed_left, e.wheel_speed_right], abs=1e-9
        )
        assert kf.x.ravel()[4:] == pytest.approx(est.state[4:], abs=1e-7)
        checked += 1
    assert checked > 350


# ------------------------------------------------------------------------------ payload


@pytest.mark.parametrize(("mass", "position"), [(10.0, 0.2), (0.0, 0.2), (15.0, 0.35)])
def test_payload_converges_on_the_exact_model(mass: float, position: float) -> None:
    """Open loop on the exact model, brakes stepping: after 30 s the payload lies within three
    of the estimator's own standard deviations of the truth, the mass's below half of its
    prior's (10 kg): the brakes' known torques identified it. The position's prior (0.2 m) is
    where a rollator carries loads; 0.35 m is not, and the estimate moves towards it."""
    walk = synthetic_walk(30.0, walking_push, brake_steps, payload=lambda t: (mass, position))
    est = _estimator()
    out = run(est, walk)
    std_m, std_x = np.sqrt(np.diag(est.theta_covariance))
    assert abs(out["mass"][-1] - mass) < 3.0 * std_m
    assert std_m < AdaptiveParams().payload_mass_std / 2.0
    assert abs(out["x_p"][-1] - position) < 3.0 * std_x
    if position != AdaptiveParams().payload_x:
        assert abs(out["x_p"][-1] - position) < abs(AdaptiveParams().payload_x - position)
    # Its torques are the person's: better than the nominal model's on the loaded walker.
    err = out["tau"][1:] - walk["tau"][:-1]
    coupled = make_estimator("coupled", NOMINAL, DT, SENSORS.estimator_params(), BRAKE)
    coupled_err = (
        np.array([tuple(coupled.step(i)[2:4]) for i in walk["inp"]])[1:] - walk["tau"][:-1]
    )
    if mass > 0.0:
        assert np.sqrt(np.mean(err[500:] ** 2)) < np.sqrt(np.mean(coupled_err[500:] ** 2))


def test_a_bag_put_on_the_seat_mid_walk_is_followed() -> None:
    """10 kg put on the seat at 20 s: until then the mass stays within three standard
    deviations of none; 15 s after, within three of 10 kg and past half of it (the random walk
    of ``payload_mass_rate`` lets the estimate move, the brake steps move it)."""
    walk = synthetic_walk(
        40.0, walking_push, brake_steps, payload=lambda t: (0.0 if t < 20.0 else 10.0, 0.2)
    )
    out = run(_estimator(), walk)
    t = walk["t"]
    before = (t >= 10.0) & (t < 20.0)
    assert np.all(np.abs(out["mass"][before]) < 3.0 * out["mass_std"][before])
    after = t >= 35.0
    assert np.all(np.abs(out["mass"][after] - 10.0) < 3.0 * out["mass_std"][after])
    assert np.all(out["mass"][after] > 5.0)
    assert out["mass"][t >= 22.0][0] < 5.0  # it took the brakes' evidence, not a jump


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("paper-cooperative", ("walker.payload_mass=10",)),
        ("lazy-person", ("walker.payload_mass=15", "walker.payload_x=0.3")),
        ("paper-cooperative", ()),
    ],
)
def test_payload_in_closed_loop_on_the_ideal_plant(name: str, overrides: tuple[str, ...]) -> None:
    """The guided walk on the ideal plant (the estimator's model is the truth): the mass ends
    within three of the estimator's standard deviations of the truth, having gained
    information (below its prior's), the run completes with V below T_d after the transient,
    and nothing slips. In closed loop the brakes act mostly in the initial transient: the mass
    stays loosely known (docs/estimation.md)."""
    scenario = scenarios.with_overrides(
        scenarios.get(name), (*overrides, "estimator=adaptive", "plant=unicycle")
    )
    loop = make_loop(scenario)
    result = loop.run()
    s, m = result.series, result.metrics
    est = loop.onboard._estimator
    assert isinstance(est, AdaptiveEstimator)
    std_m = math.sqrt(est.theta_covariance[0, 0])
    assert m["completed"] and m["fraction_V_below_Td"] == 1.0
    assert abs(s["est_payload_mass"][-1] - scenario.walker.payload_mass) < 3.0 * std_m
    assert std_m < AdaptiveParams().payload_mass_std
    assert np.all(s["est_slip"] == 0.0)  # the ideal plant never slips


# ------------------------------------------------------------------------------ slope


@pytest.mark.parametrize(("name", "slope"), [("paper-cooperative", 0.03), ("s-curve", -0.045)])
def test_slope_estimate_matches_the_scenario(name: str, slope: float) -> None:
    """On the ideal plant the slope estimate after the first second matches the scenario's
    within 0.002 rad: the gravity average over 0.5 s of 0.05 m/s^2 readings has a standard
    deviation of 0.05 sqrt(0.01 / 1) = 0.005 m/s^2 = 5e-4 rad, four of them. The thrust the
    guidance gets (the person's torques plus gravity's) is as accurate as on a level floor
    within 0.01 N m RMS. The gravity torques it reports are the slope's on the walker with its
    own payload estimate, within what the slope bound allows: 0.002 / |slope| of their RMS
    (measured: 1.5-2.7 % against 4.4-6.7 %, seeds 0-3 and 0-1). The person's torques are
    better than the coupled estimator's by a quarter at least: the coupled estimator takes
    gravity for the person, so its error holds gravity's whole torque (0.13 N m RMS per wheel
    here), the adaptive one only the share of its payload error Dm (1 kg is 0.015 N m per wheel
    on 0.03 rad: g sin(0.03) r / 2) on top of its level-floor error (0.04-0.05 N m). A ratio of
    0.75 allows Dm of about 5 kg RMS over the walk. What is seen: over seeds 0-7, Dm 1.2-3.1 kg
    RMS and ratios 0.39-0.51 (s-curve: 0.24-0.36). Single runs spread because the payload is
    hardly excited as the walk starts and the closed loop amplifies differences of rounding:
    seed 0 gives 0.51 with one OpenBLAS kernel and 0.43 with another (docs/estimation.md,
    "What does not hold")."""
    base = scenarios.with_overrides(scenarios.get(name), ("estimator=adaptive", "plant=unicycle"))
    tilted = dataclasses.replace(base, walker=dataclasses.replace(base.walker, slope=slope))
    level = simulate(base).series
    s = simulate(tilted).series
    settled = s["t"] >= 1.0
    assert np.median(s["est_slope"][settled]) == pytest.approx(abs(slope), abs=0.002)
    w = NOMINAL
    g = GRAVITY * math.sin(slope)
    g_x, g_y = g * np.cos(s["theta"]), -g * np.sin(s["theta"])

    def gravity_torques(m_p: float | np.ndarray, x_p: float | np.ndarray) -> dict[str, np.ndarray]:
        f_x = (w.m_body + m_p) * g_x * w.r / 2
        f_y = (w.m_body * w.a + m_p * x_p) * g_y * w.r / w.d
        return {"left": f_x - f_y, "right": f_x + f_y}

    tau_g = gravity_torques(base.walker.payload_mass, base.walker.payload_x)
    at_estimate = gravity_torques(s["est_payload_mass"], s["est_payload_x"])
    reported = np.array([(s[f"est_tau_g_{k}"] - at_estimate[k])[settled] for k in at_estimate])
    size = np.array([at_estimate[k][settled] for k in at_estimate])
    assert np.sqrt(np.mean(reported**2)) < 0.002 / abs(slope) * np.sqrt(np.mean(size**2))

    def rms(series: dict[str, np.ndarray], gravity: bool) -> float:
        errors = []
        for side in ("left", "right"):
            e = series[f"est_tau_h_{side}"] - series[f"tau_h_{side}"]
            if gravity:
                e = e + series[f"est_tau_g_{side}"] - tau_g[side]
            errors.append(e[series["t"] >= 1.0])
        return float(np.sqrt(np.mean(np.square(errors))))

    on_level = rms(level, gravity=False)
    assert rms(s, gravity=True) < on_level + 0.01
    coupled = simulate(dataclasses.replace(tilted, estimator="coupled")).series
    assert rms(s, gravity=False) < 0.75 * rms(coupled, gravity=False)


def test_level_floor_reads_no_slope_and_the_other_estimators_none_at_all() -> None:
    """A level floor: the slope estimate stays within its noise (4 standard deviations,
    0.002 rad); the coupled estimator reports a level floor, no slip and no payload."""
    base = scenarios.with_overrides(
        scenarios.get("paper-cooperative"), ("plant=unicycle", "duration=8")
    )
    adaptive = simulate(dataclasses.replace(base, estimator="adaptive")).series
    assert np.all(adaptive["est_slope"][adaptive["t"] >= 1.0] < 0.002)
    coupled = simulate(base).series
    for key in ("est_slope", "est_slip", "est_payload_mass", "est_tau_g_left"):
        assert np.all(coupled[key] == 0.0)


# ------------------------------------------------------------------------------ slip


def _kinematic_inputs(n: int, spin: Callable[[int], float] = lambda k: 0.0) -> list[EstimatorInput]:
    """A walker rolling straight at 0.5 m/s with exact IMU readings; ``spin(k)`` adds to the
    right wheel's angle [rad] what its contact slipped (the gyro and accelerometer do not see
    it)."""
    q = SENSORS.encoder_resolution
    w = 0.5 / NOMINAL.r
    inputs = []
    for k in range(n):
        angle = w * k * DT
        counts = (round(angle / q), round((angle + spin(k)) / q))
        inputs.append(EstimatorInput(*counts, accel_x=0.0, accel_y=0.0, gyro_z=0.0))
    return inputs


def test_slip_test_flags_a_spinning_wheel_and_releases_after_the_hold() -> None:
    """Consistent kinematics: no slip. The right wheel's encoder then runs ahead of what the
    gyro and accelerometer allow by 2 cm/s of rim speed for 0.2 s: slip from the first tick of
    it until ``slip_hold`` after the last, and the speeds follow the encoders meanwhile."""
    est = _estimator()
    slip_speed = 0.02 / NOMINAL.r  # [rad/s] of wheel
    start, stop = 200, 220

    def spin(k: int) -> float:
        return slip_speed * DT * (min(k, stop) - start) if k > start else 0.0

    flags = [est.step(inp).slip for inp in _kinematic_inputs(300, spin)]
    assert not any(flags[: start + 1])
    hold = round(AdaptiveParams().slip_hold / DT)
    assert all(flags[start + 1 : stop + 1])
    assert all(flags[stop + 1 : stop + 1 + hold]) and not any(flags[stop + 2 + hold :])
    # A gate of 4.42 standard deviations of the yaw residual: 1.3 cm/s of one wheel's slip.
    assert est.yaw_residual_std * est._gate * NOMINAL.d == pytest.approx(0.0127, abs=0.0005)


def _gyro_biased(
    name: str, bias: float, seed: int, *overrides: str
) -> tuple[tuple[float, float, float, int], dict[str, Any]]:
    """The guided run of ``name`` on the adaptive estimator with a gyro of turn-on bias
    figure ``bias`` [rad/s]: (the bias drawn, the estimator's gyro bias, its yaw gate, its
    count of bias corrections), and the metrics with the slip flags (``slip``)."""
    scenario = scenarios.with_overrides(
        scenarios.get(name),
        ("estimator=adaptive", f"seed={seed}", f"sensors.imu_gyro_bias={bias}", *overrides),
    )
    loop = make_loop(scenario)
    result = loop.run()
    est = loop.onboard.estimator
    assert isinstance(est, AdaptiveEstimator)
    gate = est._gate * est.yaw_residual_std
    figures = (loop.sensors.gyro_bias, est.gyro_bias, gate, est.bias_corrections)
    return figures, {**result.metrics, "slip": result.series["est_slip"] > 0.5}


@pytest.mark.parametrize(("bias", "seed"), [(0.05, 0), (0.1, 1)])
def test_a_gyro_turn_on_bias_beyond_the_gate_is_learnt_at_the_start(bias: float, seed: int) -> None:
    """A cheap MEMS gyro's turn-on bias, 0.05 to 0.2 rad/s, lies beyond the yaw gate
    (0.025 rad/s). On the ideal plant (nothing slips) the walk starts from rest, where no
    wheel skids: the first period's residual starts the bias's mean, no tick flags slip, the
    bias is learnt within 0.002 rad/s (the mean of 500 residuals has a noise of 2.6e-4 rad/s,
    the trapezoid's error in turns adds about twice that: 6e-4 seen with no bias) and the
    brakes act as with no bias. (The bias learnt only on ticks without slip, each tick failed
    against a bias of 0: slip on every tick, no braking at all.)"""
    overrides = ("plant=unicycle", "duration=5")
    (drawn, learnt, gate, corrections), m = _gyro_biased(
        "paper-cooperative", bias, seed, *overrides
    )
    assert abs(drawn) > gate  # the figure's draw for this seed: 0.032 and -0.134 rad/s
    assert not m["slip"].any() and corrections == 0
    assert learnt == pytest.approx(drawn, abs=0.002)
    _, reference = _gyro_biased("paper-cooperative", 0.0, seed, *overrides)
    assert m["brake_energy_J"] > 0.8 * reference["brake_energy_J"]
    assert m["brake_active_fraction"] > 0.9 * reference["brake_active_fraction"]


def test_a_bias_not_learnt_at_a_start_is_learnt_from_a_steady_slip_flag() -> None:
    """Restarted on a moving walker (as the monitor restarts it), the estimator cannot take
    its first residual for the bias: a bias beyond the gate fails the yaw test on every tick
    and slip is flagged. Once ``bias_check_time`` of flagged ticks scatter about their mean
    no more than the residual's noise, with no forward residual failing, the mean is the
    bias: the flag drops for good and the estimate is the drawn bias within a tenth of the
    gate (the mean of 50 residuals: 8e-4 rad/s of noise). From rest, it is learnt at once."""
    sensor_params = dataclasses.replace(SENSORS, imu_gyro_bias=0.1)
    seed = 1
    walk = synthetic_walk(6.0, walking_push, lambda t: (0.0, 0.0), seed=seed,
                          sensor_params=sensor_params)  # fmt: skip
    drawn = Sensors(sensor_params, np.random.default_rng(seed), DT).gyro_bias
    est = _estimator()
    gate = est._gate * est.yaw_residual_std
    assert abs(drawn) > gate  # 0.034 rad/s
    flags = [est.step(inp).slip for inp in walk["inp"][round(1.5 / DT) :]]  # walking
    n = round(AdaptiveParams().bias_check_time / DT)
    # The first reading has no residual; the n-th residual completes the check.
    assert not flags[0] and all(flags[1:n]) and not any(flags[n:])
    assert est.bias_corrections == 1
    assert est.gyro_bias == pytest.approx(drawn, abs=0.1 * gate)
    est.reset()
    assert not any(est.step(inp).slip for inp in walk["inp"])
    assert est.gyro_bias == pytest.approx(drawn, abs=0.1 * gate) and est.bias_corrections == 1


def test_a_skid_longer_than_the_bias_check_stays_a_skid() -> None:
    """A skid's slip speed changes (the person's push, the brakes): the right wheel slips at
    3 cm/s of rim speed give or take 1.5 cm/s at 2 Hz for 1.5 s, three times
    ``bias_check_time``: flagged throughout, the bias estimate untouched. Its yaw residuals
    scatter 6.6 times the bound of a steady offset (on MuJoCo's slippery floors every 0.5 s
    of skid scattered 8.6 times it or more); a skid steadier than 0.3 cm/s RMS for 0.5 s
    would pass for a bias error (module docstring)."""
    est = _estimator()
    slip_speed = 0.03 / NOMINAL.r  # [rad/s] of wheel
    start, stop = 200, 350

    def slipped(k: int) -> float:  # the integral of the slip speed from start to k
        t = (min(k, stop) - start) * DT
        wave = (1.0 - math.cos(2.0 * math.pi * 2.0 * t)) / (2.0 * math.pi * 2.0)
        return slip_speed * (t + 0.5 * wave) if k > start else 0.0

    flags = [est.step(inp).slip for inp in _kinematic_inputs(400, slipped)]
    assert not any(flags[: start + 1]) and all(flags[start + 1 : stop + 1])
    assert est.bias_corrections == 0 and abs(est.gyro_bias) < 1e-3


def test_no_imu_no_slip_test() -> None:
    """Without IMU readings (NaN, the default) there is nothing to test the wheels against."""
    est = _estimator()
    q = SENSORS.encoder_resolution
    for k in range(100):
        e = est.step(EstimatorInput(k * 50, k * 80))  # wheels at different, changing rates
        assert not e.slip and e.slope == 0.0
    assert est.step(EstimatorInput(5000, 8000)).wheel_speed_left == pytest.approx(
        50 * q / DT, rel=0.05
    )


def _slip_ticks(series: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(truth, flagged) per tick: a contact slipping faster than 1 cm/s, and the estimate's
    flag (``friwalk_mj.benchmarks.bench_estimation.SLIP_SPEED``)."""
    truth = np.maximum(series["slip_left"], series["slip_right"]) > 0.01
    return truth, series["est_slip"] > 0.5


def test_slip_is_detected_on_a_slippery_floor_and_not_on_a_dry_one(mujoco_log: list[str]) -> None:
    """MuJoCo, ``paper-cooperative``: on floor friction 0.3 the braked wheels skid (the
    viscous brake at full level and the rolling resistance take more than 0.3 of the rear
    wheels' load); at least 90 % of the slipping ticks are flagged, and no skid passes for an
    error of the gyro bias. On the dry floor, none."""
    base = scenarios.with_overrides(scenarios.get("paper-cooperative"), ("estimator=adaptive",))
    loop = make_loop(dataclasses.replace(
        base, walker=dataclasses.replace(base.walker, floor_friction=0.3)
    ))  # fmt: skip
    wet = loop.run().series
    truth, flagged = _slip_ticks(wet)
    assert truth.sum() > 50
    assert isinstance(loop.onboard.estimator, AdaptiveEstimator)
    assert loop.onboard.estimator.bias_corrections == 0
    assert np.count_nonzero(truth & flagged) >= 0.9 * truth.sum()
    dry = simulate(base).series
    truth, flagged = _slip_ticks(dry)
    assert not truth.any() and not flagged.any()
    assert not mujoco_log
