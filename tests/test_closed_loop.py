"""Closed-loop runs on the ideal plant: the paper's claims in form, and every scenario runs."""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.assembly import simulate
from friwalk_mj.controllers.brakes import ViscousBrake
from friwalk_mj.controllers.guidance import (
    GuidanceContext,
    GuidanceInputs,
    GuidanceParams,
    guidance_step,
    initial_state,
)
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.walker import WalkerParams
from friwalk_mj.loop import RunAborted
from friwalk_mj.plant import substeps
from friwalk_mj.scenarios import PathPiece, PathSpec

WALKER = WalkerParams(r=0.1, d=0.5, b_w=0.1, b_max=0.1, m_body=8.0, J_body=0.9, J_w=0.005)
RESOLUTION = math.radians(0.01) / 0.01  # one encoder count per 10 ms tick [rad/s]


def _context(path: Path) -> GuidanceContext:
    return GuidanceContext(WALKER, path, ViscousBrake(b_max=WALKER.b_max), 0.01, RESOLUTION)


def test_substeps_refuses_a_ratio_that_is_not_whole() -> None:
    assert substeps(0.01, 0.002) == 5
    assert substeps(0.01, 0.001) == 10
    with pytest.raises(ValueError, match="whole multiple"):
        substeps(0.01, 0.003)


@pytest.fixture(scope="module")
def cooperative_ideal():
    scenario = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle")
    return simulate(scenario), simulate(dataclasses.replace(scenario, controller="none"))


def test_guided_cooperative_completes_with_V_below_Td(cooperative_ideal) -> None:
    guided, _ = cooperative_ideal
    m = guided.metrics
    assert m["completed"]
    assert m["transient_end_s"] is not None
    assert m["fraction_V_below_Td"] == 1.0
    assert m["max_V_after_transient"] <= 0.5


def test_guidance_really_brakes(cooperative_ideal) -> None:
    guided, unguided = cooperative_ideal
    assert guided.metrics["brake_energy_J"] > 0.1
    assert guided.metrics["brake_interventions"] >= 1
    assert unguided.metrics["brake_energy_J"] == 0.0
    # Brakes only dissipate: the walk with guidance takes longer.
    assert guided.metrics["completion_time_s"] > unguided.metrics["completion_time_s"]


def test_tighter_threshold_brakes_more() -> None:
    loose = simulate(dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle"))
    tight = simulate(
        dataclasses.replace(scenarios.get("paper-cooperative-tight"), plant="unicycle")
    )
    assert tight.metrics["brake_energy_J"] > loose.metrics["brake_energy_J"]
    assert tight.metrics["brake_active_fraction"] > loose.metrics["brake_active_fraction"]
    assert tight.metrics["max_V_after_transient"] <= 0.02


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
@pytest.mark.parametrize("name", scenarios.names())
def test_every_scenario_runs_a_short_horizon(name: str, plant: str) -> None:
    scenario = dataclasses.replace(scenarios.get(name), plant=plant, duration=3.0)
    result = simulate(scenario)
    series = result.series
    assert len(series["t"]) == 300
    for key in ("x", "y", "level_left", "level_right", "V"):
        assert np.all(np.isfinite(series[key]))
    # The plant applies what the brakes are sent (no lag, no fault), one period later.
    for side in ("left", "right"):
        np.testing.assert_array_equal(series[f"applied_{side}"][1:], series[f"level_{side}"][:-1])
        np.testing.assert_array_equal(series[f"level_{side}"], series[f"commanded_{side}"])
    assert np.hypot(series["x"][-1] - series["x"][0], series["y"][-1] - series["y"][0]) > 0.1


def test_same_seed_same_run_and_seed_matters() -> None:
    scenario = dataclasses.replace(
        scenarios.get("paper-cooperative"), plant="unicycle", duration=5.0
    )
    a, b = simulate(scenario), simulate(scenario)
    c = simulate(dataclasses.replace(scenario, seed=1))
    for key in a.series:
        np.testing.assert_array_equal(a.series[key], b.series[key])
    assert not np.array_equal(a.series["x"], c.series["x"])


def test_stop_and_release_holds_then_releases() -> None:
    path = Path.from_waypoints([(0.0, 0.0), (20.0, 0.0)], corner_radius=1.0)
    params = GuidanceParams(policy="stop_and_release", hold_time=0.5, release_time=0.3)
    state = initial_state(path, 1.0, 1.0)
    # Walking fast away from the path with a strong push: no brake torque can turn it enough.
    inputs = GuidanceInputs(1.0, 1.0, math.pi / 2, 6.0, 6.0, 3.0, 0.0)
    holds = []
    for _ in range(120):
        state, out = guidance_step(params, _context(path), state, inputs)
        holds.append(out.hold)
        assert 0.0 <= out.level_left <= 1.0 and 0.0 <= out.level_right <= 1.0
    holds = np.array(holds)
    assert holds[0]  # infeasible at once: hold
    assert holds[:50].all()  # for hold_time = 0.5 s
    assert not holds[50:80].any()  # then released for release_time = 0.3 s
    assert holds[80]  # and held again


def test_best_effort_never_holds() -> None:
    path = Path.from_waypoints([(0.0, 0.0), (20.0, 0.0)], corner_radius=1.0)
    state = initial_state(path, 1.0, 1.0)
    inputs = GuidanceInputs(1.0, 1.0, math.pi / 2, 6.0, 6.0, 3.0, 0.0)
    state, out = guidance_step(GuidanceParams(), _context(path), state, inputs)
    assert not out.hold and not out.feasible
    # Best effort turns right (towards the path below): brake the right wheel fully.
    assert out.level_right == pytest.approx(1.0)
    assert out.level_left == pytest.approx(0.0)


def test_uncooperative_person_is_held_with_guidance_and_lost_without() -> None:
    scenario = dataclasses.replace(
        scenarios.get("paper-uncooperative"), plant="unicycle", duration=120.0
    )
    guided = simulate(scenario).metrics
    unguided = simulate(dataclasses.replace(scenario, controller="none"))
    assert guided["completed"]
    assert guided["max_abs_lateral_error_m"] < 2.5
    assert not unguided.metrics["completed"]
    # Without guidance the person walks off along a straight line: |l| keeps growing.
    l_abs = np.abs(unguided.series["l"])
    assert l_abs[-1] > 20.0
    assert np.all(np.diff(l_abs[-3000:]) > 0)


def test_mujoco_guidance_on_encoders_only_keeps_V_below_Td() -> None:
    """The default: MuJoCo walker, coupled estimator on quantised noisy encoder counts."""
    scenario = scenarios.get("paper-cooperative")
    assert scenario.plant == "mujoco" and scenario.estimator == "coupled"
    result = simulate(scenario)
    m = result.metrics
    assert m["completed"]
    assert m["fraction_V_below_Td"] == 1.0
    assert m["max_V_after_transient"] <= scenario.guidance.T_d
    # It really ran on estimates: they differ from the truth by the sensor noise, not zero.
    assert 0.0 < m["human_torque_rmse_Nm"] < 0.1


@pytest.mark.parametrize("name", scenarios.names())
def test_every_scenario_completes_within_the_tunnel_in_mujoco(name: str) -> None:
    """Full runs, guided on encoder estimates: a registered scenario is a walk the guidance holds."""
    m = simulate(scenarios.get(name)).metrics
    assert m["completed"], name
    assert m["max_abs_lateral_error_m"] <= 2.0
    assert m["fraction_V_below_Td"] >= 0.99


def test_a_thrust_low_pass_calms_the_brakes_without_losing_the_path() -> None:
    """The estimate's noise makes the brake levels buzz; 0.05 s of low-pass on tau_r^h - tau_l^h
    (a lag well under the person's ~1 s push changes) removes most of it, tracking unchanged."""
    base = scenarios.get("paper-cooperative")
    raw = simulate(base).metrics
    smooth = simulate(
        scenarios.with_overrides(base, ["guidance.thrust_time_constant=0.05"])
    ).metrics
    assert smooth["brake_level_variation_per_s"] < 0.5 * raw["brake_level_variation_per_s"]
    assert smooth["completed"] and smooth["fraction_V_below_Td"] == 1.0
    after = "mean_abs_lateral_error_after_transient_m"
    assert abs(smooth[after] - raw[after]) < 0.005


def test_a_path_shorter_than_its_tolerances_completes_only_once_walked() -> None:
    """Completion is a crossing of the end's normal line. On a U-turn of 1.84 m, the start lies
    beyond that line and within goal_tolerance (1 m) of the end point: the walker completes once
    it has gone round and come back across the line, not at its first tick."""
    u_turn = (PathPiece(0.6), PathPiece(0.3 * math.pi, radius=0.3), PathPiece(0.3))
    base = scenarios.get("paper-cooperative")
    scenario = dataclasses.replace(
        base,
        plant="unicycle",
        path=PathSpec(pieces=u_turn),
        initial_pose=(0.0, 0.0, 0.0),
        duration=30.0,
    )
    result = simulate(scenario)
    s, length = result.series["s"], 0.6 + 0.3 * math.pi + 0.3
    assert result.metrics["completed"]
    assert result.metrics["completion_time_s"] > 2.0
    assert s[-1] == pytest.approx(length, abs=0.05)
    assert result.series["x"][-1] < 0.6 - 0.1 and result.series["y"][-1] > 0.5  # on the way back


def test_a_loop_started_just_behind_its_start_is_walked_all_round() -> None:
    """On a closed path the end is as near as the start: a walker 0.3 m behind the start begins
    its walk at s = 0 (``Path.project_start``), so the person, the guidance and the completion
    test go round the loop instead of finishing at once."""
    loop = (PathPiece(2.0 * math.pi * 2.0, radius=2.0),)
    base = scenarios.get("paper-cooperative")
    scenario = dataclasses.replace(
        base,
        plant="unicycle",
        path=PathSpec(pieces=loop),
        initial_pose=(-0.3, 0.0, 0.0),
        duration=60.0,
    )
    result = simulate(scenario)
    assert result.metrics["completed"]
    # 12.9 m at the person's 0.6 m/s: about 21 s, not the 1 s of a walk that began at the end.
    assert result.metrics["completion_time_s"] > 15.0
    assert result.series["s"][0] == 0.0 and result.series["s"][-1] > 12.0


def test_a_walker_pulled_back_across_the_end_line_has_not_completed() -> None:
    """On the short U-turn the end's normal line (x = 0.3 m) crosses the first leg within the
    goal tolerance of the end point: a walker pulled backwards over it from x = 0.5 m, at
    s = 0.3 of 1.84 m, has walked nothing (it "completed" at 0.8 s before)."""
    u_turn = (PathPiece(0.6), PathPiece(0.3 * math.pi, radius=0.3), PathPiece(0.3))
    base = scenarios.get("paper-cooperative")
    pulling = dataclasses.replace(base.person, kind="steady", steady_force=-5.0)
    scenario = dataclasses.replace(
        base,
        plant="unicycle",
        controller="none",
        path=PathSpec(pieces=u_turn),
        initial_pose=(0.5, 0.0, 0.0),
        person=pulling,
        duration=3.0,
    )
    result = simulate(scenario)
    assert result.series["x"][-1] < 0.0  # it went back over the line
    assert not result.metrics["completed"]


def test_beyond_the_ends_of_the_path_the_error_is_the_distance_to_the_end_point() -> None:
    """A walker 20 m before the start, or past the end walking away along the last leg's
    extension, is that far off the path: the metrics read abs(l) to the extended line there
    (0.09 m and 0.02 m before)."""
    base = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle")
    before = simulate(dataclasses.replace(base, initial_pose=(-20.0, 0.0, 0.0)))
    assert before.metrics["max_abs_lateral_error_m"] == pytest.approx(20.0)
    assert before.metrics["on_path_from_s"] > 30.0  # 20 m at the person's 0.6 m/s
    assert before.series["p"][0] == pytest.approx(-20.0) and before.series["s"][0] == 0.0
    past = simulate(dataclasses.replace(base, initial_pose=(20.0, 20.0, math.pi), duration=60.0))
    s, x, y = past.series["s"], past.series["x"], past.series["y"]
    end = scenarios.get("paper-cooperative").path.build().end
    assert s[-1] == pytest.approx(s.max()) and not past.metrics["completed"]
    away = math.hypot(x[-1] - end[0], y[-1] - end[1])
    assert away > 10.0 and past.metrics["max_abs_lateral_error_m"] >= away - 1e-9
    assert past.metrics["tunnel_fraction"] < 0.1


def test_a_walker_that_crosses_the_end_line_wide_of_the_goal_has_missed_it() -> None:
    """A corner-cutting person on a short last leg crosses the end's normal line 0.18 m wide of
    the end point (tolerance 0.1 m) and walks on along the leg's extension; drifting within 0.1 m
    of the extended centre line later, 2.5 m beyond the end, it "completed" at 16.8 s before."""
    base = scenarios.get("paper-cooperative")
    scenario = dataclasses.replace(
        base,
        plant="unicycle",
        path=PathSpec(((0.0, 0.0), (5.0, 0.0), (5.0, 1.2)), corner_radius=1.0),
        initial_pose=(0.0, -0.8, 0.0),
        goal_tolerance=0.1,
        person=dataclasses.replace(base.person, kind="corner_cutting", lookahead=2.0),
        duration=20.0,
    )
    result = simulate(scenario)
    y, x = result.series["y"], result.series["x"]
    crossing = int(np.argmax(y > 1.2))
    assert crossing > 0 and abs(x[crossing] - 5.0) > 0.1  # wide of the goal at the line
    assert y[-1] > 1.2 + 2.5 and abs(x[-1] - 5.0) < 0.1  # on the extension, within 0.1 m of it
    assert not result.metrics["completed"]


@pytest.mark.parametrize(
    ("first", "later", "message"),
    [
        ("None", '{"late": 1.0}', r"at t = 0.50 s: diagnostics \['late'\] were not there"),
        ('{"d": 1.0}', '{"d": "x"}', r"at t = 0.50 s: diagnostic 'd' = 'x' is not a number"),
    ],
)
def test_a_diagnostic_that_changes_after_the_first_tick_fails_the_run_naming_it(
    tmp_path: pathlib.Path, first: str, later: str, message: str
) -> None:
    file = tmp_path / "late_diagnostics.py"
    file.write_text(
        "from friwalk_mj.controllers.interface import BrakeAction\n"
        "class Late:\n"
        "    def step(self, obs):\n"
        f"        return BrakeAction(0.0, 0.0, False, {later} if obs.t > 0.495 else {first})\n"
        "def make(context):\n"
        "    return Late()\n"
    )
    scenario = dataclasses.replace(
        scenarios.get("paper-cooperative"),
        controller=f"{file}:make",
        duration=1.0,
        plant="unicycle",
    )
    with pytest.raises(RunAborted, match=f"controller '{file}:make' {message}") as caught:
        simulate(scenario)
    assert caught.value.status == "failed"
    assert caught.value.result.metrics["sim_time_s"] == pytest.approx(0.5, abs=0.011)


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
def test_a_tick_happens_at_k_dt_so_a_fault_starts_on_its_tick(plant: str) -> None:
    """The plants' clocks are sums of substeps (the ideal plant's read 9.999999999999831 at
    tick 1000); a fault from 5 s started at 5.01 s on it."""
    base = scenarios.get("paper-cooperative")
    scenario = scenarios.with_overrides(
        base,
        [f"plant={plant}", "duration=5.2", "faults.brake.kind=stuck", "faults.brake.start=5"],
    )
    result = simulate(scenario)
    t = result.series["t"]
    assert np.array_equal(t, np.arange(len(t)) / 100.0)  # 0.35, not 35 * 0.01
    assert result.metrics["faults"]["brake"]["injected_from_s"] == 5.0
    # A period whose rate is no whole number: 11 * 0.03 is 0.32999999999999996.
    slower = scenarios.with_overrides(
        scenario, ["control_period=0.03", "duration=0.5", "faults.brake.start=0.33"]
    )
    result = simulate(slower)
    assert result.series["t"][11] == 0.33
    assert result.metrics["faults"]["brake"]["injected_from_s"] == 0.33
