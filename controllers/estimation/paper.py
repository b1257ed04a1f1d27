"""The paper's estimator: per-wheel constant-acceleration Kalman filters, half-car torque."""

from __future__ import annotations

import numpy as np

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.estimation.base import (
    Estimate,
    EstimatorBase,
    EstimatorInput,
    EstimatorParams,
    check_levels,
)
from friwalk_mj.controllers.estimation.kalman import chain_model, steady_state_gain
from friwalk_mj.controllers.walker import WalkerParams


class PaperEstimator(EstimatorBase):
    """Per-wheel constant-acceleration Kalman filters on encoder counts, half-car torque (J_eq).

    State per wheel (alpha, alpha', alpha''); transition F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]];
    white jerk of density sigma_tau / J_eq (discrete Q = q [[dt^5/20, dt^4/8, dt^3/6],
    [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]); measurement the angle, variance R_enc.
    Output tau^h = J_eq alpha'' - tau^b(level, alpha') + b_w alpha' (eq. 8 inverted, the brake
    model's torque at the held level).

    Limits: the half-car inertia ignores the coupling M_12 between the wheels (wrong unless
    J_body = m_body d^2 / 4); the brake and rolling resistance are not in the model, so a change of
    brake level is seen as jerk and leaves a transient in tau^h; alpha'' from counts is the
    noisiest quantity, hence tau^h is noisy or lagged (sigma_tau sets the compromise).
    """

    kind = "paper"

    def __init__(
        self,
        walker: WalkerParams,
        dt: float,
        params: EstimatorParams,
        brake: BrakeModel,
    ) -> None:
        super().__init__(walker, dt, params, brake)
        self.J_eq = walker.J_eq
        q_jerk = (params.torque_rate_density / self.J_eq) ** 2
        F, Q = chain_model(dt, np.array([[q_jerk]]))
        H = np.array([[1.0, 0.0, 0.0]])
        R = np.array([[params.encoder_variance]])
        K, P_prior, S = steady_state_gain(F, H, Q, R)
        self.F, self.Q, self.H, self.R = F, Q, H, R
        self.gain = K[:, 0].copy()
        self.prior_covariance = P_prior
        self.posterior_covariance = P_prior - np.outer(self.gain, self.gain) * S[0, 0]
        self.innovation_covariance = S
        self._k = tuple(float(k) for k in self.gain)
        self.reset()

    def reset(self) -> None:
        self._origin: tuple[int, int] | None = None
        self._x = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        self._tau_h = [0.0, 0.0]
        self.innovation: tuple[float, float] | None = None

    def step(self, inp: EstimatorInput) -> Estimate:
        check_levels(inp)
        q, dt = self.params.encoder_resolution, self.dt
        if self._origin is None:
            self._origin = (inp.counts_left, inp.counts_right)
        k0, k1, k2 = self._k
        w = self.walker
        out = []
        nus = []
        for i, (counts, origin, level) in enumerate(
            (
                (inp.counts_left, self._origin[0], inp.level_left),
                (inp.counts_right, self._origin[1], inp.level_right),
            )
        ):
            z = (counts - origin) * q
            x0, x1, x2 = self._x[i]
            if inp.hold:  # locked wheel: at rest, torque unobservable (keep the last estimate)
                x0 += k0 * (z - x0)
                self._x[i] = [x0, 0.0, 0.0]
                out.append((0.0, self._tau_h[i]))
                continue
            p0 = x0 + dt * x1 + 0.5 * dt * dt * x2
            p1 = x1 + dt * x2
            nu = z - p0
            x0, x1, x2 = p0 + k0 * nu, p1 + k1 * nu, x2 + k2 * nu
            self._x[i] = [x0, x1, x2]
            tau_h = (
                self.J_eq * x2 - self.brake.torque(level, x1, self.speed_resolution) + w.b_w * x1
            )
            self._tau_h[i] = tau_h
            out.append((x1, tau_h))
            nus.append(nu)
        self.innovation = (nus[0], nus[1]) if nus else None
        return Estimate(out[0][0], out[1][0], out[0][1], out[1][1])
