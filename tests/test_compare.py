"""`friwalk compare`: the same scenario on both plants, and a report of where they differ."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from rrd_blueprint import blueprint_views, scalar_entities

from friwalk_mj import load_run, scenarios
from friwalk_mj.cli import main
from friwalk_mj.compare import compare, run_labels, runs_to_compare
from friwalk_mj.recording import read_recording
from friwalk_mj.scenarios import ScenarioError


def test_compare_writes_a_report_with_measured_differences(tmp_path: Path, capsys) -> None:
    out = tmp_path / "cmp"
    assert main(["compare", "paper-cooperative", "--set", "duration=6", "--out", str(out)]) == 0
    summary = json.loads((out / "comparison.json").read_text())
    assert summary["common_ticks"] == 600
    assert summary["labels"] == ["mujoco", "unicycle"]
    # Same person, guidance and seed on two models of one walker: centimetres apart over 6 s
    # (the full run stays within 4 cm; README), not metres.
    assert 0.0 < summary["position_difference_max_m"] < 0.1
    assert math.isfinite(summary["heading_difference_rms_rad"])
    # The account's figures are the measured ones: its largest position difference is the
    # summary's, and it attributes the difference's growth to turning by a share in [0, 100] %.
    account = " ".join(summary["account"])
    largest = re.search(
        r"largest position difference, ([0-9.]+) cm, is at t = ([0-9.]+) s", account
    )
    assert largest is not None, account
    assert float(largest.group(1)) == round(100 * summary["position_difference_max_m"], 1)
    assert 0.0 < float(largest.group(2)) <= 6.0
    share = re.search(r"; ([0-9]+) % of its growth happens while the walker turns", account)
    assert share is not None and 0 <= int(share.group(1)) <= 100
    report = (out / "comparison.md").read_text()
    assert "MuJoCo versus the ideal unicycle" in report and "| brake_energy_J |" in report
    assert "position difference max" in capsys.readouterr().out


def test_compare_refuses_an_unknown_scenario(capsys) -> None:
    assert main(["compare", "nope"]) == 2
    assert scenarios.names()[0] in capsys.readouterr().err


def test_compare_keeps_both_runs_and_records_them_together(tmp_path: Path) -> None:
    scenario = scenarios.with_overrides(scenarios.get("paper-cooperative"), ["duration=3"])
    out = tmp_path / "cmp"
    result = compare(scenario, out)
    # Both run folders, read back as runs of their plant.
    for label in ("mujoco", "unicycle"):
        run = load_run(out / label)
        assert run.scenario.plant == label and run.metrics["status"] == "finished"
    assert (out / "comparison.png").stat().st_size > 20_000  # a drawn figure, not an empty one
    # One recording: each walker's series under its plant, equal to what each run computed.
    rrd = out / "comparison.rrd"
    for label, run in zip(result.labels, (result.first, result.second), strict=True):
        series = read_recording(rrd, label)
        np.testing.assert_array_equal(series["l"], run.series["l"])
        np.testing.assert_array_equal(series["level_left"], run.series["level_left"])
    entities = scalar_entities(rrd)
    assert "/world/mujoco/walker" in entities and "/world/unicycle/walker" in entities
    assert {"/brakes/mujoco/left", "/brakes/unicycle/left", "/difference/position_m"} <= entities
    # The two walkers' series share plots: a view holds a quantity of both plants.
    views = blueprint_views(rrd)
    assert ["/brakes/mujoco/left", "/brakes/unicycle/left"] in views.values()
    n = result.summary["common_ticks"]
    dpos = np.hypot(
        result.first.series["x"][:n] - result.second.series["x"][:n],
        result.first.series["y"][:n] - result.second.series["y"][:n],
    )
    assert result.summary["position_difference_max_m"] == pytest.approx(dpos.max())


def test_compare_against_a_change_on_the_same_plant(tmp_path: Path, capsys) -> None:
    out = tmp_path / "guided"
    args = ["compare", "paper-cooperative", "--set", "duration=3", "--set", "plant=unicycle"]
    assert main([*args, "--against", "controller=none", "--out", str(out)]) == 0
    summary = json.loads((out / "comparison.json").read_text())
    assert summary["labels"] == ["paper", "none"]
    assert load_run(out / "none").scenario.controller == "none"
    assert load_run(out / "paper").scenario.plant == "unicycle"
    # Unguided, the brakes never act: the whole brake energy difference is the guided run's.
    guided = json.loads((out / "paper" / "metrics.json").read_text())
    assert summary["metric_deltas"]["brake_energy_J"] == pytest.approx(guided["brake_energy_J"])
    assert guided["brake_energy_J"] > 0.0
    assert "paper versus none" in (out / "comparison.md").read_text()
    assert "/brakes/none/left" in scalar_entities(out / "comparison.rrd")
    # Running it again into the same folder is refused (the runs are kept) unless --overwrite.
    assert main([*args, "--against", "controller=none", "--out", str(out)]) == 2
    assert "holds a run already" in capsys.readouterr().err
    assert main([*args, "--against", "controller=none", "--out", str(out), "--overwrite"]) == 0


def test_compare_reports_what_the_monitor_held_off_and_what_it_did_not_record(
    tmp_path: Path,
) -> None:
    """At a brisk 1.3 m/s a braked rear wheel skids in MuJoCo and the monitor releases the
    guidance on an encoder false alarm; the account says how long and why. Unrecorded, the
    report names no comparison.rrd."""
    brisk = scenarios.with_overrides(
        scenarios.get("paper-cooperative"), ["person.gains.v_d=1.3", "duration=4"]
    )
    done = compare(brisk, tmp_path / "brisk", record=False)
    faults = done.first.metrics["faults"]
    assert faults["degraded_fraction"] > 0.0 and faults["encoder"]["false_alarm_ticks"] > 0
    line = next(x for x in done.summary["account"] if "held the guidance off" in x)
    assert f"for {100 * faults['degraded_fraction']:.1f} % of the mujoco run" in line
    assert f"encoder {faults['encoder']['false_alarm_ticks']}" in line and "skids" in line
    report = (tmp_path / "brisk" / "comparison.md").read_text()
    assert "comparison.rrd" not in report and not (tmp_path / "brisk" / "comparison.rrd").exists()
    calm = compare(scenarios.with_overrides(scenarios.get("paper-cooperative"), ["duration=4"]))
    assert calm.first.metrics["faults"]["degraded_fraction"] == 0.0
    assert not any("held the guidance off" in x for x in calm.summary["account"])


def test_compare_labels_and_refusals() -> None:
    base = scenarios.get("paper-cooperative")
    assert run_labels(*runs_to_compare(base)) == ("mujoco", "unicycle")
    tight = ["guidance.T_d=0.02"]
    assert run_labels(*runs_to_compare(base, tight), tight) == ("T_d_0_5", "T_d_0_02")
    with pytest.raises(ScenarioError, match="changes nothing"):
        runs_to_compare(base, ["controller=paper"])
    with pytest.raises(ScenarioError, match="nope"):
        runs_to_compare(base, ["nope=1"])


def test_no_view_of_a_comparison_lists_more_series_than_its_legend_shows(tmp_path: Path) -> None:
    scenario = scenarios.with_overrides(scenarios.get("paper-cooperative"), ["duration=1"])
    compare(scenario, tmp_path)
    rrd = tmp_path / "comparison.rrd"
    views = blueprint_views(rrd)
    assert views and max(len(paths) for paths in views.values()) <= 3
    # Every plotted series is in a view (none left to the viewer's heuristics).
    shown = {path for paths in views.values() for path in paths}
    plotted = {e for e in scalar_entities(rrd, scalars_only=True)}
    assert plotted and plotted <= shown, sorted(plotted - shown)
