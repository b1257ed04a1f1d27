"""The adaptive estimator: unknown payload, slope from the IMU and wheel slip (docs/method.md, 7).

Four stages per control tick, in this order:

1. **Slip test** (model-free kinematics). Over the period that just ended the encoders give
   the mean wheel speeds, hence the mean yaw rate omega_enc = r (D alpha_r - D alpha_l) / (d dt)
   and forward speed v_enc = r (D alpha_l + D alpha_r) / (2 dt). Without slip they are the
   walker's: the yaw residual e_w = (g_k + g_(k-1))/2 - b_g - omega_enc (gyro readings g, whose
   trapezoid is the period's mean to second order; b_g the gyro bias) and the forward residual
   e_v = ((f_k + f_(k-1))/2 + g_x) dt - (v_enc,k - v_enc,(k-1)) (accelerometer readings f, each
   the mean forward specific force of a period; g_x the gravity along the heading) are noise of
   known size, var(e_w) = (r/d)^2 4 R_enc / dt^2 + s_g^2 / 2 and
   var(e_v) = (r / (2 dt))^2 12 R_enc + s_a^2 dt^2 / 2 (R_enc the encoder variance, s_g and
   s_a the gyro's and accelerometer's noise per reading). A residual beyond the two-sided
   Gaussian gate of false-alarm probability ``slip_false_alarm`` per tick flags a slip, held for
   ``slip_hold`` after the last tick that failed. The gyro bias is the slow mean of e_w over the
   ticks without slip (``gyro_bias_time_constant``). Learnt only there, a bias estimate off by
   more than the gate (0.025 rad/s; a cheap MEMS gyro's turn-on bias reaches 0.05 to 0.2 rad/s)
   would fail every tick and never be corrected, slip flagged for the whole walk and the
   guidance off; two things prevent it:
   - the first period of a (re)start from rest (the wheels slower than a push jump moves them,
     the test of stage 2) passes whatever its yaw residual: a walker at rest does not skid, and
     the residual starts the bias's mean;
   - a flagged slip is checked every ``bias_check_time`` of it (its flagged ticks): if its yaw
     residuals scatter about their mean no more than their noise does (their sum of squared
     deviations within the chi-square bound of false alarm ``slip_false_alarm``) and no forward
     residual failed, the residuals are a steady offset, an error of the bias estimate: the
     bias takes their mean (its mean restarting as one of that many residuals) and the flag
     drops (counted in ``bias_corrections``). A skid's residuals flicker from tick to tick and
     its speed changes show in the forward residual: on floor friction 0.2 and 0.3 every
     0.5 s window of a skid scattered 8.6 times the bound or more, and in each a forward
     residual failed too (docs/estimation.md). After a (re)start on a moving walker (a
     restart of the monitor's) an unknown bias beyond the gate costs that 0.5 s of slip.
2. **Kalman filter** of the wheel speeds and the person's push, with the payload as a parameter
   theta = (m_p, x_p): its mass and its position ahead of the axle, a point mass on the centre
   line (``friwalk_mj.walker_spec.with_payload`` for the same walker), so that
   m_body' = m_body + m_p, (m_body a)' = m_body a + m_p x_p and J_body' = J_body + m_p x_p^2 set
   M(theta) and the centre-of-mass term c. The state is (alpha_l, alpha_r, alpha_l', alpha_r',
   psi_l, psi_r), psi = M^-1 tau^h the acceleration of the person's push, so that

       q'' = psi + M(theta)^-1 u,   u = tau^b(level, q') - b_w q' + c(q'; theta) + tau^g(theta),

   u every torque the filter knows: the brake at its held level, the rolling resistance, the
   centre-of-mass term and gravity, tau^g = [F_x r/2 - F_y a' r/d, F_x r/2 + F_y a' r/d] with
   (F_x, F_y) = m_body' (g_x, g_y) from stage 4. psi is a random walk of covariance density
   sigma_tau^2 M_0^-1 M_0^-T (M_0 the nominal walker's: the push's rate bound of ``coupled``).
   Prediction: classical RK4 over the period with psi, the payload and the brake levels held.
   Measurements: the two encoder angles and, with an accelerometer, its forward reading plus
   the gravity along the heading, the period's mean forward acceleration (r/2)(psi_l + psi_r +
   mean of M^-1 u), of the sensor's variance plus that of psi's own change within the period.
   The model is the integrator chain with an input, linear and time-invariant: a steady-state
   gain from the discrete algebraic Riccati equation (the tests check it against filterpy's
   ``KalmanFilter`` step by step). Three departures from that gain, each for one tick:
   - an innovation less likely than ``outlier_probability`` under the model is a push that
     jumped (starting to walk): that tick takes the gain of the settled prior plus a jump of
     ``push_jump_std``, at most once per settling time of the filter;
   - while slipping the wheel model does not hold: each tick takes the gain of the settled
     prior plus an uninformative change of the speeds (``SLIP_SPEED_STD``), so that the
     encoders alone set them and the push keeps its value;
   - at a (re)start on a moving walker (a second reading beyond what a push jump reaches from
     rest) the speeds start at the period's mean, not at rest.
   The person's torque reported is tau^h = M(theta) psi.
3. **Payload by recursive least squares on the filter's innovations** (the recursive
   prediction-error method: Ljung and Soderstrom, *Theory and Practice of Recursive
   Identification*, MIT Press 1983). To first order in the payload's error the prediction error
   is nu_k = phi_k (theta - theta_hat) + e_k, e_k the innovation of the right payload (zero mean,
   covariance S), phi_k the sensitivity of the predicted measurements to theta: through
   s = d x / d theta, s_k^- = J_k s_(k-1)^+ + D_k (J, D the prediction's Jacobians in the state
   and in theta, by forward differences) and s_k^+ = s_k^- - K phi_k, the payload's effect
   *after* the push estimate has followed what it can. Each tick:
   L = P phi^T (phi P phi^T + S)^-1, theta_hat += L nu, P = (I - L phi) P, the state moved by
   s^+ (theta_hat change), then P += the payload's random walk over dt (``payload_mass_rate``,
   ``payload_x_rate``), so that a bag put on the seat mid-walk is followed. The mass is
   projected onto [0, ``MAX_PAYLOAD``], the position onto [-``MAX_REACH``, ``MAX_REACH``]. Which
   information is used, and why:
   - only the brake and the centre-of-mass term identify the payload; the rolling resistance
     and gravity enter D at the current estimate: a person supplies the rolling resistance
     they feel (it grows with the speed as their push does), and the gravity comes from the
     same accelerometer;
   - the mass only from the forward channel (the encoders' mean and the accelerometer), the
     position from both: the yaw channel carries what the wheel model lacks (the casters'
     realignment torques on the MuJoCo walker) and, in closed loop, differential braking that
     follows the estimate's own errors; with the mass from it too the nominal walker's
     human-torque RMSE rose from 0.054 to 0.060 N m (4 seeds of ``paper-cooperative``, with
     10 kg it fell from 0.092 to 0.086);
   - no update during slip, on an outlier, or within the filter's settling time after either
     or after a (re)start.
   (An extended Kalman filter with m_p and x_p as two more states of the torque model,
   tried first, was biased: on the ideal walker with 10 kg on board it settled at
   3.3 +- 1.5 kg, crediting the payload with accelerations the push's random walk follows
   anyway: the parameter bias Ljung, IEEE Trans. Autom. Control 1979, traces to the gain's
   dependence on the parameter. The filter of the push's acceleration psi has a gain that does
   not depend on the payload, and the prediction-error method is his remedy.)
4. **Gravity from the IMU**. Without slip (and for the filter's settling time after one), the
   gravity along and across the heading is the walker's own acceleration from the filter's speeds minus the
   specific force, g_x = (v_k - v_(k-1)) / dt - f_x and g_y = mean(omega v) - f_y (omega from the
   gyro). The slope is fixed to the floor, not to the walker, so both are turned into a
   floor-fixed frame by the heading integrated from the gyro, averaged there over
   ``slope_time_constant`` (a growing window until then) and turned back at the current
   heading; the slope is asin(|g_h| / g), whatever its direction.

What is observable, and when: the wheel speeds always; psi, the push's acceleration with
everything the model gets wrong, always; the payload only through the walker's response to
the torques the filter knows, faster than the push's random walk can follow them: a change of
brake level, and the centre-of-mass terms while turning. The mass shows while a known torque
accelerates the walker, its position while it turns; steady walking on a level floor says
nothing of either, and a wrong payload costs nothing there (its torque error is the mass error
times the acceleration). Before the first brake acts (the start of a walk) the mass is not
observable at all. The slope shows whenever the IMU is read without slip.

Limits: the accelerometer cannot tell a slope from its own bias (the bias enters the slope
estimate); a steady skid of both wheels at one slip speed is invisible to a yaw gyro and a
forward accelerometer alike (only its onset and end show); while the holding brake is on the
torques are unobservable (kept, as in ``coupled``); the position estimate is biased towards the
axle in closed loop (docs/estimation.md); a differential skid whose slip speed held still within
the gyro's noise for ``bias_check_time``, the common speed too, would pass for an error of the
gyro bias (none of the measured skids came near).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.special import ndtri
from scipy.stats import chi2

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.estimation.base import (
    Estimate,
    EstimatorBase,
    EstimatorInput,
    EstimatorParams,
    check_levels,
)
from friwalk_mj.controllers.estimation.kalman import chain_model, steady_state_gain
from friwalk_mj.controllers.validation import InvalidParameter, each, in_range, positive
from friwalk_mj.controllers.walker import GRAVITY, WalkerParams

# A rollator carries shopping, not a second person [kg]; the payload estimate stays below.
MAX_PAYLOAD = 100.0
# Nothing rides on a rollator more than a metre ahead of or behind its axle [m].
MAX_REACH = 1.0
# Per-period speed change the filter allows a slipping wheel [rad/s]: uninformative, ten times
# what a rolling wheel of the walker changes in a period even under a full push (M^-1 2 N m
# dt ~ 0.3 rad/s), so that during slip the encoders alone set the speeds.
SLIP_SPEED_STD = 10.0
# Forward-difference steps of the prediction's Jacobians: speeds and pushes (relative to
# max(1, |x|)), and (m_p [kg], x_p [m]).
_FD_STEP = 1e-6
_THETA_STEPS = (1e-4, 1e-6)


@dataclass(frozen=True)
class AdaptiveParams:
    """The adaptive estimator's design figures (module docstring), each with its reasoning.

    Attributes:
        payload_mass_std: prior standard deviation of the payload mass around none [kg]: a
            full shopping bag or two.
        payload_x: prior position of a payload ahead of the axle [m]: where a rollator carries
            loads, its seat and basket (0.20 and 0.22 m on the packaged walker).
        payload_x_std: prior standard deviation of that position [m]: half the distance from
            the axle to the front casters either way covers the footprint.
        payload_mass_rate: random-walk density of the payload mass [kg / s^(1/2)]: a change of
            a few kilograms (a bag on the seat) at most every few tens of seconds,
            5 kg / sqrt(25 s).
        payload_x_rate: random-walk density of its position [m / s^(1/2)]: a load moved by
            0.1 m over the same 25 s.
        slope_time_constant: averaging time of the gravity estimate [s]: a ramp reaches the
            rear axle within the walker's wheelbase, 0.58 m, about a second at walking pace.
        gyro_bias_time_constant: averaging time of the gyro bias [s]: far longer than a slip
            (tenths of a second to a few seconds), far shorter than a bias drifts (minutes).
        bias_check_time: how long a flagged slip is watched before its yaw residuals, if
            they scatter no more than their noise about a steady offset and no forward
            residual failed, are taken for an error of the gyro bias estimate rather than a
            skid [s] (module docstring): a turn-on bias holds still, a skid's residuals
            flicker from tick to tick. On floor friction 0.2 and 0.3 every 0.5 s window of a
            skid scattered 8.6 times the bound or more, 0.3 s ones 3.3 times, 0.2 s ones down
            to a quarter of it (a skid's slow onset); 0.5 s is the slip flagged for a bias
            beyond the gate that a start from rest did not learn.
        slip_false_alarm: false-alarm probability of each slip test per tick: 1e-5, under one
            false tick in an hour of walking at 100 Hz for the two tests together.
        slip_hold: how long a slip stays flagged after the last tick that failed a test [s]:
            a skid's residuals flicker through zero from tick to tick (10 ticks).
        outlier_probability: an innovation less likely than this under the filter's own
            model (its normalised square beyond the chi-square quantile) is something the model
            does not know, a push that starts at once or a bump, not evidence about the
            payload, which is then not updated: 1e-3, a tenth of a second in two minutes.
        push_jump_std: the size of such a jump of the push per wheel [N m], for the one-tick
            gain that follows it: starting to walk, 20 N per handle.
    """

    payload_mass_std: float = 10.0
    payload_x: float = 0.2
    payload_x_std: float = 0.15
    payload_mass_rate: float = 1.0
    payload_x_rate: float = 0.02
    slope_time_constant: float = 0.5
    gyro_bias_time_constant: float = 10.0
    bias_check_time: float = 0.5
    slip_false_alarm: float = 1e-5
    slip_hold: float = 0.1
    outlier_probability: float = 1e-3
    push_jump_std: float = 2.0

    def __post_init__(self) -> None:
        each(
            "adaptive",
            positive,
            self,
            "payload_mass_std",
            "payload_x_std",
            "payload_mass_rate",
            "payload_x_rate",
            "slope_time_constant",
            "gyro_bias_time_constant",
            "bias_check_time",
            "push_jump_std",
        )
        in_range("adaptive", "payload_x", self.payload_x, -MAX_REACH, MAX_REACH, "m")
        in_range("adaptive", "slip_false_alarm", self.slip_false_alarm, 1e-15, 0.5)
        in_range("adaptive", "slip_hold", self.slip_hold, 0.0, 10.0, "s")
        in_range("adaptive", "outlier_probability", self.outlier_probability, 1e-15, 0.5)

    @property
    def slip_gate(self) -> float:
        """Two-sided Gaussian gate of ``slip_false_alarm``, in standard deviations (4.42)."""
        return float(-ndtri(0.5 * self.slip_false_alarm))


ENCODERS, ENCODERS_IMU, SLIP = "encoders", "encoders+accelerometer", "slip"


class _Measurement(NamedTuple):
    """One measurement model of the filter: its steady-state gain, and the one-tick gain of a
    push that jumps (``jump_gain``: the steady-state prior plus ``Q_jump``)."""

    H: np.ndarray
    R: np.ndarray
    gain: np.ndarray
    prior_covariance: np.ndarray
    innovation_covariance: np.ndarray
    jump_gain: np.ndarray

    @classmethod
    def of(
        cls, F: np.ndarray, Q: np.ndarray, H: np.ndarray, R: np.ndarray, Q_jump: np.ndarray
    ) -> _Measurement:
        K, P, S = steady_state_gain(F, H, Q, R)
        model = cls(H, R, K, P, S, K)
        return model._replace(jump_gain=model.jump_gain_of(Q_jump))

    def jump_gain_of(self, Q_extra: np.ndarray) -> np.ndarray:
        """The gain of one update whose prior is the settled one plus ``Q_extra``."""
        H, P = self.H, self.prior_covariance + Q_extra
        return np.linalg.solve(H @ P @ H.T + self.R, H @ P).T


@dataclass
class _Imu:
    """The IMU stages' memory: previous readings, gyro bias, heading and gravity."""

    gyro: float = math.nan
    accel_x: float = math.nan
    speed: float = math.nan
    yaw_rate: float = math.nan
    omega_v: float = math.nan
    bias: float = 0.0
    bias_n: int = 0
    # The flagged ticks' yaw residuals since the last check of a steady offset: their count,
    # sum and sum of squares, and whether a forward residual failed among them.
    block_n: int = 0
    block_sum: float = 0.0
    block_squares: float = 0.0
    block_forward: bool = False
    heading: float = 0.0
    gravity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    gravity_n: int = 0


class AdaptiveEstimator(EstimatorBase):
    """Wheel speeds, the person's torques, the payload, the slope and slip (module docstring).

    ``design``: its design figures (:class:`AdaptiveParams`, the defaults when None).
    """

    kind = "adaptive"

    def __init__(
        self,
        walker: WalkerParams,
        dt: float,
        params: EstimatorParams,
        brake: BrakeModel,
        design: AdaptiveParams | None = None,
    ) -> None:
        super().__init__(walker, dt, params, brake)
        self.design = design = design if design is not None else AdaptiveParams()
        if not isinstance(design, AdaptiveParams):
            raise InvalidParameter(
                f"the adaptive estimator needs AdaptiveParams, got {type(design).__name__}"
            )
        w = walker
        self._ma0 = w.m_body * w.a
        M0_inv = np.linalg.inv(w.wheel_mass_matrix)
        density = params.torque_rate_density**2 * M0_inv @ M0_inv.T
        self.F, self.Q = chain_model(dt, density)
        r, d, R_enc = w.r, w.d, params.encoder_variance
        # Measurements: the encoder angles, and the accelerometer's forward reading plus
        # gravity, the period's mean acceleration (r/2)(psi_l + psi_r + known), whose variance
        # is the sensor's plus that of the push's own change within the period.
        H_enc = np.hstack([np.eye(2), np.zeros((2, 4))])
        H_acc = np.vstack([H_enc, [0.0, 0.0, 0.0, 0.0, 0.5 * r, 0.5 * r]])
        ones = np.ones(2)
        R_acc = params.accel_noise**2 + (0.5 * r) ** 2 * float(ones @ density @ ones) * dt / 3.0
        # A jump of the push: a change of push_jump_std per wheel within one period.
        Q_jump = chain_model(dt, design.push_jump_std**2 / dt * M0_inv @ M0_inv.T)[1]
        Q_jump = self.F @ Q_jump @ self.F.T + Q_jump  # within one of the last two periods
        # A slipping wheel: its speed changes by SLIP_SPEED_STD within the period, a white
        # acceleration of that size (its share of the angle and its correlation with it).
        s2 = SLIP_SPEED_STD**2
        Q_slip = np.zeros((6, 6))
        Q_slip[0:2, 0:2] = s2 * dt**2 / 3.0 * np.eye(2)
        Q_slip[0:2, 2:4] = Q_slip[2:4, 0:2] = s2 * dt / 2.0 * np.eye(2)
        Q_slip[2:4, 2:4] = s2 * np.eye(2)
        R_2, R_3 = R_enc * np.eye(2), np.diag([R_enc, R_enc, R_acc])
        encoders = _Measurement.of(self.F, self.Q, H_enc, R_2, Q_jump)
        self.models = {
            ENCODERS: encoders,
            ENCODERS_IMU: _Measurement.of(self.F, self.Q, H_acc, R_3, Q_jump),
            # Each slipping tick: the settled filter's prior with that speed noise added (a
            # steady state would let the push, then unobservable, grow without bound).
            SLIP: encoders._replace(gain=encoders.jump_gain_of(Q_slip)),
        }
        nominal = self.models[ENCODERS]
        self.H, self.R, self.gain = nominal.H, nominal.R, nominal.gain
        self.prior_covariance = nominal.prior_covariance
        self.innovation_covariance = nominal.innovation_covariance
        self.theta_prior = np.array([0.0, design.payload_x])
        self.theta_prior_covariance = np.diag([design.payload_mass_std, design.payload_x_std]) ** 2
        self._theta_walk = np.diag([design.payload_mass_rate, design.payload_x_rate]) ** 2 * dt
        self.yaw_residual_std = math.sqrt(
            (r / d) ** 2 * 4.0 * R_enc / dt**2 + params.gyro_noise**2 / 2.0
        )
        self.speed_residual_std = math.sqrt(
            (r / (2.0 * dt)) ** 2 * 12.0 * R_enc + params.accel_noise**2 * dt**2 / 2.0
        )
        self._gate = design.slip_gate
        # The mean speed a wheel reaches from rest in one period under a jump of the push.
        self._start_speed = (
            0.5 * dt * design.push_jump_std * float(np.abs(M0_inv).sum(axis=1).max())
        )
        self._nis_gate = {n: float(chi2.isf(design.outlier_probability, n)) for n in (2, 3)}
        # Ticks for the filter's slowest error mode to decay by e^-4 after an outlier or a
        # (re)start, during which its innovations still carry that transient.
        IKH = np.eye(self.F.shape[0]) - nominal.gain @ nominal.H
        rho = max(abs(np.linalg.eigvals(IKH @ self.F)))
        self._settle_ticks = math.ceil(4.0 / -math.log(rho))
        # Channels of the innovation: the encoders' mean and difference (and the accelerometer).
        mean_difference = np.array([[0.5, 0.5], [-0.5, 0.5]])
        self._channels = {2: mean_difference, 3: np.eye(3)}
        self._channels[3][:2, :2] = mean_difference
        self._hold_ticks = round(design.slip_hold / dt)
        self._slope_n = max(1, round(design.slope_time_constant / dt))
        self._bias_n = max(1, round(design.gyro_bias_time_constant / dt))
        # The check of a steady offset: its ticks, and the chi-square bound of the scatter of
        # that many yaw residuals about their mean (false alarm ``slip_false_alarm``).
        self._block_n = max(2, round(design.bias_check_time / dt))
        self._steady_bound = self.yaw_residual_std**2 * float(
            chi2.isf(design.slip_false_alarm, self._block_n - 1)
        )
        # Flagged slips found to be an error of the bias estimate (``_steady_offset``) since the
        # estimator was made: a reset does not clear the count.
        self.bias_corrections = 0
        self.reset()

    # ------------------------------------------------------------------------------ model

    def mass_matrix(self, m_p: float, x_p: float) -> tuple[float, float]:
        """(M_11, M_12) of the walker carrying m_p [kg] at x_p [m] (M_22 = M_11, M_21 = M_12)."""
        w = self.walker
        s = (w.m_body + m_p) * w.r * w.r / 4.0
        t = (w.J_body + m_p * x_p * x_p) * (w.r / w.d) ** 2
        return s + t + w.J_w, s - t

    def gravity_torques(self, m_p: float, x_p: float) -> tuple[float, float]:
        """tau^g [N m] of the current gravity estimate on the walker carrying m_p at x_p."""
        w = self.walker
        g_x, g_y = self._gravity_body
        f_x = (w.m_body + m_p) * g_x * w.r / 2.0
        f_y = (self._ma0 + m_p * x_p) * g_y * w.r / w.d
        return f_x - f_y, f_x + f_y

    def known_acceleration(
        self,
        s_l: float,
        s_r: float,
        theta: tuple[float, float],
        levels: tuple[float, float],
        held: tuple[float, float, float, float],
    ) -> tuple[float, float]:
        """M(theta)^-1 u [rad/s^2] at wheel speeds s (module docstring, stage 2).

        The brake and the centre-of-mass term are divided by the inertia of ``theta``; the
        rolling resistance and the gravity torques by that of ``held`` = (M_11, M_12, g_l, g_r),
        the current payload's inertia and its gravity torques [N m]. They are the same walker
        in the prediction; in the payload's sensitivity (``_prediction``) the held part does not
        move with theta: a person supplies the rolling resistance they feel, so its effect
        cannot be told from the push's, and gravity comes from the same accelerometer whose
        noise must not pass for information on the payload.
        """
        w = self.walker
        r, d = w.r, w.d
        m_p, x_p = theta
        m11, m12 = self.mass_matrix(m_p, x_p)
        v, omega = 0.5 * r * (s_l + s_r), r * (s_r - s_l) / d
        k = (self._ma0 + m_p * x_p) * omega * r
        res = self.speed_resolution
        u_l = self.brake.torque(levels[0], s_l, res) + k * (0.5 * omega + v / d)
        u_r = self.brake.torque(levels[1], s_r, res) + k * (0.5 * omega - v / d)
        det = m11 * m11 - m12 * m12
        h11, h12, g_l, g_r = held
        f_l, f_r = g_l - w.b_w * s_l, g_r - w.b_w * s_r
        h_det = h11 * h11 - h12 * h12
        return (
            (m11 * u_l - m12 * u_r) / det + (h11 * f_l - h12 * f_r) / h_det,
            (m11 * u_r - m12 * u_l) / det + (h11 * f_r - h12 * f_l) / h_det,
        )

    def predict(
        self,
        x: list[float],
        theta: tuple[float, float],
        levels: tuple[float, float],
        held: tuple[float, float, float, float],
    ) -> list[float]:
        """The state one period on: classical RK4 of q'' = psi + M^-1 u(q') with psi, the
        payload, the brake levels and ``held`` (``known_acceleration``) held over the period
        (the angles do not enter)."""
        h = self.dt
        acc = self.known_acceleration
        w_l, w_r, p_l, p_r = x[2], x[3], x[4], x[5]
        a1 = acc(w_l, w_r, theta, levels, held)
        v2 = (w_l + 0.5 * h * (p_l + a1[0]), w_r + 0.5 * h * (p_r + a1[1]))
        a2 = acc(*v2, theta, levels, held)
        v3 = (w_l + 0.5 * h * (p_l + a2[0]), w_r + 0.5 * h * (p_r + a2[1]))
        a3 = acc(*v3, theta, levels, held)
        v4 = (w_l + h * (p_l + a3[0]), w_r + h * (p_r + a3[1]))
        a4 = acc(*v4, theta, levels, held)
        k = h / 6.0
        return [
            x[0] + k * (w_l + 2.0 * v2[0] + 2.0 * v3[0] + v4[0]),
            x[1] + k * (w_r + 2.0 * v2[1] + 2.0 * v3[1] + v4[1]),
            w_l + k * (6.0 * p_l + a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
            w_r + k * (6.0 * p_r + a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
            p_l,
            p_r,
        ]

    def _prediction(self, levels: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The prior state, and its Jacobians in the speeds and pushes (6 x 6) and in theta
        (6 x 2, the rolling resistance and gravity held: ``known_acceleration``), by forward
        differences."""
        x, theta = self._x, (float(self.theta[0]), float(self.theta[1]))
        gravity = (*self.mass_matrix(*theta), *self.gravity_torques(*theta))
        base = self.predict(x, theta, levels, gravity)
        J = np.eye(6)
        for j in range(2, 6):
            step = _FD_STEP * max(1.0, abs(x[j]))
            shifted = list(x)
            shifted[j] += step
            moved = self.predict(shifted, theta, levels, gravity)
            J[:4, j] = [(moved[i] - base[i]) / step for i in range(4)]
        D = np.zeros((6, 2))
        for j, step in enumerate(_THETA_STEPS):
            shifted_theta = list(theta)
            shifted_theta[j] += step
            moved = self.predict(x, (shifted_theta[0], shifted_theta[1]), levels, gravity)
            D[:4, j] = [(moved[i] - base[i]) / step for i in range(4)]
        return np.array(base), J, D

    def torques(self) -> tuple[float, float]:
        """The person's torques M(theta) psi of the current estimate [N m]."""
        m11, m12 = self.mass_matrix(*self.theta.tolist())
        psi_l, psi_r = self._x[4], self._x[5]
        return m11 * psi_l + m12 * psi_r, m12 * psi_l + m11 * psi_r

    # ------------------------------------------------------------------------------ state

    def reset(self) -> None:
        self._origin: tuple[int, int] | None = None
        self._x = [0.0] * 6
        self.theta = self.theta_prior.copy()
        self.theta_covariance = self.theta_prior_covariance.copy()
        self._sensitivity = np.zeros((6, 2))  # d x_post / d theta, s of the module docstring
        self._imu_ready = False  # a previous posterior to difference the speeds with
        self._readings = 0  # encoder readings since the (re)start, up to 2
        self._settling = self._settle_ticks  # ticks before the payload is updated again
        self._since_jump = self._settle_ticks  # ticks since the push last jumped
        self._after_slip = 0  # ticks to go before the speeds are the model's again
        self.push_jump = False
        self._imu = _Imu()
        self._gravity_body = (0.0, 0.0)
        self._counts: tuple[int, int] | None = None
        self._v_enc = math.nan
        self._slip_ticks = 0
        self.innovation: tuple[float, ...] | None = None

    @property
    def state(self) -> tuple[float, ...]:
        """The filter's state (angles, speeds, push accelerations psi), module docstring."""
        return tuple(self._x)

    @property
    def gravity(self) -> tuple[float, float]:
        """The gravity estimate along and across the heading, (g_x, g_y) [m/s^2]."""
        return self._gravity_body

    @property
    def gyro_bias(self) -> float:
        """The gyro bias estimate [rad/s]."""
        return self._imu.bias

    # ------------------------------------------------------------------------------ stages

    def _slip_test(self, inp: EstimatorInput, counts: tuple[int, int]) -> bool:
        """Stage 1: this tick's kinematic residuals against their gates (module docstring)."""
        imu, dt, w = self._imu, self.dt, self.walker
        q = self.params.encoder_resolution
        e_w = e_v = math.nan
        failed = forward_failed = False
        if self._counts is not None:
            d_l = (counts[0] - self._counts[0]) * q
            d_r = (counts[1] - self._counts[1]) * q
            yaw_enc = w.r * (d_r - d_l) / (w.d * dt)
            v_enc = w.r * (d_l + d_r) / (2.0 * dt)
            if math.isfinite(inp.gyro_z) and math.isfinite(imu.gyro):
                e_w = 0.5 * (inp.gyro_z + imu.gyro) - imu.bias - yaw_enc
                failed = abs(e_w) > self._gate * self.yaw_residual_std
                if (
                    self._readings == 1
                    and imu.bias_n == 0
                    and max(abs(d_l), abs(d_r)) <= self._start_speed * dt
                ):
                    # The first period of a (re)start from rest (step's test): a walker at
                    # rest does not skid, so its residual is the bias, whatever its size (a
                    # turn-on bias may lie far beyond the gate).
                    failed = False
            if (
                math.isfinite(inp.accel_x)
                and math.isfinite(imu.accel_x)
                and math.isfinite(self._v_enc)
            ):
                g_x = self._gravity_body[0]
                e_v = (0.5 * (inp.accel_x + imu.accel_x) + g_x) * dt - (v_enc - self._v_enc)
                forward_failed = abs(e_v) > self._gate * self.speed_residual_std
                failed |= forward_failed
            self._v_enc = v_enc
            if not failed and self._slip_ticks == 0 and math.isfinite(e_w):
                # The bias: a growing window, then the slow mean of the slip-free residuals.
                imu.bias_n = min(imu.bias_n + 1, self._bias_n)
                imu.bias += e_w / imu.bias_n
        self._counts = counts
        imu.gyro, imu.accel_x = inp.gyro_z, inp.accel_x
        if not (failed or self._slip_ticks > 0):
            imu.block_n = 0
        elif math.isfinite(e_w) and self._steady_offset(e_w, forward_failed):
            failed, self._slip_ticks = False, 0
        if failed:
            self._slip_ticks = self._hold_ticks + 1
        elif self._slip_ticks > 0:
            self._slip_ticks -= 1
        return self._slip_ticks > 0

    def _steady_offset(self, e_w: float, forward_failed: bool) -> bool:
        """Stage 1's check of a flagged slip: whether the yaw residuals of its last
        ``bias_check_time`` are the bias estimate's error, not a skid (module docstring);
        if so, the bias is corrected by their mean. ``e_w``: this tick's yaw residual,
        ``forward_failed``: whether its forward residual failed the gate."""
        imu = self._imu
        if imu.block_n == 0:
            imu.block_sum = imu.block_squares = 0.0
            imu.block_forward = False
        imu.block_n += 1
        imu.block_sum += e_w
        imu.block_squares += e_w * e_w
        imu.block_forward |= forward_failed
        n = imu.block_n
        if n < self._block_n:
            return False
        imu.block_n = 0
        mean = imu.block_sum / n
        scatter = imu.block_squares - imu.block_sum * mean
        if imu.block_forward or scatter > self._steady_bound:
            return False  # a skid: the next block is checked afresh
        imu.bias += mean
        imu.bias_n = min(n, self._bias_n)  # the growing window, from the block's mean
        self.bias_corrections += 1
        return True

    def _filter(
        self, z: tuple[float, float], inp: EstimatorInput, levels: tuple[float, float], slip: bool
    ) -> None:
        """Stages 2 and 3: the filter's predict and update, then the payload's."""
        x_prior, J, D = self._prediction(levels)
        s_prior = J @ self._sensitivity + D
        previous = self._x
        accel = inp.accel_x + self._gravity_body[0]
        if slip:
            kind = SLIP
        elif math.isfinite(accel) and self._imu_ready:
            kind = ENCODERS_IMU
        else:
            kind = ENCODERS
        model = self.models[kind]
        nu = np.array(z) - x_prior[:2]
        phi = s_prior[:2, :]
        if kind == ENCODERS_IMU:
            # The period's mean forward acceleration, (r/2) (speed change) / dt, and its
            # sensitivity to theta.
            half = 0.5 * self.walker.r / self.dt
            predicted = half * (x_prior[2] + x_prior[3] - previous[2] - previous[3])
            nu = np.append(nu, accel - predicted)
            ds = s_prior[2:4, :] - self._sensitivity[2:4, :]
            phi = np.vstack([phi, half * (ds[0] + ds[1])])
        # The innovation's covariance with the payload's uncertainty: an innovation a plausible
        # payload explains is no outlier.
        S = phi @ self.theta_covariance @ phi.T + model.innovation_covariance
        nis = float(nu @ np.linalg.solve(S, nu))
        outlier = nis > self._nis_gate[len(nu)]
        # An outlier is a push that jumped: this tick takes the jump's gain, so that the push
        # estimate follows at once; at most once per settling time (the gain assumes a settled
        # filter: twice in a row it overshoots), and not right after slip (the speeds the
        # encoders alone set then meet the wheel model again: a mismatch of the speeds).
        self.push_jump = outlier and kind != SLIP and self._since_jump >= self._settle_ticks
        gain = model.jump_gain if self.push_jump else model.gain
        self._since_jump = 0 if self.push_jump or kind == SLIP else self._since_jump + 1
        x_post = x_prior + gain @ nu
        s_post = s_prior - gain @ phi  # d x_post / d theta: the update's share too
        if kind == SLIP or outlier:
            self._settling = self._settle_ticks
        elif self._settling > 0:
            self._settling -= 1
        else:
            x_post += s_post @ self._update_payload(nu, phi, model.innovation_covariance)
        self.theta_covariance = self.theta_covariance + self._theta_walk
        self._x = x_post.tolist()
        self._sensitivity = s_post
        self._imu_ready = True
        self.innovation = tuple(float(n) for n in nu)

    def _update_payload(self, nu: np.ndarray, phi: np.ndarray, S: np.ndarray) -> np.ndarray:
        """Stage 3's update from the innovation ``nu``, its sensitivity ``phi`` to theta and
        its covariance ``S`` (the filter's); returns the change of theta. The innovation is
        taken in channels, the mean and the difference of the encoders (and the accelerometer):
        the difference does not inform the mass (module docstring)."""
        T = self._channels[len(nu)]
        nu_c, phi_c = T @ nu, T @ phi
        phi_c[1, 0] = 0.0
        P = self.theta_covariance
        PhiT = P @ phi_c.T
        L = np.linalg.solve(phi_c @ PhiT + T @ S @ T.T, PhiT.T).T
        P = P - L @ phi_c @ P
        theta = self.theta + L @ nu_c
        theta[0] = min(max(theta[0], 0.0), MAX_PAYLOAD)
        theta[1] = min(max(theta[1], -MAX_REACH), MAX_REACH)
        change = theta - self.theta
        self.theta, self.theta_covariance = theta, 0.5 * (P + P.T)
        return change

    def _gravity(self, inp: EstimatorInput, slip: bool) -> None:
        """Stage 4: the gravity estimate from the specific force and the walker's motion."""
        imu, dt, w = self._imu, self.dt, self.walker
        x = self._x
        speed = 0.5 * w.r * (x[2] + x[3])
        yaw_rate = inp.gyro_z - imu.bias if math.isfinite(inp.gyro_z) else w.r * (x[3] - x[2]) / w.d
        omega_v = yaw_rate * speed
        heading_before = imu.heading
        if math.isfinite(imu.yaw_rate):
            imu.heading += 0.5 * (yaw_rate + imu.yaw_rate) * dt
        self._after_slip = self._settle_ticks if slip else max(0, self._after_slip - 1)
        if (
            self._after_slip == 0
            and math.isfinite(inp.accel_x)
            and math.isfinite(inp.accel_y)
            and math.isfinite(imu.speed)
        ):
            g_x = (speed - imu.speed) / dt - inp.accel_x
            g_y = 0.5 * (omega_v + imu.omega_v) - inp.accel_y
            mid = 0.5 * (heading_before + imu.heading)
            c, s = math.cos(mid), math.sin(mid)
            imu.gravity_n = min(imu.gravity_n + 1, self._slope_n)
            beta = 1.0 / imu.gravity_n
            imu.gravity[0] += beta * (c * g_x - s * g_y - imu.gravity[0])
            imu.gravity[1] += beta * (s * g_x + c * g_y - imu.gravity[1])
        c, s = math.cos(imu.heading), math.sin(imu.heading)
        g_floor_x, g_floor_y = imu.gravity
        self._gravity_body = (c * g_floor_x + s * g_floor_y, -s * g_floor_x + c * g_floor_y)
        imu.speed, imu.yaw_rate, imu.omega_v = speed, yaw_rate, omega_v

    # ------------------------------------------------------------------------------ tick

    def step(self, inp: EstimatorInput) -> Estimate:
        check_levels(inp)
        q = self.params.encoder_resolution
        counts = (inp.counts_left, inp.counts_right)
        if self._origin is None:
            self._origin = counts
        z = ((counts[0] - self._origin[0]) * q, (counts[1] - self._origin[1]) * q)
        if inp.hold:
            # The holding brake: an unknown torque holds the wheels (or, a friction brake
            # beyond its capacity, slows them): the push is unobservable and kept; the speeds
            # are the encoders' over the period (zero for a locked wheel).
            x = self._x
            x[2], x[3] = (z[0] - x[0]) / self.dt, (z[1] - x[1]) / self.dt
            x[0], x[1] = z
            self._sensitivity = np.zeros((6, 2))
            self._imu_ready = False
            self._settling = self._settle_ticks
            self.theta_covariance = self.theta_covariance + self._theta_walk
            self._counts, self._v_enc = counts, math.nan
            self._imu.speed = self._imu.gyro = self._imu.accel_x = math.nan
            self.innovation = None
            return self._estimate(x[2], x[3], False)
        slip = self._slip_test(inp, counts)
        if self._readings < 2:
            # A (re)start: the first reading gives the angles; if the second shows the wheels
            # faster than a jump of the push moves them from rest in one period, the walker
            # was moving: the speeds start at the period's mean, so that the filter does not
            # take the walker's motion for a push.
            x = self._x
            self._readings += 1
            if self._readings == 1:
                x[0], x[1] = z
                self._gravity(inp, True)
                return self._estimate(0.0, 0.0, slip)
            speeds = ((z[0] - x[0]) / self.dt, (z[1] - x[1]) / self.dt)
            if max(abs(speeds[0]), abs(speeds[1])) > self._start_speed:
                x[2], x[3] = speeds
        self._filter(z, inp, (inp.level_left, inp.level_right), slip)
        self._gravity(inp, slip)
        return self._estimate(self._x[2], self._x[3], slip)

    def _estimate(self, speed_l: float, speed_r: float, slip: bool) -> Estimate:
        m_p, x_p = self.theta.tolist()
        g_l, g_r = self.gravity_torques(m_p, x_p)
        tau_l, tau_r = self.torques()
        slope = math.asin(min(1.0, math.hypot(*self._imu.gravity) / GRAVITY))
        return Estimate(speed_l, speed_r, tau_l, tau_r, g_l, g_r, slip, m_p, x_p, slope)
