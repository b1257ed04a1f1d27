"""Every user script in examples/ runs as a user would run it (shortened where it is long)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import friwalk_mj
from friwalk_mj import scenarios

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FRIWALK = [sys.executable, "-m", "friwalk_mj.cli"]

# The walker's footprint about the rear-axle mid-point (models/friwalk.xml): the rear tyres'
# outer faces 0.27 m to each side, the front casters' edge 0.66 m ahead.
HALF_WIDTH, FRONT = 0.27, 0.66
STUDY_FILES = (
    "drifting-older-adults",
    "corner-cutting-rollator-users",
    "uncooperative-older-adults",
)
CORRIDOR_HALF_WIDTH = 1.0


def _run(args: list[str], cwd: Path) -> str:
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    return done.stdout


def test_every_example_is_tested_here() -> None:
    tested = {
        "u_turn_corridor.toml",
        "headless_scenario.py",
        "plot_run.py",
        "sweep_scenario_file.py",
        "my_controller.py",  # run by tests/test_controllers.py and tests/test_sweep.py
        "my_person.py",
        "train_brake_policy.py",  # run by tests/test_envs.py
        "train_sb3.py",  # needs Stable-Baselines3, which is not a dependency: not run
    }
    present = {p.name for p in EXAMPLES.iterdir() if p.suffix in (".py", ".toml")}
    assert present == tested
    study = {p.name for p in (EXAMPLES / "user_study").glob("*.toml")}
    assert study == {f"{name}.toml" for name in STUDY_FILES}


def test_u_turn_stays_inside_the_2_m_corridor(tmp_path: Path) -> None:
    """The walker's four footprint corners stay between the walls all the way round."""
    out = tmp_path / "u-turn"
    printed = _run([*FRIWALK, "run", str(EXAMPLES / "u_turn_corridor.toml"), "--out", str(out)],
                   tmp_path)  # fmt: skip
    assert "u_turn_corridor (from " in printed and "not a registered scenario" in printed
    run = friwalk_mj.load_run(out)
    assert run.metrics["status"] == "finished" and run.metrics["completed"]
    s = run.series
    corners = [(FRONT, HALF_WIDTH), (FRONT, -HALF_WIDTH), (0.0, HALF_WIDTH), (0.0, -HALF_WIDTH)]
    for ahead, left in corners:
        y = s["y"] + ahead * np.sin(s["theta"]) + left * np.cos(s["theta"])
        assert np.max(np.abs(y)) < CORRIDOR_HALF_WIDTH, (ahead, left, np.max(np.abs(y)))
    # It did turn round: it ends heading back along -x on the other side of the corridor.
    assert abs(abs(s["theta"][-1]) - math.pi) < 0.3 and s["y"][-1] > 0.2


def test_headless_script_builds_and_runs_its_own_scenario(tmp_path: Path) -> None:
    out = tmp_path / "eight"
    printed = _run(
        [sys.executable, str(EXAMPLES / "headless_scenario.py"), "--out", str(out),
         "--duration", "6"],
        tmp_path,
    )  # fmt: skip
    assert "figure-eight: completed=False in 6.0 s simulated" in printed
    run = friwalk_mj.load_run(out)
    assert run.scenario.brake.kind == "friction" and len(run.scenario.path.pieces) == 2
    assert len(run.series["t"]) == 600


def test_plot_script_draws_brake_levels_and_lateral_error(tmp_path: Path) -> None:
    out = tmp_path / "run"
    _run([*FRIWALK, "run", "paper-cooperative", "--set", "duration=3", "--out", str(out)],
         tmp_path)  # fmt: skip
    printed = _run([sys.executable, str(EXAMPLES / "plot_run.py"), str(out)], tmp_path)
    png = out / "brakes.png"
    assert "300 ticks from timeseries.parquet" in printed
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_script_sweeps_the_scenario_file(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    printed = _run(
        [sys.executable, str(EXAMPLES / "sweep_scenario_file.py"), "--out", str(out),
         "--seeds", "1", "--duration", "4", "--workers", "1"],
        tmp_path,
    )  # fmt: skip
    assert "3 of 3 runs finished" in printed
    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["base_scenario"] == json.loads(
        json.dumps(scenarios.to_dict(scenarios.load(EXAMPLES / "u_turn_corridor.toml")))
    )
    assert {r["overrides"][1] for r in sweep["runs"]} == {
        f"guidance.T_d={v}" for v in ("0.005", "0.02", "0.08")
    }


@pytest.mark.parametrize("name", ["u_turn_corridor.toml"])
def test_example_scenario_files_show_as_they_load(name: str, tmp_path: Path) -> None:
    shown = _run([*FRIWALK, "show", str(EXAMPLES / name)], tmp_path)
    (tmp_path / "copy.toml").write_text(shown)
    assert scenarios.load(tmp_path / "copy.toml") == scenarios.load(EXAMPLES / name)


def test_the_user_study_runs_and_reports_its_people(tmp_path: Path) -> None:
    """The study's league command as the study README gives it, one person and 3 s each."""
    names = ["older-adults-paper-path", "rollator-users-hallway", *STUDY_FILES]
    out = tmp_path / "study"
    printed = _run(
        [*FRIWALK, "league", "--scenarios-dir", str(EXAMPLES / "user_study"), "--scenarios",
         ",".join(names), "--controllers", "paper,none", "--seeds", "1", "--workers", "2",
         "--set", "duration=3", "--no-progress", "--out", str(out)],
        tmp_path,
    )  # fmt: skip
    assert "10 runs" in printed and "0 failed" in printed and "cohort.md" in printed
    report = (out / "cohort.md").read_text()
    for name in names:
        assert f"| {name} | " in report
    assert (out / "cohort.png").stat().st_size > 10_000
    readme = (EXAMPLES / "user_study" / "README.md").read_text()
    assert all(name in readme for name in names)


def test_my_person_walks_from_the_command_line_python_and_a_sweep_on_two_workers(
    tmp_path: Path,
) -> None:
    person = f"person.kind={EXAMPLES / 'my_person.py'}:make"
    short = ["--set", person, "--set", "plant=unicycle", "--set", "duration=40"]
    out = tmp_path / "run"
    _run([*FRIWALK, "run", "paper-cooperative", *short, "--no-record", "--out", str(out)], tmp_path)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] and metrics["mean_abs_lateral_error_m"] < 0.3
    # From Python, the same scenario is the same run.
    scenario = scenarios.with_overrides(scenarios.get("paper-cooperative"), short[1::2])
    assert scenario.person.kind == f"{EXAMPLES / 'my_person.py'}:make"
    again = friwalk_mj.run(scenario, tmp_path / "python", record=False)
    assert again.metrics["brake_energy_J"] == metrics["brake_energy_J"]
    # A sweep over its own parameter, on two worker processes and batched, alike.
    grid = ["--grid", "person.params.lookahead=0.5,2.0", "--seeds", "2"]
    tables = []
    for extra in (["--workers", "2"], ["--workers", "1", "--batch", "4"]):
        folder = tmp_path / f"sweep{len(tables)}"
        _run([*FRIWALK, "sweep", "paper-cooperative", *short, *grid, *extra, "--out",
              str(folder)], tmp_path)  # fmt: skip
        tables.append((folder / "results.csv").read_text())
    assert tables[0] == tables[1] and tables[0].count("finished") == 4
    # A misspelt parameter is an error before anything runs.
    bad = subprocess.run(
        [*FRIWALK, "run", "paper-cooperative", *short, "--set", "person.params.lookahed=2",
         "--out", str(tmp_path / "bad")],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert bad.returncode == 2 and "['lookahed']" in bad.stderr
    assert not (tmp_path / "bad").exists()
