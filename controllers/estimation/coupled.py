"""The coupled estimator: one Kalman filter over both wheels with the full model M q'' = Q."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np

from friwalk_mj.controllers.brakes import BrakeModel, torques_batch
from friwalk_mj.controllers.estimation.base import (
    Estimate,
    EstimatorBase,
    EstimatorInput,
    EstimatorParams,
    check_levels,
)
from friwalk_mj.controllers.estimation.kalman import coupled_model, fused_update
from friwalk_mj.controllers.walker import WalkerParams


class CoupledEstimator(EstimatorBase):
    """One Kalman filter over both wheels with the full M q'' = Q model (docs/method.md, 2.2).

    State (alpha_l, alpha_r, alpha_l', alpha_r', tau^h_l, tau^h_r): angles, speeds and the
    person's torques as random walks. Measurements: the two encoder angles (R_enc each). The brake
    torque is a known input: the brake model's torque at the held level and, for a centre of mass
    a ahead of the axle, the velocity-product term m_body a omega r (omega/2 +- v/d), both held
    over the period and evaluated at the estimated mid-period speeds alpha' + alpha'' dt / 2
    (midpoint rule, second order in the per-period change; a viscous brake's per-period damping
    b_max dt / M is ~0.02 for the paper's walker). The rolling resistance b_w and the rest of the
    model are discretised exactly (matrix exponential); the gain is computed for the rolling
    resistance alone (the extra damping of the brake only makes the error dynamics faster).

    Limits: the person's torque must change no faster than the random-walk bound (a step is
    tracked within the filter's settling time, ~0.1 s); the model assumes no wheel slip and known
    b_w, the brake, M and a (any error there, and caster friction, is attributed to the person);
    while the holding brake is on the torque is unobservable.
    """

    kind = "coupled"
    batch_from: ClassVar[int | None] = 64
    """Inside the loop (``bench_batch``'s ``batch.estimator_stage_us``) a ``step_batch`` call
    cost 17.9, 8.2 and 6.9 us per walker at N = 8, 32 and 128 against 8.5, 7.1 and 7.7 us for
    the scalar steps: a fixed ~55 us per call (some 40 array operations) and ~6.5 us per
    walker, paying from about 60 walkers. Most of the per-walker part is gathering the states
    and inputs into arrays and handing them back: the arithmetic alone on arrays already
    gathered cost 2.5 and 1.2 us per walker at N = 32 and 128 (``batch.estimator_arithmetic_us``)."""

    def __init__(
        self,
        walker: WalkerParams,
        dt: float,
        params: EstimatorParams,
        brake: BrakeModel,
    ) -> None:
        super().__init__(walker, dt, params, brake)
        self._M_inv = np.linalg.inv(walker.wheel_mass_matrix)
        self._M_inv_list = self._M_inv.tolist()
        self._mar = walker.m_body * walker.a * walker.r
        (m00, m01), (m10, m11) = self._M_inv_list
        self._constants = (walker.r, walker.d, self._mar, walker.b_w, m00, m01, m10, m11)
        F, G, Q = coupled_model(walker, dt, params.torque_rate_density)
        H = np.zeros((2, 6))
        H[0, 0] = H[1, 1] = 1.0
        R = params.encoder_variance * np.eye(2)
        self.F, self.G, self.Q, self.H, self.R = F, G, Q, H, R
        self._W, K, P, S = fused_update(F, G, Q, H, R)
        self.gain, self.prior_covariance, self.innovation_covariance = K, P, S
        self.posterior_covariance = P - K @ S @ K.T
        self.reset()

    def reset(self) -> None:
        self._origin: tuple[int, int] | None = None
        self._x = [0.0] * 6
        self.innovation: tuple[float, ...] | None = None

    def _rates(
        self, s_l: float, s_r: float, tau_l: float, tau_r: float, lv_l: float, lv_r: float
    ) -> tuple[float, float, float, float]:
        """(alpha_l'', alpha_r'') and the input torques (brake + centre-of-mass term) at speeds s."""
        res = self.speed_resolution
        brake = self.brake

        def torque(level: float, speed: float) -> float:
            return brake.torque(level, speed, res)

        return _rates(self._constants, torque, s_l, s_r, tau_l, tau_r, lv_l, lv_r)

    def step(self, inp: EstimatorInput) -> Estimate:
        check_levels(inp)
        q = self.params.encoder_resolution
        if self._origin is None:
            self._origin = (inp.counts_left, inp.counts_right)
        z_l = (inp.counts_left - self._origin[0]) * q
        z_r = (inp.counts_right - self._origin[1]) * q
        x = self._x
        if inp.hold:  # locked wheels: at rest, torques unobservable (keep the last estimates)
            x[0], x[1], x[2], x[3] = z_l, z_r, 0.0, 0.0
            self.innovation = None
            return Estimate(0.0, 0.0, x[4], x[5])
        lv_l, lv_r = inp.level_left, inp.level_right
        # Input torques over the period at the estimated mid-period speeds (midpoint rule).
        h = 0.5 * self.dt
        a_l, a_r, _, _ = self._rates(x[2], x[3], x[4], x[5], lv_l, lv_r)
        _, _, u_l, u_r = self._rates(x[2] + h * a_l, x[3] + h * a_r, x[4], x[5], lv_l, lv_r)
        y = (self._W @ np.array([*x, u_l, u_r, z_l, z_r])).tolist()
        self._x = x = y[:6]
        self.innovation = tuple(y[6:])
        return Estimate(x[2], x[3], x[4], x[5])

    @classmethod
    def step_batch(
        cls, estimators: Sequence[CoupledEstimator], inputs: Sequence[EstimatorInput]
    ) -> list[Estimate]:
        """:meth:`step` of N estimators at once, each on its own input: the same estimates and
        states, to the bit. The input torques of every moving walker in (N,) arrays (the brake
        models by class, ``torques_batch``), the filter steps as one stacked product of each
        walker's own ``W`` (the product of one walker's matrix and vector, as in :meth:`step`);
        walkers on the holding brake take :meth:`step` (which cannot fail once the inputs are
        checked). Every input is checked, and every moving walker's step computed, before any
        state changes."""
        for inp in inputs:
            check_levels(inp)
        out: list[Estimate | None] = [None] * len(estimators)
        moving = [k for k, inp in enumerate(inputs) if not inp.hold]
        if moving:
            group = [estimators[k] for k in moving]
            taken = [inputs[k] for k in moving]
            origins, ys = cls._moving(group, taken)
            for k, e, origin, y in zip(moving, group, origins, ys, strict=True):
                e._origin, e._x, e.innovation = origin, y[:6], tuple(y[6:])
                out[k] = Estimate(y[2], y[3], y[4], y[5])
        for k, inp in enumerate(inputs):
            if inp.hold:
                out[k] = estimators[k].step(inp)
        return out  # type: ignore[return-value]

    @staticmethod
    def _moving(
        group: Sequence[CoupledEstimator], taken: Sequence[EstimatorInput]
    ) -> tuple[list[tuple[int, int]], list[list[float]]]:
        """The moving walkers' origins (the first reading's counts) and their new states and
        innovations (rows of 8), nothing written."""
        origins = [
            e._origin if e._origin is not None else (inp.counts_left, inp.counts_right)
            for e, inp in zip(group, taken, strict=True)
        ]
        # The counts' differences in integers, as step takes them (exact below 2^53).
        rows = [
            (
                inp.counts_left - origin[0],
                inp.counts_right - origin[1],
                inp.level_left,
                inp.level_right,
                e.params.encoder_resolution,
                0.5 * e.dt,
                e.speed_resolution,
                *e._constants,
                *e._x,
            )
            for e, inp, origin in zip(group, taken, origins, strict=True)
        ]
        n_l, n_r, lv_l, lv_r, q, h, res, *rest = np.array(rows, dtype=float).T
        constants, x = rest[:8], rest[8:]
        brakes = [e.brake for e in group]

        def torque(level: np.ndarray, speed: np.ndarray) -> np.ndarray:
            return torques_batch(brakes, level, speed, res)

        W = np.stack([e._W for e in group])
        y = filter_batch(constants, W, torque, x, (n_l * q, n_r * q), (lv_l, lv_r), h)
        return origins, y.tolist()


def filter_batch(
    constants: Sequence[np.ndarray],
    W: np.ndarray,
    torque: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: Sequence[np.ndarray],
    z: tuple[np.ndarray, np.ndarray],
    levels: tuple[np.ndarray, np.ndarray],
    h: np.ndarray,
) -> np.ndarray:
    """The arithmetic of N moving walkers' filter steps on arrays: (N, 8), each row the
    walker's new state (6) then its innovation (2). ``constants``: as :func:`_rates`, (N,)
    each; ``W``: (N, 8, 10), each walker's fused update; ``x``: the six state components,
    (N,) each; ``z``: the encoder angles [rad]; ``levels``: the held brake levels; ``h``: half
    the period [s]. What :meth:`CoupledEstimator.step_batch` computes between gathering the
    walkers' states and handing them back."""
    lv_l, lv_r = levels
    a_l, a_r, _, _ = _rates(constants, torque, x[2], x[3], x[4], x[5], lv_l, lv_r)
    _, _, u_l, u_r = _rates(
        constants, torque, x[2] + h * a_l, x[3] + h * a_r, x[4], x[5], lv_l, lv_r
    )
    vectors = np.stack([*x, u_l, u_r, *z], axis=1)[:, :, None]
    return np.matmul(W, vectors)[:, :, 0]


def _rates(
    constants: Sequence[Any],
    torque: Callable[[Any, Any], Any],
    s_l: Any,
    s_r: Any,
    tau_l: Any,
    tau_r: Any,
    lv_l: Any,
    lv_r: Any,
) -> tuple[Any, Any, Any, Any]:
    """(alpha_l'', alpha_r'', u_l, u_r) at wheel speeds s [rad/s] and person's torques tau
    [N m] with the brakes at levels lv: the input torques u = brake torque + m_body a r omega
    (omega/2 +- v/d) [N m] and M^-1 (tau + u - b_w s). Floats for one walker or (N,) arrays
    for N (``constants``: r, d, m_body a r, b_w and M^-1 row by row, each a float or an
    array; ``torque(level, speed)``: the brake's torque), the same operations in both."""
    r, d, mar, b_w, m00, m01, m10, m11 = constants
    v, omega = 0.5 * r * (s_l + s_r), r * (s_r - s_l) / d
    c = mar * omega
    u_l = torque(lv_l, s_l) + c * (0.5 * omega + v / d)
    u_r = torque(lv_r, s_r) + c * (0.5 * omega - v / d)
    f_l = tau_l + u_l - b_w * s_l
    f_r = tau_r + u_r - b_w * s_r
    return m00 * f_l + m01 * f_r, m10 * f_l + m11 * f_r, u_l, u_r
