"""Run metrics, accumulated block by block from the per-tick series (``friwalk_mj.records``).

Every metric is computed in one pass over the ticks in order, so a run of any length needs only
a bounded amount of memory for them, and the same code serves a whole series at once
(:func:`compute_metrics`). Tracking errors are measured against the closest point of the path
(not the guidance's virtual target), so guided and unguided runs are judged the same way:
V = (l^2 + theta~^2)/2 with l, theta~ the Frenet errors at the projection of the walker.
Definitions of every metric: docs/metrics.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypedDict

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

# A rear wheel's contact moving faster than this over the floor slides [m/s]: a rolling
# contact's creep in MuJoCo is 0.4 mm/s (median; at most 5 mm/s in paper-cooperative), and
# 5 cm/s is a rim a twentieth slower than the walker at 1 m/s.
SLIDING_SPEED = 0.05

# The walker counts as on the path from the first tick within this lateral distance of it [m]:
# a window that starts where the walker reached the path, the same definition for every
# controller (the league compares tracking from there on).
ON_PATH_DISTANCE = 0.5

FAULT_GROUPS = ("encoder", "localisation", "brake", "push")
# The controllers' diagnostic that reports best effort (the paper's; others may report it too).
INFEASIBLE = "ctrl_infeasible"


class FaultGroupReport(TypedDict):
    """What was injected in one fault group, when, and when it was first detected."""

    injected: str
    injected_from_s: float | None
    detected_s: float | None
    false_alarm_ticks: int


class Metrics(TypedDict):
    """The metrics of one run (docs/metrics.md has each one's unit and definition)."""

    completed: bool
    completion_time_s: float | None
    max_abs_lateral_error_m: float
    mean_abs_lateral_error_m: float
    mean_abs_lateral_error_after_transient_m: float | None
    transient_end_s: float | None
    max_V_after_transient: float | None
    fraction_V_below_Td: float | None
    on_path_from_s: float | None
    mean_abs_lateral_error_on_path_m: float | None
    tunnel_fraction: float
    brake_energy_J: float
    brake_active_fraction: float
    brake_interventions: int
    infeasible_fraction: float
    human_work_J: float
    longest_braking_s: float
    brake_level_variation_per_s: float
    peak_yaw_jerk_rad_s3: float
    rms_yaw_jerk_rad_s3: float
    wheel_speed_rmse_rad_s: float
    human_torque_rmse_Nm: float
    max_lateral_slip_m_s: float
    rear_wheel_sliding_fraction: float
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float | None
    faults: dict[str, Any]


class _FaultTracker:
    """Streaming fault report of one group: injection start, first detection, false alarms."""

    def __init__(self) -> None:
        self.start: float | None = None
        self.detected: float | None = None
        self.false_alarms = 0

    def add(self, t: np.ndarray, active: np.ndarray, detected: np.ndarray) -> None:
        if self.start is None:
            starts = np.flatnonzero(active)
            before = starts[0] if starts.size else len(t)
            self.false_alarms += int(np.count_nonzero(detected[:before]))
            if not starts.size:
                return
            self.start = float(t[before])
            detected = detected[before:]
            t = t[before:]
        if self.detected is None:
            hits = np.flatnonzero(detected)
            if hits.size:
                self.detected = float(t[hits[0]])

    def report(self, injected: str, dt: float) -> FaultGroupReport:
        return FaultGroupReport(
            injected=injected,
            injected_from_s=tick_time(self.start, dt),
            detected_s=tick_time(self.detected, dt),
            false_alarm_ticks=self.false_alarms,
        )


def tick_time(t: float | None, dt: float) -> float | None:
    """``t`` [s] snapped to the nearest tick k dt and rounded to the nanosecond, as the loop
    times its ticks (``LoopRun``): 28.05, not the 28.050000000000001 of 2805 * 0.01."""
    return None if t is None else round(round(t / dt) * dt, 9)


class MetricsAccumulator:
    """Metrics of a run fed with consecutive blocks of ticks (columns by ``SERIES_KEYS``).

    Args:
        dt: control period [s].
        T_d: the comfort threshold the V metrics refer to.
    """

    def __init__(self, dt: float, T_d: float) -> None:
        self.dt, self.T_d = dt, T_d
        self._jerk_step = max(1, round(JERK_WINDOW / dt))
        self._gap_ticks = max(1, round(INTERVENTION_GAP / dt))
        self.n = 0
        self._sum_abs_l = self._max_abs_l = self._max_slip = 0.0
        self._sliding = 0
        self._brake_energy = self._human_work = 0.0
        self._active = self._infeasible = self._degraded = 0
        self._episodes = self._since_active = self._run = self._longest = 0
        self._variation = 0.0
        self._last_levels: tuple[float, float] | None = None
        self._omega_tail = np.zeros(0)
        self._jerk_max = self._jerk_sq = 0.0
        self._jerk_n = 0
        self._speed_sq = self._torque_sq = 0.0
        self._transient_end: float | None = None
        self._after_n = self._after_below = 0
        self._after_max_V = -np.inf
        self._after_sum_abs_l = 0.0
        self._on_path_from: float | None = None
        self._on_path_n = 0
        self._on_path_sum_abs_l = 0.0
        self._in_tunnel = 0
        self._faults = {group: _FaultTracker() for group in FAULT_GROUPS}

    def add(self, block: Mapping[str, np.ndarray]) -> None:
        """Take the next ticks, in order."""
        t = block["t"]
        n = len(t)
        if n == 0:
            return
        self.n += n
        w_l, w_r = block["wheel_speed_left"], block["wheel_speed_right"]
        # The distance to the path: abs(l) along it, to the end point beyond an end.
        abs_l = np.hypot(block["p"], block["l"])
        self._sum_abs_l += float(abs_l.sum())
        self._max_abs_l = max(self._max_abs_l, float(abs_l.max()))
        self._max_slip = max(self._max_slip, float(np.abs(block["lateral_slip"]).max()))
        sliding = np.maximum(np.abs(block["slip_left"]), np.abs(block["slip_right"]))
        self._sliding += int(np.count_nonzero(sliding > SLIDING_SPEED))
        brake_power = -(block["tau_b_left"] * w_l + block["tau_b_right"] * w_r)
        human_power = block["tau_h_left"] * w_l + block["tau_h_right"] * w_r
        self._brake_energy += float(brake_power.sum())
        self._human_work += float(human_power.sum())
        infeasible = block.get(INFEASIBLE)
        if infeasible is not None:
            self._infeasible += int(np.count_nonzero(infeasible > 0.5))
        self._degraded += int(np.count_nonzero(block["degraded"] > 0.5))

        level_l, level_r = block["level_left"], block["level_right"]
        active = (
            (level_l > BRAKE_ACTIVE_LEVEL) | (level_r > BRAKE_ACTIVE_LEVEL) | (block["hold"] > 0.5)
        )
        self._active += int(np.count_nonzero(active))
        self._count_episodes(active)
        if self._last_levels is not None:
            self._variation += abs(float(level_l[0]) - self._last_levels[0])
            self._variation += abs(float(level_r[0]) - self._last_levels[1])
        self._variation += float(np.abs(np.diff(level_l)).sum() + np.abs(np.diff(level_r)).sum())
        self._last_levels = (float(level_l[-1]), float(level_r[-1]))

        omega = np.concatenate((self._omega_tail, block["omega"]))
        step = self._jerk_step
        if len(omega) >= 2 * step + 1:
            h = step * self.dt
            jerk = (omega[2 * step :] - 2.0 * omega[step:-step] + omega[: -2 * step]) / (h * h)
            self._jerk_max = max(self._jerk_max, float(np.abs(jerk).max()))
            self._jerk_sq += float(np.sum(jerk**2))
            self._jerk_n += len(jerk)
        self._omega_tail = omega[-2 * step :]

        for side in ("left", "right"):
            e_w = block[f"est_wheel_speed_{side}"] - block[f"wheel_speed_{side}"]
            e_t = block[f"est_tau_h_{side}"] - block[f"tau_h_{side}"]
            self._speed_sq += float(np.sum(e_w**2))
            self._torque_sq += float(np.sum(e_t**2))

        V = block["V"]
        self._in_tunnel += int(np.count_nonzero(V <= self.T_d))
        on_path = 0
        if self._on_path_from is None:
            near = np.flatnonzero(abs_l <= ON_PATH_DISTANCE)
            if near.size:
                on_path = int(near[0])
                self._on_path_from = float(t[on_path])
        if self._on_path_from is not None:
            self._on_path_n += n - on_path
            self._on_path_sum_abs_l += float(abs_l[on_path:].sum())
        start = 0
        if self._transient_end is None:
            below = np.flatnonzero(V <= self.T_d)
            if below.size:
                start = int(below[0])
                self._transient_end = float(t[start])
        if self._transient_end is not None:
            after = V[start:]
            self._after_n += len(after)
            self._after_below += int(np.count_nonzero(after <= self.T_d))
            self._after_max_V = max(self._after_max_V, float(after.max()))
            self._after_sum_abs_l += float(abs_l[start:].sum())

        for group, tracker in self._faults.items():
            tracker.add(t, block[f"fault_{group}"] > 0.5, block[f"detected_{group}"] > 0.5)

    def _count_episodes(self, active: np.ndarray) -> None:
        """Braking episodes, runs fewer than ``INTERVENTION_GAP`` apart merged; longest run."""
        if not active.any():
            self._since_active += len(active)
            self._run = 0
            return
        padded = np.concatenate(([False], active, [False])).astype(np.int8)
        edges = np.flatnonzero(np.diff(padded))
        starts, ends = edges[::2], edges[1::2]
        for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
            gap = self._since_active + start
            if self._episodes == 0 or gap >= self._gap_ticks:
                self._episodes += 1
            run = end - start + (self._run if start == 0 else 0)
            self._longest = max(self._longest, run)
            self._since_active = 0 - end  # ticks after ``end`` count from here
            self._run = run
        self._since_active += len(active)
        if ends[-1] != len(active):
            self._run = 0

    def result(
        self,
        completion_time: float | None,
        wall_time: float,
        injected: Mapping[str, str] | None = None,
    ) -> Metrics:
        """The metrics of the ticks so far, ``completion_time`` [s] or None, the run's
        ``wall_time`` [s] and the injected faults by group (``FaultParams.kinds()``)."""
        n, dt = self.n, self.dt
        sim_time = round(n * dt, 9)
        injected = dict(injected or {})
        faults: dict[str, Any] = {
            group: tracker.report(injected.get(group, "none"), dt)
            for group, tracker in self._faults.items()
        }
        faults["degraded_fraction"] = self._degraded / n if n else 0.0
        after = self._transient_end is not None and self._after_n > 0
        rmse_n = 2 * n
        return Metrics(
            completed=completion_time is not None,
            completion_time_s=tick_time(completion_time, dt),
            max_abs_lateral_error_m=self._max_abs_l,
            mean_abs_lateral_error_m=self._sum_abs_l / n if n else 0.0,
            mean_abs_lateral_error_after_transient_m=(
                self._after_sum_abs_l / self._after_n if after else None
            ),
            transient_end_s=tick_time(self._transient_end, dt),
            max_V_after_transient=self._after_max_V if after else None,
            fraction_V_below_Td=self._after_below / self._after_n if after else None,
            on_path_from_s=tick_time(self._on_path_from, dt),
            mean_abs_lateral_error_on_path_m=(
                self._on_path_sum_abs_l / self._on_path_n if self._on_path_n else None
            ),
            tunnel_fraction=self._in_tunnel / n if n else 0.0,
            brake_energy_J=self._brake_energy * dt,
            brake_active_fraction=self._active / n if n else 0.0,
            brake_interventions=self._episodes,
            infeasible_fraction=self._infeasible / n if n else 0.0,
            human_work_J=self._human_work * dt,
            longest_braking_s=round(self._longest * dt, 9),
            brake_level_variation_per_s=self._variation / sim_time if n > 1 else 0.0,
            peak_yaw_jerk_rad_s3=self._jerk_max,
            rms_yaw_jerk_rad_s3=float(np.sqrt(self._jerk_sq / self._jerk_n))
            if self._jerk_n
            else 0.0,
            wheel_speed_rmse_rad_s=float(np.sqrt(self._speed_sq / rmse_n)) if n else 0.0,
            human_torque_rmse_Nm=float(np.sqrt(self._torque_sq / rmse_n)) if n else 0.0,
            max_lateral_slip_m_s=self._max_slip,
            rear_wheel_sliding_fraction=self._sliding / n if n else 0.0,
            sim_time_s=sim_time,
            wall_time_s=wall_time,
            realtime_factor=sim_time / wall_time if wall_time > 0 else None,
            faults=faults,
        )


def compute_metrics(
    series: Mapping[str, np.ndarray],
    dt: float,
    T_d: float,
    completion_time: float | None,
    wall_time: float,
    injected: Mapping[str, str] | None = None,
) -> Metrics:
    """The metrics of a whole series at once (the same accumulator, one block)."""
    accumulator = MetricsAccumulator(dt, T_d)
    accumulator.add(series)
    return accumulator.result(completion_time, wall_time, injected)
