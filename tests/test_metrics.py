"""Run metrics on hand-made series with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from friwalk_mj.metrics import MetricsAccumulator, compute_metrics
from friwalk_mj.records import SERIES_KEYS


def _series(n: int, **columns: np.ndarray) -> dict[str, np.ndarray]:
    series = {key: np.zeros(n) for key in SERIES_KEYS}
    series["t"] = np.arange(n) * 0.01
    series.update(columns)
    return series


def test_energy_work_and_interventions() -> None:
    n = 100
    w = np.full(n, 5.0)
    level = np.zeros(n)
    level[10:20] = 0.5
    level[50:80] = 1.0
    tau_b = -level * 0.1 * w
    series = _series(
        n,
        wheel_speed_left=w,
        wheel_speed_right=w,
        tau_b_left=tau_b,
        tau_h_left=np.full(n, 0.4),
        tau_h_right=np.full(n, 0.4),
        level_left=level,
        V=np.linspace(1.0, 0.0, n),
    )
    m = compute_metrics(series, 0.01, T_d=0.5, completion_time=None, wall_time=0.1)
    # brake power = level * b_max * w^2 = 1.25 W (10 ticks) and 2.5 W (30 ticks)
    assert m["brake_energy_J"] == pytest.approx(0.01 * (10 * 1.25 + 30 * 2.5))
    assert m["human_work_J"] == pytest.approx(0.8 * 5.0 * 1.0)
    assert m["brake_interventions"] == 2
    assert m["brake_active_fraction"] == pytest.approx(0.4)
    assert m["longest_braking_s"] == pytest.approx(0.3)
    assert m["brake_level_variation_per_s"] == pytest.approx(3.0)  # 0.5 + 0.5 + 1 + 1 in 1 s
    assert m["completed"] is False and m["completion_time_s"] is None
    assert m["transient_end_s"] == pytest.approx(0.5, abs=0.011)
    assert m["fraction_V_below_Td"] == 1.0


def test_the_sliding_share_counts_ticks_with_a_rear_wheel_over_5_cm_per_s() -> None:
    slip = np.zeros(100)
    slip[:30] = 0.004  # a rolling contact's creep
    slip[30:40] = -0.2  # sliding backwards counts too
    right = np.zeros(100)
    right[35:50] = 0.06
    m = compute_metrics(
        _series(100, slip_left=slip, slip_right=right), 0.01, 0.5, None, wall_time=0.1
    )
    assert m["rear_wheel_sliding_fraction"] == pytest.approx(0.20)  # ticks 30-49


def _braking(mask: np.ndarray) -> dict[str, np.ndarray]:
    return _series(len(mask), level_left=mask.astype(float))


def test_episodes_closer_than_the_gap_are_one_intervention() -> None:
    mask = np.zeros(100, dtype=bool)
    mask[10:20] = mask[22:30] = True  # 2 ticks apart: one (the gap is 0.25 s = 25 ticks)
    mask[60:70] = True  # 30 ticks later: another
    m = compute_metrics(_braking(mask), 0.01, T_d=0.5, completion_time=None, wall_time=0.1)
    assert m["brake_interventions"] == 2
    apart = compute_metrics(_braking(mask), 1.0, T_d=0.5, completion_time=None, wall_time=0.1)
    assert apart["brake_interventions"] == 3  # at dt = 1 s the gap is one tick
    none = compute_metrics(_braking(np.zeros(5, bool)), 0.01, 0.5, None, 0.1)
    assert none["brake_interventions"] == 0 and none["longest_braking_s"] == 0.0


def test_longest_braking() -> None:
    mask = np.array([False, True, True, False, True])
    assert compute_metrics(_braking(mask), 1.0, 0.5, None, 0.1)["longest_braking_s"] == 2.0
    full = compute_metrics(_braking(np.ones(7, bool)), 1.0, 0.5, None, 0.1)
    assert full["longest_braking_s"] == 7.0


def test_yaw_jerk_of_a_cubic_yaw() -> None:
    dt = 0.01
    t = np.arange(300) * dt
    omega = 0.5 * 3.0 * t**2  # psi = 0.5 t^3 -> psi''' = 3
    m = compute_metrics(_series(300, omega=omega), dt, 0.5, None, 0.1)
    assert m["peak_yaw_jerk_rad_s3"] == pytest.approx(3.0, rel=1e-9)
    assert m["rms_yaw_jerk_rad_s3"] == pytest.approx(3.0, rel=1e-9)


def _random_run(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """A series whose every column varies, with braking episodes and faults at random."""
    series = {key: rng.normal(size=n) for key in SERIES_KEYS}
    series["t"] = 0.01 * np.arange(n)
    for key in ("level_left", "level_right"):
        series[key] = np.where(rng.random(n) < 0.3, rng.random(n), 0.0)
    for key in ("hold", "infeasible", "degraded"):
        series[key] = (rng.random(n) < 0.05).astype(float)
    for group in ("encoder", "localisation", "brake", "push"):
        series[f"fault_{group}"] = (np.arange(n) > n // 2).astype(float)
        series[f"detected_{group}"] = (rng.random(n) < 0.01).astype(float)
    series["V"] = np.abs(rng.normal(size=n)) + np.where(np.arange(n) < n // 4, 1.0, 0.0)
    return series


@pytest.mark.parametrize("seed", range(5))
def test_block_by_block_equals_the_whole_series(seed: int) -> None:
    """The loop feeds blocks: any split gives the metrics of the whole series at once."""
    rng = np.random.default_rng(seed)
    series = _random_run(rng, 3000)
    whole = compute_metrics(series, 0.01, 0.5, 29.9, 1.0, {"brake": "stuck"})
    cuts = np.sort(rng.choice(np.arange(1, 3000), size=int(rng.integers(1, 40)), replace=False))
    accumulator = MetricsAccumulator(0.01, 0.5)
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, 3000], strict=True):
        accumulator.add({key: value[a:b] for key, value in series.items()})
    split = accumulator.result(29.9, 1.0, {"brake": "stuck"})
    assert split["faults"] == whole["faults"]
    for key, value in whole.items():
        if key != "faults":
            assert split[key] == pytest.approx(value, rel=1e-12), key
