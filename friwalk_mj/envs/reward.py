"""The environment's reward: the comfort function V and the comfort costs of braking.

Per step k (one control period dt), from the tick's record (the plant's truth at the tick's
start and the brake levels the on-board computer commanded after its safety monitor):

    comfort_k = -w_comfort (V_k / T_d) dt,          V_k = (p_k^2 + l_k^2 + theta~_k^2) / 2
    brake_k   = -w_brake ((lambda_l^2 + lambda_r^2) / 2) dt
    change_k  = -w_change (|lambda_l - lambda_l,prev| + |lambda_r - lambda_r,prev|) / 2
    exit_k    = -w_comfort (V_edge / T_d) t_left     on the step that leaves the tunnel or fails,
                V_edge = tunnel^2 / 2, t_left the time left to the scenario's duration
    reward_k  = comfort_k + brake_k + change_k + exit_k

V / T_d is the paper's ROCB measure of discomfort (1 on the comfort tunnel's edge at
theta~ = 0); the brake terms are the comfort costs the walker literature weighs against
tracking: how hard the brakes work (squared level, the dissipated power's shape for a viscous
brake) and how much they change (the jerk a person feels in the handles). Leaving the tunnel
costs what staying on its edge until the duration would, so that no policy gains by ending an
episode early. p_k is 0 along the path; beyond one of its ends it is how far beyond, so that V
and the tunnel measure the distance to the end point there, as the metrics do.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from friwalk_mj.controllers.validation import in_range

MAX_WEIGHT = 1e3


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward's terms (module docstring), each in [0, 1000].

    Attributes:
        comfort: of V / T_d per second [1/s].
        brake: of the mean squared brake level per second [1/s].
        change: of the mean absolute level change per step.
    """

    comfort: float = 1.0
    brake: float = 0.1
    change: float = 0.1

    def __post_init__(self) -> None:
        for name in ("comfort", "brake", "change"):
            in_range("reward", name, getattr(self, name), 0.0, MAX_WEIGHT)


class RewardTerms(NamedTuple):
    """One step's reward terms (module docstring); ``total`` is their sum."""

    comfort: float
    brake: float
    change: float
    exit: float

    @property
    def total(self) -> float:
        return self.comfort + self.brake + self.change + self.exit


def reward_terms(
    weights: RewardWeights,
    *,
    V: float,
    T_d: float,
    dt: float,
    levels: tuple[float, float],
    previous: tuple[float, float],
    exit_time: float,
    tunnel: float,
) -> RewardTerms:
    """The terms of one step: V [m^2 ~ rad^2] at the tick, levels and the previous tick's,
    ``exit_time`` [s]: the time left when the step leaves the tunnel or fails, else 0."""
    left, right = levels
    return RewardTerms(
        comfort=-weights.comfort * V / T_d * dt,
        brake=-weights.brake * 0.5 * (left * left + right * right) * dt,
        change=-weights.change * 0.5 * (abs(left - previous[0]) + abs(right - previous[1])),
        exit=-weights.comfort * 0.5 * tunnel * tunnel / T_d * exit_time,
    )
