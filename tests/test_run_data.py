"""Per-tick data a user loads in one line: timeseries.parquet, load_run, reading a recording back,
the column reference, and times in metrics.json rounded to the tick."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import friwalk_mj
from friwalk_mj import scenarios
from friwalk_mj.loop import RunAborted
from friwalk_mj.recording import read_recording
from friwalk_mj.records import DIAGNOSTIC_PREFIX, SERIES_KEYS, column_docs, column_unit
from friwalk_mj.run_folder import RunFolderError
from friwalk_mj.timeseries import FILE_NAME, ROW_GROUP_TICKS, column_metadata, read_timeseries

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _short(name: str = "paper-cooperative", **changes) -> scenarios.Scenario:
    return dataclasses.replace(scenarios.get(name), **{"duration": 3.0, **changes})


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
def test_parquet_holds_every_tick_of_the_series_exactly(tmp_path: Path, plant: str) -> None:
    result = friwalk_mj.run(_short(plant=plant), tmp_path)
    table = read_timeseries(tmp_path / FILE_NAME)
    assert list(table) == list(result.series)  # TickRecord columns, then ctrl_ diagnostics
    assert list(table)[: len(SERIES_KEYS)] == list(SERIES_KEYS)
    assert any(k.startswith(DIAGNOSTIC_PREFIX) for k in table)
    for key, values in result.series.items():
        np.testing.assert_array_equal(table[key], values, err_msg=key)
    assert len(table["t"]) == 300
    units = column_metadata(tmp_path / FILE_NAME)
    assert units["v"]["unit"] == "m/s" and units["tau_b_left"]["unit"] == "N m"
    assert units["l"]["description"].startswith("Lateral error")


def test_long_runs_are_written_in_row_groups_as_they_go(tmp_path: Path) -> None:
    scenario = scenarios.with_overrides(
        _short(plant="unicycle", duration=120.0), ["path.waypoints=[[0,0],[200,0]]"]
    )
    friwalk_mj.run(scenario, tmp_path, record=False, keep_series=False)
    meta = pq.ParquetFile(tmp_path / FILE_NAME).metadata
    assert meta.num_rows == 12_000
    assert meta.num_row_groups == -(-12_000 // ROW_GROUP_TICKS) == 3


def test_a_failed_run_keeps_its_series_up_to_the_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from friwalk_mj import people

    original = people.Person.step

    def step(self, truth):
        if truth.t >= 2.0:
            return people.HandleForces(left=(float("nan"), 0.0), right=(0.0, 0.0))
        return original(self, truth)

    monkeypatch.setattr(people.Person, "step", step)
    with pytest.raises(RunAborted) as caught:
        friwalk_mj.run(_short(plant="mujoco", duration=10.0), tmp_path)
    data = friwalk_mj.load_run(tmp_path)
    assert data.metrics["status"] == "failed"
    assert data.series_source == tmp_path / FILE_NAME
    assert len(data.series["t"]) == len(caught.value.result.series["t"])
    assert 1.9 < data.series["t"][-1] < 2.1


def test_load_run_gives_metrics_scenario_and_series(tmp_path: Path) -> None:
    scenario = _short("s-curve", seed=99)
    result = friwalk_mj.run(scenario, tmp_path)
    data = friwalk_mj.load_run(tmp_path)
    assert data.scenario == scenario
    assert data.metrics["status"] == "finished"
    assert {k: v for k, v in data.metrics.items() if k != "status"} == json.loads(
        json.dumps(result.metrics)
    )
    np.testing.assert_array_equal(data.series["l"], result.series["l"])
    # Without the Parquet file, the recording gives the series it plots every tick.
    (tmp_path / FILE_NAME).unlink()
    fallback = friwalk_mj.load_run(tmp_path)
    assert fallback.series_source == tmp_path / "recording.rrd"
    for key in ("t", "level_left", "applied_right", "l", "V", "tau_h_left", "ctrl_target_s"):
        np.testing.assert_allclose(fallback.series[key], result.series[key], err_msg=key)
    with pytest.raises(RunFolderError, match=r"no scenario\.json"):
        friwalk_mj.load_run(tmp_path / "..")


def test_read_recording_matches_the_series_column_for_column(tmp_path: Path) -> None:
    result = friwalk_mj.run(_short("paper-uncooperative", plant="unicycle"), tmp_path)
    recorded = read_recording(tmp_path / "recording.rrd")
    assert len(recorded) > 25
    # Times are recorded to the nanosecond; the values exactly.
    np.testing.assert_allclose(recorded.pop("t"), result.series["t"], rtol=0, atol=1e-12)
    for key, values in recorded.items():
        np.testing.assert_array_equal(values, result.series[key], err_msg=key)


def test_a_killed_run_is_read_back_from_its_recording(tmp_path: Path) -> None:
    """SIGKILL leaves no Parquet footer and no metrics.json: the recording still has the ticks."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "friwalk_mj.cli", "run", "paper-cooperative", "--set",
         "duration=600", "--plant", "unicycle", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    rrd = out / "recording.rrd"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not rrd.exists() or rrd.stat().st_size < 300_000):
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    rerun = [str(Path(sys.executable).with_name("rerun")), "rrd", "verify", str(rrd)]
    assert subprocess.run(rerun, capture_output=True, check=False).returncode != 0  # no footer
    lenient = subprocess.run([*rerun, "--check-footers", "false"], capture_output=True, check=False)
    assert lenient.returncode == 0, lenient.stderr
    data = friwalk_mj.load_run(out)
    assert data.metrics == {"status": "not finished"}
    assert data.series_source == rrd
    t = data.series["t"]
    assert len(t) >= 500 and np.all(np.diff(t) > 0)
    assert len(data.series["level_left"]) == len(t)


def test_times_in_metrics_json_are_rounded_to_the_tick(tmp_path: Path) -> None:
    scenario = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle")
    friwalk_mj.run(scenario, tmp_path, record=False)
    text = (tmp_path / "metrics.json").read_text()
    metrics = json.loads(text)
    assert metrics["completed"]
    for key in ("completion_time_s", "transient_end_s", "on_path_from_s", "sim_time_s"):
        value = metrics[key]
        assert value == round(round(value / 0.01) * 0.01, 9), key
        assert len(repr(value).split(".")[-1]) <= 2, (key, value)
        assert f'"{key}": {value!r}' in text


def test_every_column_is_in_the_reference_with_its_unit() -> None:
    text = (DOCS / "columns.md").read_text()
    found = re.findall(r"^\| `([A-Za-z_]+)` \| ([^|]+) \| (.*) \|$", text, re.MULTILINE)
    rows = {key: (unit, meaning) for key, unit, meaning in found}
    for key, doc in column_docs().items():
        assert key in rows, f"docs/columns.md lacks {key}"
        assert rows[key][0].strip() == column_unit(doc), key
        meaning = " ".join(doc.split()).replace("``", "`").replace("|", "\\|")
        assert rows[key][1] == meaning, key  # the docstring's text, as markdown
    assert set(column_docs()) == set(SERIES_KEYS)


@pytest.mark.parametrize("controller", ["paper", "bangbang"])
def test_every_diagnostic_of_the_built_in_controllers_is_in_the_reference(
    controller: str,
) -> None:
    text = (DOCS / "columns.md").read_text()
    result = friwalk_mj.run(_short(plant="unicycle", duration=0.5, controller=controller))
    diagnostics = [k for k in result.series if k.startswith(DIAGNOSTIC_PREFIX)]
    assert diagnostics
    for key in diagnostics:
        assert f"| `{key}` |" in text, f"docs/columns.md lacks {key}"


def test_every_metric_is_in_the_metrics_reference(tmp_path: Path) -> None:
    text = (DOCS / "metrics.md").read_text()
    friwalk_mj.run(_short(plant="unicycle"), tmp_path, record=False)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key, value in metrics.items():
        if key == "faults":
            for group, report in value.items():
                names = report if isinstance(report, dict) else {group: None}
                for name in names:
                    assert f"`faults.{group}" in text or f"`faults.<group>.{name}`" in text, name
            continue
        assert f"`{key}`" in text, f"docs/metrics.md lacks {key}"
