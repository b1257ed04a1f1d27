"""A run is set up whole before anything is written: a scenario that cannot start (a walker that
cannot stand, a controller factory that fails, a control period off the physics step) is one
clear error, from Python and the command line, and leaves no run folder, or an old one as it
was. A run that fails at its first tick still leaves every file; a run is named or given."""

from __future__ import annotations

import dataclasses
import json
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import friwalk_mj
from friwalk_mj import scenarios
from friwalk_mj.cli import main
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.loop import RunAborted
from friwalk_mj.records import SERIES_KEYS
from friwalk_mj.runner import run

SHORT = ["--set", "plant=unicycle", "--set", "duration=0.5"]
TIPPING = ["walker.payload_mass=10", "walker.payload_x=-0.3"]  # behind the rear wheels


@pytest.fixture(autouse=True)
def _forget_controller_files() -> Iterator[None]:
    """The controller files these tests import leave ``sys.modules`` as it was (other tests look
    their own up there)."""
    before = set(sys.modules)
    yield
    for name in set(sys.modules) - before:
        if name.startswith("friwalk_plugin_"):
            del sys.modules[name]


def _controller(tmp_path: Path, name: str, body: str) -> str:
    """A controller file ``name`` in ``tmp_path`` with ``body`` as its module (a file is imported
    once per process: one name per body); its ``make`` factory."""
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return f"{path}:make"


def _gain_controller(tmp_path: Path) -> str:
    return _controller(
        tmp_path,
        "gain.py",
        """
        class Steer:
            def __init__(self, gain):
                self.gain = gain
            def step(self, obs):
                return (0.0, 0.0)
        def make(context):
            return Steer(float(context.params.get("gain", 1.0)))
        """,
    )


def _setup_errors(tmp_path: Path) -> dict[str, tuple[list[str], list[str]]]:
    """Each case's --set changes, and what its error must say."""
    return {
        "factory raises": (
            [f"controller={_gain_controller(tmp_path)}", "controller_params.gain=abc"],
            ["gain.py:make'", "its factory raised ValueError", "'abc'"],
        ),
        "walker tips over": (
            ["plant=mujoco", *TIPPING],
            ["walker.payload_mass=10.0", "walker.payload_x=-0.3", "support polygon"],
        ),
        "walker tips over on the ideal plant": (
            TIPPING,
            ["walker.payload_mass=10.0", "walker.payload_x=-0.3", "support polygon"],
        ),
        "control period": (["control_period=0.003"], ["control_period", "physics step"]),
        "batch_from": (
            [
                "controller="
                + _controller(
                    tmp_path,
                    "odd.py",
                    """
                    class Odd:
                        batch_from = "64"
                        def step(self, obs):
                            return (0.0, 0.0)
                    def make(context):
                        return Odd()
                    """,
                )
            ],
            ["odd.py:make'", "batch_from must be None or"],
        ),
        "no step": (
            [
                "controller="
                + _controller(
                    tmp_path,
                    "levels.py",
                    """
                    def make(context):
                        return (0.0, 0.0)
                    """,
                )
            ],
            ["levels.py:make'", "returned (0.0, 0.0), which has no step(obs) method"],
        ),
    }


CASES = [
    "factory raises",
    "walker tips over",
    "walker tips over on the ideal plant",
    "control period",
    "batch_from",
    "no step",
]


@pytest.mark.parametrize("case", CASES)
def test_a_run_that_cannot_start_is_an_error_before_any_file(tmp_path: Path, case: str) -> None:
    changes, words = _setup_errors(tmp_path)[case]
    base = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle", duration=0.5)
    scenario = scenarios.with_overrides(base, changes)
    out = tmp_path / "run"
    with pytest.raises(InvalidParameter) as caught:
        run(scenario, out)
    for word in words:
        assert word in str(caught.value), str(caught.value)
    assert not out.exists()
    if case == "factory raises":  # the user's own error stays reachable for debugging
        assert isinstance(caught.value.__cause__, ValueError)


@pytest.mark.parametrize("case", CASES)
def test_the_command_line_says_so_in_one_line_and_keeps_an_old_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    changes, words = _setup_errors(tmp_path)[case]
    sets = [arg for change in changes for arg in ("--set", change)]
    fresh, used = tmp_path / "fresh", tmp_path / "used"
    assert main(["run", "paper-cooperative", *SHORT, "--no-record", "--out", str(used)]) == 0
    before = {p.name: p.read_bytes() for p in used.iterdir()}
    capsys.readouterr()
    for out, extra in ((fresh, []), (used, ["--overwrite"])):
        assert main(["run", "paper-cooperative", *SHORT, *sets, "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("friwalk: error: ") and err.count("\n") == 1, err
        for word in words:
            assert word in err, err
    assert not fresh.exists()
    assert {p.name: p.read_bytes() for p in used.iterdir()} == before


def test_a_run_that_fails_at_its_first_tick_leaves_every_file(tmp_path: Path) -> None:
    controller = _controller(
        tmp_path,
        "broken.py",
        """
        class Broken:
            def step(self, obs):
                raise RuntimeError("broken at once")
        def make(context):
            return Broken()
        """,
    )
    base = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle", duration=0.5)
    out = tmp_path / "run"
    with pytest.raises(RunAborted):
        run(dataclasses.replace(base, controller=controller), out)
    names = {p.name for p in out.iterdir()}
    assert names == {"scenario.json", "metrics.json", "timeseries.parquet", "recording.rrd"}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and "broken at once" in metrics["error"]
    schema = pq.read_schema(out / "timeseries.parquet")
    assert schema.names == list(SERIES_KEYS)
    assert all(field.type == pa.float64() for field in schema)
    loaded = friwalk_mj.load_run(out)
    assert loaded.series_source == out / "timeseries.parquet"
    assert set(loaded.series) == set(SERIES_KEYS)
    assert all(len(column) == 0 and column.dtype == np.float64 for column in loaded.series.values())


def test_a_scenario_is_given_or_named(tmp_path: Path) -> None:
    out = tmp_path / "named"
    with pytest.raises(RunAborted) as caught:  # stopped at once: the name is what is tested
        friwalk_mj.run("paper-cooperative", out, record=False, should_stop=lambda: True)
    assert caught.value.status == "interrupted"
    saved = json.loads((out / "scenario.json").read_text())
    assert scenarios.read_run(out) == scenarios.get("paper-cooperative")
    assert saved["origin"] == {"given": "paper-cooperative"}
    assert (out / "timeseries.parquet").is_file()
    with pytest.raises(scenarios.ScenarioError, match="unknown scenario 'paper-cooperativ'"):
        friwalk_mj.run("paper-cooperativ", tmp_path / "misspelt")
    with pytest.raises(TypeError, match=r"must be a Scenario .* or a registered name.*got dict"):
        friwalk_mj.run({"name": "paper-cooperative"}, tmp_path / "a-dict")  # type: ignore[arg-type]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["named"]


def test_files_that_cannot_be_opened_leave_a_readable_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import friwalk_mj.recording

    class NoRecorder:
        def __init__(self, *args: object, **kwargs: object) -> None:
            raise OSError("no space left on device")

    monkeypatch.setattr(friwalk_mj.recording, "Recorder", NoRecorder)
    base = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle", duration=0.5)
    out = tmp_path / "run"
    with pytest.raises(OSError, match="no space left"):
        run(base, out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics == {"status": "failed", "error": "OSError: no space left on device"}
