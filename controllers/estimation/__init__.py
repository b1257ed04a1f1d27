"""Human thrust estimation without force sensors (docs/method.md, section 7).

The guidance needs the wheel speeds alpha' and the person's wheel torques tau^h. A walker without
force sensors infers them from its rear-wheel encoders and the brake command it applied itself.
The estimators share one interface (:class:`Estimator`) and are made by kind
(:func:`make_estimator`, the scenario's ``estimator``):

- ``paper`` (:mod:`.paper`): the paper's approach done with a proper filter, per wheel;
- ``coupled`` (:mod:`.coupled`): one filter over both wheels with the exact wheel-coordinate
  model and the brake torque as a known input;
- ``oracle`` (:mod:`.oracle`): the plant's true values passed through, for comparison;
- ``adaptive`` (:mod:`.adaptive`): a Kalman filter of the push with the payload (mass and
  position) identified by recursive least squares, with the slope from the accelerometer as a known gravity input and a
  slip test of the encoders against the gyroscope and the accelerometer.

Timing convention (what :class:`EstimatorInput` carries at control tick k, time t_k): the
encoder counts taken at t_k and the brake command (levels, hold) that was *held over the period
that just ended* [t_{k-1}, t_k], i.e. the previous tick's command. The estimate is of the state at
t_k; tau^h is the person's torque over the last period. The torque the person starts applying at
t_k is not yet visible in any measurement: every sensor-based estimate lags the current push by
at least one period.

Noise covariances (derived from the sensor figures, never tuned per scenario):

- Encoder reading y = counts * q with quantisation step q and uniform noise +-n added before
  rounding (``friwalk_mj.sensors``): error = dither + rounding error, averaged over wheel positions
  zero-mean with variance R_enc = q^2/12 + n^2/3 [rad^2] (rounding error uniform on +-q/2:
  q^2/12; uniform on +-n: (2n)^2/12 = n^2/3; uncorrelated when averaged over positions).
  Paper figures q = n = 0.01 deg: R_enc = 5 q^2/12, standard deviation 1.13e-4 rad.
- Process noise: the person's torque on each wheel is modelled, over the filter's memory, as a
  random walk with white-noise density sigma_tau [N m / s^(1/2)]. It is the bound on how fast a
  person's push can change: a push with standard deviation s and bandwidth f_h, modelled as a
  first-order Gauss-Markov process with rate lambda = 2 pi f_h, has increments
  E[(tau(t+h) - tau(t))^2] = 2 s^2 (1 - exp(-lambda h)) <= 2 lambda s^2 h, i.e. never faster than a
  random walk of density sigma_tau = s sqrt(2 lambda) = s sqrt(4 pi f_h). Defaults s = 0.2 N m
  (2 N per handle at r = 0.1 m: the size of the scripted people's torque variations, 0.1 to
  0.3 N m, and of gait-induced handle-force oscillations) and f_h = 1 Hz (the step frequency of
  walking) give sigma_tau = 0.71 N m/s^(1/2); a 0.1 N m, 0.5 Hz sinusoid changes ~7 times more
  slowly than this bound over the filter's ~0.1 s memory. A larger sigma_tau follows faster
  pushes with more noise.

Both filters are linear and time-invariant as implemented (the brake enters ``coupled`` as a known
input, not through the transition), so the Kalman gain is the steady-state gain, computed once
from the discrete algebraic Riccati equation (:mod:`.kalman`); a per-tick covariance update would
converge to the same gain within a few hundred ticks. Per tick a filter is then one fused
predict/update. The filters start at rest (speeds and torques zero, angles from the first
reading) with the steady-state covariance.

Holding brake (``hold``): the wheels are locked by an unknown torque, so tau^h is unobservable.
While held the estimators report zero speeds and keep the last torque estimate; the angle states
follow the encoders. After the release the filters start again from rest.
"""

from __future__ import annotations

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.estimation.adaptive import AdaptiveEstimator, AdaptiveParams
from friwalk_mj.controllers.estimation.base import (
    Estimate,
    Estimator,
    EstimatorBase,
    EstimatorInput,
    EstimatorParams,
    TruthSample,
    encoder_speed_resolution,
)
from friwalk_mj.controllers.estimation.coupled import CoupledEstimator
from friwalk_mj.controllers.estimation.oracle import OracleEstimator
from friwalk_mj.controllers.estimation.paper import PaperEstimator
from friwalk_mj.controllers.validation import one_of
from friwalk_mj.controllers.walker import WalkerParams

__all__ = [
    "ESTIMATORS",
    "ESTIMATOR_KINDS",
    "AdaptiveEstimator",
    "AdaptiveParams",
    "CoupledEstimator",
    "Estimate",
    "Estimator",
    "EstimatorInput",
    "EstimatorParams",
    "OracleEstimator",
    "PaperEstimator",
    "TruthSample",
    "encoder_speed_resolution",
    "make_estimator",
]

ESTIMATORS: dict[str, type[EstimatorBase]] = {
    cls.kind: cls for cls in (CoupledEstimator, PaperEstimator, OracleEstimator, AdaptiveEstimator)
}
"""The estimators by ``kind`` (the scenario's ``estimator``); ``coupled`` is the default."""
ESTIMATOR_KINDS: tuple[str, ...] = tuple(ESTIMATORS)


def make_estimator(
    kind: str, walker: WalkerParams, dt: float, params: EstimatorParams, brake: BrakeModel
) -> Estimator:
    """An estimator of ``kind`` for control period ``dt`` [s] with the sensor figures ``params``.

    ``brake`` is the walker's brake model, whose torque for the commanded level enters the
    models as a known input.
    """
    one_of("", "estimator", kind, ESTIMATOR_KINDS)
    return ESTIMATORS[kind](walker, dt, params, brake)
