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
# Yaw jerk is differentiated over 0.1 s: what a hand feels (human tactile bandwidth for
# whole-arm loads is a few hertz), not the 100 Hz ripple of a 10 ms zero-order hold.
JERK_WINDOW = 0.1
# Braking episodes closer than this are one intervention to the person: the hands do not
# separate brake pulses a quarter of a second apart (and estimator noise makes such pulses).
INTERVENTION_GAP = 0.25


def count_episodes(mask: np.ndarray, min_gap_ticks: int) -> int:
    """Runs of True in ``mask``, runs separated by fewer than ``min_gap_ticks`` False merged."""
    if not mask.any():
        return 0
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[::2], edges[1::2]
    gaps = starts[1:] - ends[:-1]
    return 1 + int(np.count_nonzero(gaps >= min_gap_ticks))


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a boolean array."""
    if not mask.any():
        return 0
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return int((edges[1::2] - edges[::2]).max())


def yaw_jerk(omega: np.ndarray, dt: float, window: float = JERK_WINDOW) -> np.ndarray:
    """omega'' [rad/s^3]: second difference of omega with a step of ``window`` (whole ticks)."""
    step = max(1, round(window / dt))
    if len(omega) < 2 * step + 1:
        return np.zeros(0)
    h = step * dt
    return (omega[2 * step :] - 2.0 * omega[step:-step] + omega[: -2 * step]) / (h * h)


def _rmse(series: dict[str, np.ndarray], name: str) -> float:
    errors = [series[f"est_{name}_{side}"] - series[f"{name}_{side}"] for side in ("left", "right")]
    both = np.concatenate(errors)
    return float(np.sqrt(np.mean(both**2))) if both.size else 0.0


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
    ``brake_interventions`` = number of braking episodes, episodes less than
    ``INTERVENTION_GAP`` apart counted as one (a person does not feel them apart); ``transient_end_s`` =
    first time V <= T_d; ``fraction_V_below_Td`` = share of ticks after it with V <= T_d;
    ``mean_abs_lateral_error_after_transient_m`` = mean |l| from then on.

    Comfort: ``peak_yaw_jerk_rad_s3`` and ``rms_yaw_jerk_rad_s3`` = the largest and RMS yaw jerk
    d^3 psi/dt^3 = omega'' [rad/s^3], from second differences of the yaw rate over
    ``JERK_WINDOW`` (the hands feel it as a sideways jerk |x_h| omega'' at the handles);
    ``longest_braking_s`` = the longest run of consecutive ticks with a brake active [s];
    ``brake_level_variation_per_s`` = total variation of both brake levels per second, sum of
    |level_k - level_(k-1)| over ticks and wheels divided by the run time [1/s]: how much the
    brakes buzz (a smooth full apply-and-release is 2 per intervention).

    Estimation: ``wheel_speed_rmse_rad_s`` and ``human_torque_rmse_Nm`` = RMS over both wheels and
    all ticks of estimate minus plant truth at the same tick (what the guidance used against
    what was true; the sensor-based estimators lag the push by a period by construction).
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
    episodes = count_episodes(active, max(1, round(INTERVENTION_GAP / dt)))
    abs_l = np.abs(series["l"])
    jerk = yaw_jerk(series["omega"], dt)
    V = series["V"]
    below = np.flatnonzero(V <= T_d)
    if below.size:
        k0 = int(below[0])
        transient_end = float(t[k0])
        after = V[k0:]
        max_V_after = float(after.max())
        fraction_below = float(np.mean(after <= T_d))
        mean_l_after = float(abs_l[k0:].mean())
    else:
        transient_end = max_V_after = fraction_below = mean_l_after = None
    return {
        "completed": completion_time is not None,
        "completion_time_s": completion_time,
        "max_abs_lateral_error_m": float(abs_l.max()) if n else 0.0,
        "mean_abs_lateral_error_m": float(abs_l.mean()) if n else 0.0,
        "mean_abs_lateral_error_after_transient_m": mean_l_after,
        "transient_end_s": transient_end,
        "max_V_after_transient": max_V_after,
        "fraction_V_below_Td": fraction_below,
        "brake_energy_J": float(brake_power.sum() * dt),
        "brake_active_fraction": float(active.mean()) if n else 0.0,
        "brake_interventions": episodes,
        "infeasible_fraction": float(np.mean(series["infeasible"] > 0.5)) if n else 0.0,
        "human_work_J": float(human_power.sum() * dt),
        "longest_braking_s": longest_run(active) * dt,
        "brake_level_variation_per_s": float(
            (
                np.abs(np.diff(series["level_left"])).sum()
                + np.abs(np.diff(series["level_right"])).sum()
            )
            / sim_time
        )
        if n > 1
        else 0.0,
        "peak_yaw_jerk_rad_s3": float(np.abs(jerk).max()) if jerk.size else 0.0,
        "rms_yaw_jerk_rad_s3": float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0,
        "wheel_speed_rmse_rad_s": _rmse(series, "wheel_speed"),
        "human_torque_rmse_Nm": _rmse(series, "tau_h"),
        "max_lateral_slip_m_s": float(np.abs(series["lateral_slip"]).max()) if n else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "realtime_factor": sim_time / wall_time if wall_time > 0 else None,
    }


FAULT_GROUPS = ("encoder", "localisation", "brake", "push")


def fault_report(series: dict[str, np.ndarray], injected: dict[str, str]) -> dict[str, Any]:
    """Per fault group: what was injected, when it was first detected, false alarms.

    ``detected_s``: first detection at or after the injection started (None: never);
    ``false_alarm_ticks``: detections before the injection started, or anywhere when nothing was
    injected in that group; plus ``degraded_fraction``: share of ticks with the guidance released.
    """
    t = series["t"]
    report: dict[str, Any] = {}
    for group in FAULT_GROUPS:
        active = series[f"fault_{group}"] > 0.5
        detected = series[f"detected_{group}"] > 0.5
        starts = np.flatnonzero(active)
        if starts.size:
            k0 = int(starts[0])
            hits = np.flatnonzero(detected[k0:])
            report[group] = {
                "injected": injected.get(group, "none"),
                "injected_from_s": float(t[k0]),
                "detected_s": float(t[k0 + hits[0]]) if hits.size else None,
                "false_alarm_ticks": int(np.count_nonzero(detected[:k0])),
            }
        else:
            report[group] = {
                "injected": injected.get(group, "none"),
                "injected_from_s": None,
                "detected_s": None,
                "false_alarm_ticks": int(np.count_nonzero(detected)),
            }
    report["degraded_fraction"] = float(np.mean(series["degraded"] > 0.5)) if len(t) else 0.0
    return report
