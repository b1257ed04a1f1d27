"""Run metrics on hand-made series with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from friwalk_mj.loop import SERIES_KEYS
from friwalk_mj.metrics import compute_metrics, longest_run, yaw_jerk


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


def test_episodes_closer_than_the_gap_are_one_intervention() -> None:
    from friwalk_mj.metrics import count_episodes

    mask = np.zeros(100, dtype=bool)
    mask[10:20] = mask[22:30] = True  # 2 ticks apart: one
    mask[60:70] = True  # 30 ticks later: another
    assert count_episodes(mask, 25) == 2
    assert count_episodes(mask, 1) == 3
    assert count_episodes(np.zeros(5, dtype=bool), 25) == 0


def test_longest_run() -> None:
    assert longest_run(np.array([], dtype=bool)) == 0
    assert longest_run(np.array([False, True, True, False, True])) == 2
    assert longest_run(np.ones(7, dtype=bool)) == 7


def test_yaw_jerk_of_a_cubic_yaw() -> None:
    dt = 0.01
    t = np.arange(300) * dt
    omega = 0.5 * 3.0 * t**2  # psi = 0.5 t^3 -> psi''' = 3
    np.testing.assert_allclose(yaw_jerk(omega, dt), 3.0, rtol=1e-9)
