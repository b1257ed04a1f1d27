"""Controllers as plug-ins: built-ins, a user's own from a file or a module, errors that name the
controller and the tick, diagnostics recorded under its name, and every way a run is started."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import textwrap
from pathlib import Path

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.assembly import check_scenario, simulate
from friwalk_mj.cli import main
from friwalk_mj.controllers.interface import BrakeAction, Observation, as_action
from friwalk_mj.loop import RunAborted
from friwalk_mj.plugins import resolve
from friwalk_mj.scenarios import ScenarioError
from friwalk_mj.sweep import SweepSpec, run_sweep

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = str(REPO / "examples" / "my_controller.py") + ":make"


def _short(controller: str, **fields: object) -> scenarios.Scenario:
    base = scenarios.get("paper-cooperative")
    return dataclasses.replace(
        base, controller=controller, duration=3.0, plant="unicycle", **fields
    )


def _write(tmp_path: Path, body: str, name: str = "ctrl.py") -> str:
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return str(path)


def test_the_paper_controller_is_the_default_and_none_releases() -> None:
    assert scenarios.get("paper-cooperative").controller == "paper"
    guided, released = simulate(_short("paper")), simulate(_short("none"))
    assert guided.metrics["brake_energy_J"] > 0.0
    assert released.metrics["brake_energy_J"] == 0.0
    assert not any(k.startswith("ctrl_") for k in released.series)
    # The paper's diagnostics are its own columns; its virtual target starts where the walker is.
    assert {"ctrl_target_s", "ctrl_f", "ctrl_infeasible"} <= set(guided.series)
    assert guided.series["ctrl_target_s"][0] == pytest.approx(guided.series["s"][0], abs=1e-12)


def test_a_user_controller_from_a_file_gets_its_context_and_observations(tmp_path: Path) -> None:
    spec = _write(
        tmp_path,
        """
        import math
        SEEN = []

        class Probe:
            def __init__(self, context):
                self.context = context
                self.first = float(context.rng.uniform())
            def step(self, obs):
                SEEN.append(obs)
                return (0.2, 0.1) if obs.t < 1.0 else {"not": "a command"}.get("x", (0.0, 0.3))

        def make(context):
            assert context.dt == 0.01 and context.path.length > 10.0
            assert context.params == {"gain": 2, "name": "x"}
            return Probe(context)
        """,
    )
    scenario = scenarios.with_overrides(
        _short(f"{spec}:make"), ["controller_params.gain=2", "controller_params.name=x"]
    )
    result = simulate(scenario)
    s = result.series
    np.testing.assert_allclose(s["level_left"][(s["t"] < 1.0)], 0.2)
    np.testing.assert_allclose(s["level_right"][(s["t"] >= 1.0)], 0.3)
    module = resolve(f"{spec}:make").__globals__  # the loaded file's namespace
    seen = module["SEEN"]
    assert len(seen) == len(s["t"]) and isinstance(seen[0], Observation)
    # Observations are the walker's knowledge: localisation (noise-free here) and estimates.
    assert seen[0].x == pytest.approx(s["x"][0]) and seen[0].l == pytest.approx(s["l"][0])
    est = np.array([o.wheel_speed_left for o in seen])
    np.testing.assert_array_equal(est, s["est_wheel_speed_left"])
    # A file is loaded once per process, whatever the number of runs.
    assert resolve(f"{spec}:make") is resolve(f"{spec}:make")


def test_an_edited_controller_file_runs_its_new_code_in_the_same_session(
    tmp_path: Path,
) -> None:
    """The file changes between two runs of one Python session (within the same second and to
    the same size, which a bytecode cache would not notice): the second run runs the new code;
    an unchanged file is not executed again."""
    body = """
        class Constant:
            def step(self, obs):
                return (LEVEL, 0.0)
        def make(context):
            return Constant()
        LEVEL = 0.{digit}
        """
    spec = _write(tmp_path, body.format(digit=2)) + ":make"
    first = simulate(_short(spec)).series["commanded_left"]
    assert (first == 0.2).all()
    assert resolve(spec) is resolve(spec)  # unchanged: the same module, not run again
    before = resolve(spec)
    _write(tmp_path, body.format(digit=7))
    second = simulate(_short(spec)).series["commanded_left"]
    assert (second == 0.7).all()
    assert resolve(spec) is not before and resolve(spec) is resolve(spec)
    # A broken edit is an error naming the file, not the old code run again.
    _write(tmp_path, body.format(digit=7).replace("(LEVEL, 0.0)", "(LEVEL, 0.0"))
    with pytest.raises(ScenarioError, match="does not run: SyntaxError"):
        check_scenario(_short(spec))


def test_a_relative_controller_file_given_from_python_is_taken_from_the_current_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _write(tmp_path, "raise ValueError('found me')\n", "here.py")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError, match="found me"):
        check_scenario(_short("here.py:make"))
    assert _short("here.py:make").controller == f"{tmp_path / 'here.py'}:make"  # kept absolute
    monkeypatch.chdir(tmp_path.parent)  # where it looks is in the error, absolute
    with pytest.raises(ScenarioError, match=f"'{tmp_path.parent / 'here.py'}' does not exist"):
        check_scenario(_short("here.py:make"))


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("return (math.nan, 0.0)", r"at t = 0.00 s returned levels \(nan"),
        ("return (0.0, 1.5)", r"returned levels \(0.0, 1.5\); levels lie in \[0, 1\]"),
        ("return 0.3", "returned 0.3; return \\(level_left, level_right\\)"),
        ("import numpy; return numpy.array([0.1, 0.2, 0.3])", "an array of the two"),
        ("import numpy; return numpy.array([0.1, 2.0])", r"returned levels \(0.1, 2.0\)"),
        ("raise RuntimeError('boom')", "raised RuntimeError: boom"),
    ],
)
def test_a_bad_controller_fails_the_run_naming_itself_and_the_tick(
    tmp_path: Path, body: str, message: str
) -> None:
    spec = _write(
        tmp_path,
        f"""
        import math
        class Bad:
            def step(self, obs):
                {body}
        def make(context):
            return Bad()
        """,
    )
    with pytest.raises(RunAborted) as caught:
        simulate(_short(f"{spec}:make"))
    assert caught.value.status == "failed"
    assert f"controller '{spec}:make'" in str(caught.value.cause)
    assert caught.value.result.metrics["sim_time_s"] == 0.0
    import re

    assert re.search(message, str(caught.value.cause)), str(caught.value.cause)
    # A worker process's failure reaches its pool whole.
    again = pickle.loads(pickle.dumps(caught.value))
    assert (str(again), again.status) == (str(caught.value), "failed")
    assert again.result.metrics == caught.value.result.metrics


def test_a_controller_may_return_its_levels_as_an_array(tmp_path: Path) -> None:
    spec = _write(
        tmp_path,
        """
        import numpy as np
        class Policy:
            def step(self, obs):
                return np.array([0.25, np.float32(0.5)])
        def make(context):
            return Policy()
        """,
    )
    s = simulate(_short(f"{spec}:make")).series
    assert (s["commanded_left"] == 0.25).all() and (s["commanded_right"] == 0.5).all()


def test_diagnostics_are_recorded_and_a_new_name_later_is_refused(tmp_path: Path) -> None:
    spec = _write(
        tmp_path,
        """
        from friwalk_mj.controllers.interface import BrakeAction
        class Diag:
            def __init__(self):
                self.n = 0
            def step(self, obs):
                self.n += 1
                extra = {"late": 1.0} if self.n > 50 else {}
                return BrakeAction(0.0, 0.0, False, {"ticks": float(self.n), **extra})
        def make(context):
            return Diag()
        """,
    )
    with pytest.raises(RunAborted, match="late"):
        simulate(_short(f"{spec}:make"))


def test_the_example_controller_refuses_a_misspelt_parameter() -> None:
    with pytest.raises(ScenarioError, match=r"takes controller_params.gain only, got \['gian'\]"):
        simulate(scenarios.with_overrides(_short(EXAMPLE), ["controller_params.gian=2"]))
    spelt = simulate(scenarios.with_overrides(_short(EXAMPLE), ["controller_params.gain=2"]))
    assert spelt.metrics["sim_time_s"] == pytest.approx(3.0, abs=0.011)


def test_the_safety_monitor_stays_between_any_controller_and_the_brakes() -> None:
    """A controller that brakes hard while an encoder drops out: the monitor releases."""
    scenario = scenarios.with_overrides(
        _short(EXAMPLE), ["faults.encoder.kind=dropout", "faults.encoder.start=1"]
    )
    s = simulate(scenario).series
    window = (s["t"] > 1.6) & (s["t"] < 2.9)
    assert s["degraded"][window].all()
    assert np.all(s["commanded_left"][window] == 0.0) and np.all(
        s["commanded_right"][window] == 0.0
    )


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("kalman", "controller must be one of paper, bangbang, none"),
        ("no_such_module:make", "does not import"),
        ("json:no_such_factory", "has no 'no_such_factory'"),
        ("json:__name__", "is not callable"),
        ("missing/file.py:make", "does not exist"),
    ],
)
def test_a_controller_name_that_does_not_resolve_says_why(name: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        check_scenario(
            scenarios.with_overrides(scenarios.get("paper-cooperative"), [f"controller={name}"])
        )


def test_as_action_takes_tuples_and_actions() -> None:
    obs = Observation(*(0.0,) * 15)
    assert as_action("x", obs, (0.1, 0.2)) == BrakeAction(0.1, 0.2)
    action = BrakeAction(0.3, 0.4, True, {"a": 1.0})
    assert as_action("x", obs, action) is action


def test_from_the_command_line_in_a_sweep_axis_and_across_two_workers(
    tmp_path: Path, capsys
) -> None:
    out = tmp_path / "run"
    argv = ["run", "paper-cooperative", "--set", f"controller={EXAMPLE}", "--set", "duration=2",
            "--plant", "unicycle", "--out", str(out), "--no-record"]  # fmt: skip
    assert main(argv) == 0
    assert "with controller" in capsys.readouterr().out
    resolved = json.loads((out / "scenario.json").read_text())["scenario"]
    assert resolved["controller"] == EXAMPLE
    spec = SweepSpec(
        scenario="paper-cooperative",
        grid=(("controller", ("paper", "bangbang", EXAMPLE)),),
        seeds=1,
        overrides=("duration=2", "plant=unicycle"),
    )
    one = run_sweep(spec, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(spec, tmp_path / "two", workers=2, progress=False)
    assert one.failed == two.failed == 0
    assert (tmp_path / "one" / "results.csv").read_text() == (
        tmp_path / "two" / "results.csv"
    ).read_text()
    energies = [row["brake_energy_J"] for row in one.rows]
    assert len(set(energies)) == 3  # three controllers, three different runs


def test_the_no_guidance_flag_is_controller_none(tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = ["run", "paper-cooperative", "--no-guidance", "--set", "duration=2", "--plant",
            "unicycle", "--out", str(out), "--no-record"]  # fmt: skip
    assert main(argv) == 0
    assert json.loads((out / "scenario.json").read_text())["scenario"]["controller"] == "none"
    assert json.loads((out / "metrics.json").read_text())["brake_energy_J"] == 0.0


def test_the_example_controller_runs_in_the_league(tmp_path: Path) -> None:
    argv = ["league", "--controllers", f"paper,{EXAMPLE}", "--scenarios", "paper-cooperative",
            "--seeds", "1", "--set", "duration=3", "--set", "plant=unicycle", "--workers", "1",
            "--no-progress", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    table = (tmp_path / "league.md").read_text()
    assert "## paper-cooperative" in table and EXAMPLE in table
    import csv

    with (tmp_path / "league.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == ["paper", EXAMPLE]
    assert all(
        r["status"] == "finished" and math.isfinite(float(r["brake_energy_J"])) for r in rows
    )
