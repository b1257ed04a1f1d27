"""Thrust estimators (controllers.estimation, docs/method.md section 7) on synthetic runs of M q'' = Q with known torques.

The synthetic truth is the wheel-coordinate model of docs/method.md, 2.2 (with the centre-of-mass term for
a != 0) integrated by classical RK4 at dt/10 with the person's torque and the brake levels held
piecewise constant, the way the closed loop holds them. RK4's local error at h = 1 ms on dynamics
with rates of a few 1/s is ~(4 h)^5 / 120, far below the encoder resolution. Encoders are the
project's sensor model (``friwalk_mj.sensors``) with the paper's figures; the brake is the paper's
viscous brake with the walker's b_max.

Tolerances are derived from the filters' own steady-state covariances, which follow from the
sensor figures (R_enc = q^2/12 + n^2/3) and the stated process-noise bound; see each test.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from friwalk_mj.controllers.brakes import ViscousBrake
from friwalk_mj.controllers.estimation import (
    ESTIMATOR_KINDS,
    Estimate,
    Estimator,
    EstimatorInput,
    EstimatorParams,
    PaperEstimator,
    TruthSample,
    make_estimator,
)
from friwalk_mj.controllers.estimation.kalman import coupled_model
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.plant import GroundTruth, Pose
from friwalk_mj.sensors import SensorParams, Sensors

DT = 0.01
Q_ENC = math.radians(0.01)
SENSOR_FIGURES = SensorParams()  # the paper's encoders, IMU 0.05 m/s^2 and 0.005 rad/s, no bias
ESTIMATOR_PARAMS = SENSOR_FIGURES.estimator_params()


def _walker(J_body: float | None = None, a: float = 0.0, b_w: float = 0.1) -> WalkerParams:
    """The project's walker (models/friwalk.xml figures); J_body = None keeps its 0.952 kg m^2."""
    return WalkerParams(
        r=0.1,
        d=0.5,
        b_w=b_w,
        b_max=0.1,
        m_body=9.23,
        J_body=0.951996 if J_body is None else J_body,
        J_w=0.0025,
        a=a,
    )


def _half_car(b_w: float = 0.1) -> WalkerParams:
    """J_body = m_body d^2 / 4: M is diagonal and the paper's half-car model is exact."""
    return _walker(J_body=9.23 * 0.5**2 / 4, b_w=b_w)


def _estimator(kind: str, walker: WalkerParams) -> Estimator:
    """An estimator with the paper's sensor figures and the walker's own viscous brake."""
    return make_estimator(kind, walker, DT, ESTIMATOR_PARAMS, ViscousBrake(b_max=walker.b_max))


Profile = Callable[[float], tuple[float, float]]


def simulate(
    walker: WalkerParams,
    n_ticks: int,
    tau: Profile | np.ndarray,
    levels: Profile,
    *,
    holds: Callable[[float], bool] | None = None,
    n_sub: int = 10,
    seed: int = 0,
    sensors: SensorParams = SENSOR_FIGURES,
) -> dict[str, np.ndarray]:
    """Truth and sensor readings at t_k = k DT; torques/levels are those held over [t_{k-1}, t_k].

    ``tau`` is a function of time (sampled at each substep start) or an array of shape
    (n_ticks * n_sub, 2) of per-substep torques. A hold locks both wheels for the period.
    """
    M_inv = np.linalg.inv(walker.wheel_mass_matrix)
    r, d, b_w, b_max = walker.r, walker.d, walker.b_w, walker.b_max
    mar = walker.m_body * walker.a * r
    h = DT / n_sub

    def rates(s: np.ndarray, tq: np.ndarray, lv: tuple[float, float]) -> np.ndarray:
        w_l, w_r = s[2], s[3]
        v, om = r * (w_l + w_r) / 2, r * (w_r - w_l) / d
        Q = np.array(
            [
                tq[0] - (b_w + lv[0] * b_max) * w_l + mar * om * (om / 2 + v / d),
                tq[1] - (b_w + lv[1] * b_max) * w_r + mar * om * (om / 2 - v / d),
            ]
        )
        return np.concatenate([s[2:], M_inv @ Q])

    sens = Sensors(sensors, np.random.default_rng(seed), DT)
    s = np.zeros(4)
    held_tau, held_lv, held_hold = np.zeros(2), (0.0, 0.0), False
    keys = ("t", "angle", "speed", "tau", "level", "hold", "counts")
    out: dict[str, list] = {k: [] for k in keys}
    for k in range(n_ticks):
        t = k * DT
        v, om = r * (s[2] + s[3]) / 2, r * (s[3] - s[2]) / d
        # Brake torques are not needed here (0); the brake levels are those just held.
        truth = GroundTruth(
            t, Pose(0.0, 0.0, 0.0), v, om, s[0], s[1], s[2], s[3], *held_tau, 0.0, 0.0, *held_lv
        )
        m = sens.read(truth)
        out["t"].append(t)
        out["angle"].append(s[:2].copy())
        out["speed"].append(s[2:].copy())
        out["tau"].append(held_tau.copy())
        out["level"].append(held_lv)
        out["hold"].append(held_hold)
        out["counts"].append((m.encoder_counts_left, m.encoder_counts_right))
        lv = levels(t)
        hold = holds(t) if holds is not None else False
        for j in range(n_sub):
            if callable(tau):
                tq = np.asarray(tau(t + j * h), dtype=float)
            else:
                tq = np.asarray(tau[k * n_sub + j], dtype=float)
            if hold:
                s[2:] = 0.0
                continue
            k1 = rates(s, tq, lv)
            k2 = rates(s + 0.5 * h * k1, tq, lv)
            k3 = rates(s + 0.5 * h * k2, tq, lv)
            k4 = rates(s + h * k3, tq, lv)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        held_tau, held_lv, held_hold = tq, lv, hold
    return {k: np.array(v) for k, v in out.items()}


def run_estimator(est, sim: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Feed a synthetic run to an estimator; returns estimates (n, 4) and innovations."""
    est.reset()
    rows, innov = [], []
    for k in range(len(sim["t"])):
        c = sim["counts"][k]
        lv = sim["level"][k]
        inp = EstimatorInput(
            int(c[0]),
            int(c[1]),
            float(lv[0]),
            float(lv[1]),
            bool(sim["hold"][k]),
        )
        e = est.step(inp)
        rows.append(e)
        innov.append(est.innovation)
    return {"est": np.array(rows, dtype=float), "innovation": innov}


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


# ------------------------------------------------------------------ profiles used below


def steps_and_sines(t: float) -> tuple[float, float]:
    """Forward push with a start step, a turning step and quadrature sinusoids [N m]."""
    base = 0.6 if t >= 0.5 else 0.0
    turn = 0.3 if 8.0 <= t < 12.0 else 0.0
    return (
        base + 0.1 * math.sin(math.pi * t) + turn,
        base + 0.1 * math.cos(math.pi * t) - 0.2 * math.sin(0.4 * math.pi * t),
    )


def varying_brakes(t: float) -> tuple[float, float]:
    """Left brake level a slow sinusoid over [0, 1]; right brake alternately off and saturated."""
    return (0.5 + 0.5 * math.sin(0.6 * math.pi * t), 0.0 if (t % 3.0) < 1.5 else 1.0)


STEP_TIMES = (0.5, 8.0, 12.0)


def settle_time(est) -> float:
    """Time for the filter's slowest closed-loop mode to decay by e^-4 [s]."""
    n = est.F.shape[0]
    A = (np.eye(n) - est.gain.reshape(n, -1) @ est.H) @ est.F
    rho = max(abs(np.linalg.eigvals(A)))
    return 4.0 * DT / -math.log(rho)


def outside_steps(t: np.ndarray, window: float) -> np.ndarray:
    mask = t >= 1.0
    for ts in STEP_TIMES:
        mask &= ~((t >= ts) & (t < ts + window))
    return mask


# ------------------------------------------------------------------------------ API


def test_make_estimator_lists_the_kinds() -> None:
    brake = ViscousBrake(b_max=_walker().b_max)
    assert ESTIMATOR_KINDS == ("coupled", "paper", "oracle", "adaptive")
    with pytest.raises(InvalidParameter, match="coupled, paper, oracle, adaptive"):
        make_estimator("kalman", _walker(), DT, ESTIMATOR_PARAMS, brake)
    for kind in ESTIMATOR_KINDS:
        assert make_estimator(kind, _walker(), DT, ESTIMATOR_PARAMS, brake).kind == kind
    with pytest.raises(InvalidParameter, match="dt"):
        make_estimator("paper", _walker(), 0.0, ESTIMATOR_PARAMS, brake)
    with pytest.raises(InvalidParameter, match="encoder_resolution"):
        make_estimator("coupled", _walker(), DT, EstimatorParams(encoder_resolution=0.0), brake)


def test_noise_figures_are_derived_from_the_sensors() -> None:
    p = SensorParams().estimator_params()
    assert p == EstimatorParams()  # the paper's figures
    assert p.encoder_variance == pytest.approx(Q_ENC**2 / 12 + Q_ENC**2 / 3)
    assert p.torque_rate_density == pytest.approx(0.2 * math.sqrt(4 * math.pi * 1.0))
    coupled = _estimator("coupled", _walker())
    assert coupled.R == pytest.approx(p.encoder_variance * np.eye(2))


def test_oracle_passes_truth_through() -> None:
    oracle = _estimator("oracle", _walker())
    e = oracle.step(EstimatorInput(0, 0, truth=TruthSample(1.0, 2.0, 0.3, -0.4)))
    assert tuple(e[:4]) == (1.0, 2.0, 0.3, -0.4)
    assert e[4:] == Estimate(0.0, 0.0, 0.0, 0.0)[4:]  # a level floor, no slip, no payload
    with pytest.raises(InvalidParameter, match="truth"):
        oracle.step(EstimatorInput(0, 0))


@pytest.mark.parametrize("kind", ["paper", "coupled"])
def test_rejects_brake_levels_outside_the_unit_interval(kind: str) -> None:
    est = _estimator(kind, _walker())
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(InvalidParameter, match="brake levels"):
            est.step(EstimatorInput(0, 0, bad, 0.0))


# ------------------------------------------------------------------ model and algebra


def test_coupled_discretisation_is_exact() -> None:
    """F, G against the matrix exponential; Q against direct quadrature of e^{As} L W L' e^{A's}."""
    walker = _walker(a=0.0)
    sigma = 0.7
    F, G, Q = coupled_model(walker, DT, sigma)
    M_inv = np.linalg.inv(walker.wheel_mass_matrix)
    A = np.zeros((6, 6))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 2:4] = -walker.b_w * M_inv
    A[2:4, 4:6] = M_inv
    assert F == pytest.approx(scipy.linalg.expm(A * DT), rel=1e-12, abs=1e-15)
    # G: response to a unit held input = integral of e^{As} ds B (Simpson on 201 points).
    s = np.linspace(0.0, DT, 201)
    B = np.vstack([np.zeros((2, 2)), M_inv, np.zeros((2, 2))])
    L = np.zeros((6, 2))
    L[4:, :] = np.eye(2)
    exps = [scipy.linalg.expm(A * si) for si in s]
    G_num = scipy.integrate.simpson(np.array([e @ B for e in exps]), x=s, axis=0)
    Q_num = scipy.integrate.simpson(
        np.array([e @ L @ L.T @ e.T * sigma**2 for e in exps]), x=s, axis=0
    )
    assert G == pytest.approx(G_num, rel=1e-8, abs=1e-14)
    assert Q == pytest.approx(Q_num, rel=1e-6, abs=1e-18)


def _drive_filterpy(est, sim: dict[str, np.ndarray]) -> np.ndarray:
    """The same filter written with filterpy's predict/update (per-tick covariance recursion).

    Started at the steady-state prior covariance, the recursion stays at its fixed point, so the
    outputs must equal the fused constant-gain implementation to rounding.
    """
    kf = KalmanFilter(dim_x=est.F.shape[0], dim_z=est.H.shape[0], dim_u=2)
    kf.F, kf.B, kf.Q, kf.H, kf.R = est.F, est.G, est.Q, est.H, est.R
    kf.P = est.posterior_covariance.copy()
    # Prediction of the first tick: the filter starts at rest with x = 0.
    est.reset()
    out = []
    origin = sim["counts"][0]
    for k in range(len(sim["t"])):
        lv = sim["level"][k]
        x = kf.x.ravel()
        h = DT / 2
        a_l, a_r, _, _ = est._rates(x[2], x[3], x[4], x[5], *lv)
        _, _, u_l, u_r = est._rates(x[2] + h * a_l, x[3] + h * a_r, x[4], x[5], *lv)
        kf.predict(u=np.array([[u_l], [u_r]]))
        z = [(sim["counts"][k][i] - origin[i]) * Q_ENC for i in range(2)]
        kf.update(np.array(z).reshape(-1, 1))  # column vector (filterpy trap with H set)
        out.append(kf.x.ravel()[2:6].copy())
    return np.array(out)


def test_coupled_fused_step_equals_filterpy() -> None:
    walker = _walker(a=0.157)
    sim = simulate(walker, 300, steps_and_sines, varying_brakes)
    est = _estimator("coupled", walker)
    ours = run_estimator(est, sim)["est"]
    ref = _drive_filterpy(est, sim)
    assert ours[:, :2] == pytest.approx(ref[:, :2], abs=1e-9)
    assert ours[:, 2:4] == pytest.approx(ref[:, 2:], abs=1e-8)


def test_paper_float_step_equals_filterpy() -> None:
    walker = _walker()
    sim = simulate(walker, 300, steps_and_sines, varying_brakes)
    est = _estimator("paper", walker)
    ours = run_estimator(est, sim)["est"]
    for i in range(2):
        kf = KalmanFilter(dim_x=3, dim_z=1)
        kf.F, kf.Q, kf.H, kf.R = est.F, est.Q, est.H, est.R
        kf.P = est.posterior_covariance.copy()
        speeds, taus = [], []
        for k in range(len(sim["t"])):
            kf.predict()
            kf.update(np.array([[(sim["counts"][k][i] - sim["counts"][0][i]) * Q_ENC]]))
            _, a1, a2 = kf.x.ravel()
            speeds.append(a1)
            taus.append(walker.J_eq * a2 + (sim["level"][k][i] * walker.b_max + walker.b_w) * a1)
        assert ours[:, i] == pytest.approx(np.array(speeds), abs=1e-9)
        assert ours[:, 2 + i] == pytest.approx(np.array(taus), abs=1e-9)


def test_brake_as_input_matches_the_exact_time_varying_filter() -> None:
    """The stated approximation costs (almost) nothing.

    Reference: the exact Kalman filter with the brake damping inside the transition, F and Q by
    the matrix exponential / van Loan for each tick's brake levels, and the covariance propagated
    every tick (filterpy ``predict(F=, Q=)``). The steady-state brake-as-input filter must match
    its RMS errors within 3 % on the run with brake levels varying between off and saturated.
    """
    walker = _walker()
    sim = simulate(walker, 1000, steps_and_sines, varying_brakes)
    est = _estimator("coupled", walker)
    ours = run_estimator(est, sim)["est"]
    M_inv = np.linalg.inv(walker.wheel_mass_matrix)
    sigma = est.params.torque_rate_density
    kf = KalmanFilter(dim_x=6, dim_z=2)
    kf.H, kf.R, kf.P = est.H, est.R, est.posterior_covariance.copy()
    origin = sim["counts"][0]
    ref = []
    for k in range(len(sim["t"])):
        lv = sim["level"][k]
        A = np.zeros((6, 6))
        A[0:2, 2:4] = np.eye(2)
        A[2:4, 2:4] = -M_inv @ np.diag(walker.b_w + walker.b_max * np.asarray(lv))
        A[2:4, 4:6] = M_inv
        LWL = np.zeros((6, 6))
        LWL[4:, 4:] = sigma**2 * np.eye(2)
        vl = np.zeros((12, 12))
        vl[:6, :6], vl[:6, 6:], vl[6:, 6:] = -A, LWL, A.T
        C = scipy.linalg.expm(vl * DT)
        F = C[6:, 6:].T
        Q = F @ C[:6, 6:]
        kf.predict(F=F, Q=0.5 * (Q + Q.T))
        kf.update(((sim["counts"][k] - origin) * Q_ENC).reshape(2, 1))
        ref.append(kf.x.ravel()[2:6].copy())
    ref = np.array(ref)
    mask = sim["t"] >= 1.0
    for cols in (slice(0, 2), slice(2, 4)):
        truth = sim["speed"] if cols.start == 0 else sim["tau"]
        e_ours = rms((ours[:, cols] - truth)[mask])
        e_ref = rms((ref[:, cols] - truth)[mask])
        assert e_ours < 1.03 * e_ref, (e_ours, e_ref)


# ------------------------------------------------------------------ accuracy and consistency


def noise_only_covariance(est) -> np.ndarray:
    """Posterior error covariance due to the encoder noise alone (no process noise).

    With a constant gain the posterior error obeys e_k = A e_{k-1} + (I - K H) w_k - K v_k,
    A = (I - K H) F. Without process noise w (a truth that varies slowly compared with the filter's
    bandwidth) P = A P A' + K R K' (discrete Lyapunov equation), R from the sensor figures.
    """
    n = est.F.shape[0]
    K = est.gain.reshape(n, -1)
    A = (np.eye(n) - K @ est.H) @ est.F
    return scipy.linalg.solve_discrete_lyapunov(A, K @ est.R @ K.T)


def noise_only_std(est, walker: WalkerParams, level: float) -> tuple[float, float]:
    """(speed, human torque) standard deviations of the noise-only error (see above)."""
    P = noise_only_covariance(est)
    if isinstance(est, PaperEstimator):
        # tau^h = J_eq alpha'' + (b_w + level b_max) alpha'
        c = np.array([0.0, walker.b_w + level * walker.b_max, walker.J_eq])
        return math.sqrt(P[1, 1]), math.sqrt(c @ P @ c)
    return math.sqrt(P[2, 2]), math.sqrt(P[4, 4])


def constant_brakes(t: float) -> tuple[float, float]:
    return (0.5, 0.5)


@pytest.mark.parametrize(
    ("kind", "walker", "levels"),
    [
        ("paper", _half_car(), constant_brakes),
        ("coupled", _half_car(), varying_brakes),
        ("coupled", _walker(a=0.157), varying_brakes),
    ],
    ids=["paper-halfcar-constant-brakes", "coupled-halfcar", "coupled-project-walker"],
)
def test_filters_converge_to_the_truth(kind: str, walker: WalkerParams, levels: Profile) -> None:
    """Steps and sinusoids of the push, on a walker for which the filter's model holds.

    Tolerance: away from the steps (one settling time of the slowest closed-loop mode after each)
    the truth varies slowly compared with the filter's bandwidth, so the error is the filter's
    response to the encoder noise: standard deviation sigma_n from the noise-only Lyapunov
    equation (``noise_only_covariance``; R_enc = q^2/12 + n^2/3 from the sensor figures). The RMS
    error must be within 1.1 sigma_n: 10 % for the lag behind the 0.5 Hz sinusoids (~15 ms x
    0.3 N m/s = 0.005 N m, below 0.15 sigma_n), the finite sample and the dither's
    position-dependent variance. The paper filter's model holds only with the brake level
    constant (it does not model brake changes: see ``test_paper_filter_mistakes_brake_changes``).
    Within a settling time of a step the torque error stays below the step (0.6 N m) + 3 sigma.
    The filter's own claim, the full posterior standard deviation, must bound the errors too.
    """
    sim = simulate(walker, 2000, steps_and_sines, levels)
    est = _estimator(kind, walker)
    res = run_estimator(est, sim)["est"]
    level = 0.5 if levels is constant_brakes else 1.0
    sigma_speed, sigma_tau = noise_only_std(est, walker, level)
    mask = outside_steps(sim["t"], settle_time(est))
    err_speed = res[:, :2] - sim["speed"]
    err_tau = res[:, 2:4] - sim["tau"]
    assert np.all(np.isfinite(res[:, :4]))
    assert rms(err_speed[mask]) < 1.1 * sigma_speed, (rms(err_speed[mask]), sigma_speed)
    assert rms(err_tau[mask]) < 1.1 * sigma_tau, (rms(err_tau[mask]), sigma_tau)
    P = est.posterior_covariance
    claimed = math.sqrt(P[1, 1] if kind == "paper" else P[2, 2])
    assert rms(err_speed[mask]) < claimed
    assert np.max(np.abs(err_tau[sim["t"] >= 0.5])) < 0.6 + 3 * sigma_tau


def test_paper_filter_mistakes_brake_changes_for_pushes() -> None:
    """A limit of the paper's filter: the brake is not in its model, only in eq. 8 afterwards.

    Half-car walker (its model is otherwise right), steady push, the right brake switched between
    off and saturated every 1.5 s at ~6 rad/s: the brake torque jumps by b_max alpha' ~ 0.6 N m.
    eq. 8 adds the new brake torque at once while the filtered acceleration needs a settling time
    to follow, so tau^h_r spikes by a good part of the jump (> 0.25 N m, i.e. > 6 sigma_n). The
    coupled filter, which takes the brake torque as an input, stays within 4 sigma_n.
    """
    walker = _half_car()
    sim = simulate(walker, 1200, lambda t: (0.6, 0.6), varying_brakes)
    switch = np.zeros(len(sim["t"]), dtype=bool)
    for ts in np.arange(1.5, 12.0, 1.5):
        switch |= (sim["t"] >= ts) & (sim["t"] < ts + 0.2)
    peak = {}
    for kind in ("paper", "coupled"):
        est = _estimator(kind, walker)
        res = run_estimator(est, sim)["est"]
        err = np.abs(res[:, 3] - sim["tau"][:, 1])
        peak[kind] = (err[switch].max(), noise_only_std(est, walker, 1.0)[1])
    assert peak["paper"][0] > 0.25 and peak["paper"][0] > 6 * peak["paper"][1], peak
    assert peak["coupled"][0] < 4 * peak["coupled"][1], peak


def _random_walk_torques(n_ticks: int, n_sub: int, density: float, seed: int) -> np.ndarray:
    """Random-walk torques at the design density, piecewise constant over dt / n_sub."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, density * math.sqrt(DT / n_sub), (n_ticks * n_sub, 2))
    return np.cumsum(steps, axis=0)


def _nis_interval(n_samples: int, dim: int) -> tuple[float, float]:
    """95 % interval of the average NIS of n_samples independent dim-dimensional innovations."""
    lo, hi = chi2.ppf([0.025, 0.975], n_samples * dim)
    return lo / n_samples, hi / n_samples


def _expected_nis(est, walker: WalkerParams, level: float) -> float:
    """E[NIS] of the steady-state coupled filter when both brakes are held at ``level``.

    The gain is computed for the rolling resistance alone; with the brakes on the true error
    dynamics are A = F_b (I - K H) with F_b, Q_b the exact discretisation including the brake
    damping. The actual prior covariance solves P = A P A' + F_b K R K' F_b' + Q_b (fixed-gain
    Lyapunov equation); E[NIS] = trace(S^-1 (H P H' + R)). It is 2 when level = 0.
    """
    M_inv = np.linalg.inv(walker.wheel_mass_matrix)
    A = np.zeros((6, 6))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 2:4] = -(walker.b_w + level * walker.b_max) * M_inv
    A[2:4, 4:6] = M_inv
    LWL = np.zeros((6, 6))
    LWL[4:, 4:] = est.params.torque_rate_density**2 * np.eye(2)
    vl = np.zeros((12, 12))
    vl[:6, :6], vl[:6, 6:], vl[6:, 6:] = -A, LWL, A.T
    C = scipy.linalg.expm(vl * DT)
    F_b = C[6:, 6:].T
    Q_b = F_b @ C[:6, 6:]
    K, H, R = est.gain, est.H, est.R
    A_err = F_b @ (np.eye(6) - K @ H)
    P = scipy.linalg.solve_discrete_lyapunov(A_err, F_b @ K @ R @ K.T @ F_b.T + 0.5 * (Q_b + Q_b.T))
    S_act = H @ P @ H.T + R
    return float(np.trace(np.linalg.solve(est.innovation_covariance, S_act)))


@pytest.mark.parametrize(("kind", "level"), [("paper", 0.0), ("coupled", 0.0), ("coupled", 1.0)])
def test_innovations_are_consistent(kind: str, level: float) -> None:
    """Average NIS inside the chi-square 95 % interval when the truth follows the filter's model.

    Torques are random walks at the design density, varying every millisecond (dt/10), close to
    the continuous random walk the filters assume; encoders are the sensor model (dithered
    quantisation, variance R_enc on average over positions). The first 0.5 s is skipped.
    Paper: its model holds only for a diagonal M without damping (jerk = tau^h' / J_eq), so the
    walker is the half-car one with b_w = 0 and the brakes off. Coupled: the project's walker
    (coupled M, b_w = 0.1), brakes off, or both held saturated: then the steady-state gain, computed
    without the brake's damping, over-predicts its innovation variance slightly and the interval
    is scaled to the derived expectation E[NIS] (``_expected_nis``, ~0.975 x 2).
    """
    walker = _walker() if kind == "coupled" else _half_car(b_w=0.0)
    est = _estimator(kind, walker)
    n_ticks = 3000
    tau = _random_walk_torques(n_ticks, 10, est.params.torque_rate_density, seed=3)
    sim = simulate(walker, n_ticks, tau, lambda t: (level, level), seed=4)
    nu = np.array(run_estimator(est, sim)["innovation"][50:])
    if kind == "paper":
        S = est.innovation_covariance[0, 0]
        nis = (nu**2).sum(axis=1) / S  # two independent scalar filters
        expected = 2.0
    else:
        S_inv = np.linalg.inv(est.innovation_covariance)
        nis = np.einsum("ki,ij,kj->k", nu, S_inv, nu)
        expected = _expected_nis(est, walker, level)
        if level == 0.0:
            assert expected == pytest.approx(2.0, rel=1e-6)
        else:
            assert 1.9 < expected < 2.0
    lo, hi = _nis_interval(len(nis), 2)
    scale = expected / 2.0
    assert lo * scale <= nis.mean() <= hi * scale, (nis.mean(), lo * scale, hi * scale)


@pytest.mark.parametrize(
    ("levels", "max_ratio"),
    [(varying_brakes, 0.75), (constant_brakes, 0.95)],
    ids=["varying", "constant"],
)
def test_coupled_beats_paper_when_the_half_car_model_is_wrong(
    levels: Profile, max_ratio: float, capsys
) -> None:
    """J_body = 0.952 kg m^2 != m_body d^2 / 4 = 0.577: M_12 = -0.015 vs M_11 = 0.064.

    Same synthetic run (pushes with a turning part, same encoder readings) for both filters.
    The ratio of human-torque RMSE (coupled / paper) is printed. With varying brakes the paper
    filter suffers both the dropped coupling and the brake transients (measured ratio ~0.6); with
    constant brakes only the coupling (~0.87: the coupling bias is ~0.02 N m under a 0.04 N m
    noise floor common to both).
    """
    walker = _walker()
    sim = simulate(walker, 2000, steps_and_sines, levels)
    mask = sim["t"] >= 1.0
    result = {}
    for kind in ("paper", "coupled"):
        res = run_estimator(_estimator(kind, walker), sim)["est"]
        result[kind] = (
            rms((res[:, :2] - sim["speed"])[mask]),
            rms((res[:, 2:4] - sim["tau"])[mask]),
        )
    ratio = result["coupled"][1] / result["paper"][1]
    with capsys.disabled():
        print(
            f"\n[estimation, {levels.__name__}] speed RMSE paper {result['paper'][0]:.4f} "
            f"coupled {result['coupled'][0]:.4f} rad/s; tau_h RMSE paper {result['paper'][1]:.4f} "
            f"coupled {result['coupled'][1]:.4f} N m; ratio {ratio:.2f}"
        )
    assert ratio < max_ratio


# ------------------------------------------------------------------ edge cases


@pytest.mark.parametrize("kind", ["paper", "coupled"])
def test_wheel_slower_than_one_count_per_tick(kind: str) -> None:
    """Both wheels at 0.005 rad/s: 0.29 counts per tick, most count increments are zero.

    Truth alpha = 0.005 t (held by a push b_w 0.005, brakes off). Raw count differences are 0 or
    0.0175 rad/s; the filtered speed must be finite and (after 2 s of start-up from rest):
    - RMS error within 1.1 sigma_n, the noise-only standard deviation (as in the convergence test);
    - mean over the last T = 10 s within 10 sigma_alpha / T of 0.005: with constant gains the
      sum of the speed estimates telescopes to the change of the estimated angle over the window
      plus gain-weighted changes of the other states, so the window-mean error is the end-state
      errors over T: ~sqrt(2) sigma_alpha for the angle plus comparable terms, about 2 sigma_alpha;
      5 standard deviations gives 10 sigma_alpha / T (sigma_alpha: posterior angle std);
    - the torque estimate within 4 sigma_n of the true b_w 0.005.
    """
    walker = _walker()
    est = _estimator(kind, walker)
    speed = 0.005
    n = 1200
    sim_angle = speed * DT * np.arange(n)
    rng = np.random.default_rng(11)
    noise = rng.uniform(-Q_ENC, Q_ENC, (n, 2))
    counts = np.floor((sim_angle[:, None] + noise) / Q_ENC + 0.5).astype(int)
    assert np.mean(np.diff(counts[:, 0]) == 0) > 0.3  # the regime this test is about
    out = np.array(
        [est.step(EstimatorInput(int(c[0]), int(c[1]), 0.0, 0.0)) for c in counts], dtype=float
    )
    assert np.all(np.isfinite(out))
    sigma_speed, sigma_tau = noise_only_std(est, walker, 0.0)
    window = out[200:]
    assert rms(window[:, :2] - speed) < 1.1 * sigma_speed
    P = est.posterior_covariance
    T = len(window) * DT
    bound = 10.0 * math.sqrt(P[0, 0]) / T
    for i in range(2):
        assert abs(window[:, i].mean() - speed) < bound, (window[:, i].mean(), bound)
    assert np.all(np.abs(window[:, 2:4] - walker.b_w * speed) < 4 * sigma_tau)


@pytest.mark.parametrize("kind", ["paper", "coupled"])
def test_stop_reversal_saturation_and_hold_stay_finite(kind: str) -> None:
    """Push, saturate both brakes while pulling back (stop and reverse), hold, release, push on."""

    def tau(t: float) -> tuple[float, float]:
        if t < 2.0:
            return (0.8, 0.5)
        if t < 5.0:
            return (-0.5, -0.9)  # pull back: the wheels stop and reverse
        return (0.4, 0.4)

    def levels(t: float) -> tuple[float, float]:
        return (1.0, 1.0) if 2.0 <= t < 5.0 else (0.2, 0.0)

    def holds(t: float) -> bool:
        return 6.0 <= t < 7.0

    walker = _walker(a=0.157)
    sim = simulate(walker, 1000, tau, levels, holds=holds)
    speed = sim["speed"]
    assert speed[:, 0].max() > 0.5 and speed[:, 0].min() < -0.5  # it did reverse
    est = _estimator(kind, walker)
    res = run_estimator(est, sim)["est"]
    assert np.all(np.isfinite(res))
    held = sim["hold"]
    assert np.all(res[held, :2] == 0.0)
    # While held the torque estimate is the last one before the hold; after the release the
    # filter restarts from rest, as the wheels do: no memory of the pre-hold speed.
    first = int(np.argmax(held))
    assert np.all(res[held, 2:4] == res[first - 1, 2:4])
    t = sim["t"]
    after = (t >= 7.0) & (t < 7.2)
    assert np.max(np.abs(res[after, :2] - speed[after])) < 0.1
    # Away from the transitions the estimates are back near the truth.
    calm = ((t > 1.0) & (t < 2.0)) | ((t > 3.0) & (t < 5.0)) | (t > 8.0)
    assert rms((res[:, :2] - speed)[calm]) < 0.05
    assert rms((res[:, 2:4] - sim["tau"])[calm]) < 0.3


def test_counts_far_from_the_origin_keep_precision() -> None:
    """An odometer reading of 10^9 counts at start: only differences enter the filter."""
    walker = _walker()
    for kind in ("paper", "coupled"):
        est = _estimator(kind, walker)
        base = 10**9
        for k in range(100):
            e = est.step(EstimatorInput(base + k, base + 2 * k, 0.0, 0.0))
        assert e.wheel_speed_left == pytest.approx(Q_ENC / DT, rel=0.05)
        assert e.wheel_speed_right == pytest.approx(2 * Q_ENC / DT, rel=0.05)


def test_coupled_uses_the_brake_as_a_known_input() -> None:
    """Coasting to rest under a saturated brake with no push: the coupled torque estimate stays
    near zero (the deceleration is explained by the brake), unlike a model without the brake."""
    walker = _walker()

    def tau(t: float) -> tuple[float, float]:
        return (1.0, 1.0) if t < 1.0 else (0.0, 0.0)

    def levels(t: float) -> tuple[float, float]:
        return (0.0, 0.0) if t < 1.0 else (1.0, 1.0)

    sim = simulate(walker, 400, tau, levels)
    est = _estimator("coupled", walker)
    res = run_estimator(est, sim)["est"]
    coast = sim["t"] > 1.5
    sigma_tau = math.sqrt(est.posterior_covariance[4, 4])
    assert rms(res[coast, 2:4]) < sigma_tau
