"""Run metrics, computed once from the recorded time series.

Tracking errors here are measured against the closest point of the path (not the guidance's
virtual target), so guided and unguided runs are judged the same way:
V = (l^2 + theta~^2)/2 with l, theta~ the Frenet errors at the projection of the walker.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# A brake counts as active above 1 % of its full level: below that the torque (at most
# 0.01 * b_max * wheel speed, ~6 mN m at walking speed) is far under what a hand can feel.
BRAKE_ACTIVE_LEVEL = 0.01


def compute_metrics(
    series: dict[str, np.ndarray],
    dt: float,
    T_d: float,
    completion_time: float | None,
    wall_time: float,
) -> dict[str, Any]:
    """Metrics of one run.

    Args:
        series: per-tick arrays (see ``friwalk_mj.loop.SERIES_KEYS``).
        dt: control period [s].
        T_d: the comfort threshold the V metrics refer to.
        completion_time: when the path was completed [s], or None.
        wall_time: wall-clock duration of the simulation [s].

    Definitions: ``brake_energy_J`` = integral of -(tau_b_l a_l' + tau_b_r a_r') dt (>= 0, heat
    in the brakes); ``human_work_J`` = integral of (tau_h_l a_l' + tau_h_r a_r') dt;
    ``brake_active_fraction`` = share of ticks with either level > 1 % or the holding brake on;
    ``brake_interventions`` = number of inactive-to-active transitions; ``transient_end_s`` =
    first time V <= T_d; ``fraction_V_below_Td`` = share of ticks after it with V <= T_d.
    """
    t = series["t"]
    n = len(t)
    sim_time = float(n * dt)
    w_l, w_r = series["wheel_speed_left"], series["wheel_speed_right"]
    brake_power = -(series["tau_b_left"] * w_l + series["tau_b_right"] * w_r)
    human_power = series["tau_h_left"] * w_l + series["tau_h_right"] * w_r
    active = (
        (series["level_left"] > BRAKE_ACTIVE_LEVEL)
        | (series["level_right"] > BRAKE_ACTIVE_LEVEL)
        | (series["hold"] > 0.5)
    )
    rising = int(np.count_nonzero(active[1:] & ~active[:-1]) + (1 if n and active[0] else 0))
    abs_l = np.abs(series["l"])
    V = series["V"]
    below = np.flatnonzero(V <= T_d)
    if below.size:
        k0 = int(below[0])
        transient_end = float(t[k0])
        after = V[k0:]
        max_V_after = float(after.max())
        fraction_below = float(np.mean(after <= T_d))
    else:
        transient_end = max_V_after = fraction_below = None
    return {
        "completed": completion_time is not None,
        "completion_time_s": completion_time,
        "max_abs_lateral_error_m": float(abs_l.max()) if n else 0.0,
        "mean_abs_lateral_error_m": float(abs_l.mean()) if n else 0.0,
        "transient_end_s": transient_end,
        "max_V_after_transient": max_V_after,
        "fraction_V_below_Td": fraction_below,
        "brake_energy_J": float(brake_power.sum() * dt),
        "brake_active_fraction": float(active.mean()) if n else 0.0,
        "brake_interventions": rising,
        "infeasible_fraction": float(np.mean(series["infeasible"] > 0.5)) if n else 0.0,
        "human_work_J": float(human_power.sum() * dt),
        "max_lateral_slip_m_s": float(np.abs(series["lateral_slip"]).max()) if n else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "realtime_factor": sim_time / wall_time if wall_time > 0 else None,
    }
