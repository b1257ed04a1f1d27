"""friwalk league: every controller on the same scenarios and seeds, tables and figure, resume."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from friwalk_mj.league import (
    LeagueSpec,
    expand_league,
    render_markdown,
    run_league,
    split_names,
)
from friwalk_mj.metrics import compute_metrics
from friwalk_mj.records import SERIES_KEYS
from friwalk_mj.sweep import SweepError

SHORT = ("duration=3", "plant=unicycle")


def test_league_runs_every_controller_on_the_same_seeds_and_resumes(tmp_path: Path) -> None:
    spec = LeagueSpec(
        controllers=("paper", "bangbang"),
        scenarios=("paper-cooperative", "lazy-person"),
        seeds=2,
        overrides=SHORT,
    )
    result = run_league(spec, tmp_path, workers=1, progress=False)
    assert result.ran == 8 and result.failed == 0
    with (tmp_path / "league.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["scenario"], r["controller"], r["seed_index"]) for r in rows] == [
        (s, c, str(i)) for s in spec.scenarios for c in spec.controllers for i in range(2)
    ]
    # Common random numbers: seed index i has the same seed for every controller and scenario.
    seeds = {(r["seed_index"], r["seed"]) for r in rows}
    assert len(seeds) == 2
    table = (tmp_path / "league.md").read_text()
    assert table.count("| metric | paper | bangbang |") == 2
    assert "| time in the tunnel |" in table and "| completed | 0 / 2 | 0 / 2 |" in table
    assert "| mean \\|l\\| on the path [m] |" in table  # a bar in a label is escaped
    for block in table.split("\n\n"):  # every row of a table has its header's cells
        rows = [line for line in block.splitlines() if line.startswith("|")]
        assert len({len(re.split(r"(?<!\\)\|", row)) for row in rows}) <= 1, block
    assert (tmp_path / "league.png").stat().st_size > 10_000
    again = run_league(spec, tmp_path, workers=1, progress=False)
    assert again.ran == 0 and again.skipped == 8


def test_league_refuses_what_it_cannot_run() -> None:
    with pytest.raises(SweepError, match="twice"):
        expand_league(LeagueSpec(controllers=("paper", "paper"), scenarios=("paper-cooperative",)))
    with pytest.raises(SweepError, match="at least one controller"):
        expand_league(LeagueSpec(controllers=()))
    with pytest.raises(ValueError, match="unknown scenario"):
        expand_league(LeagueSpec(scenarios=("nope",), overrides=SHORT))
    with pytest.raises(ValueError, match="controller must be one of"):
        expand_league(LeagueSpec(controllers=("kalman",), scenarios=("paper-cooperative",)))


def test_an_empty_name_in_a_list_is_refused_not_dropped() -> None:
    """Before, ``--controllers paper,,none`` ran a league of paper and none without a word."""
    assert split_names("paper, bangbang,none", "--controllers") == ("paper", "bangbang", "none")
    for text, entry in (("paper,,none", "entry 2 of 3"), ("paper,", "entry 2 of 2")):
        with pytest.raises(
            SweepError, match=f"--controllers '{text}' has an empty name \\({entry}"
        ):
            split_names(text, "--controllers")
    with pytest.raises(SweepError, match="--scenarios wants at least one name"):
        split_names(" ", "--scenarios")
    with pytest.raises(SweepError, match="--controllers has an empty name \\(entry 2 of 3"):
        expand_league(LeagueSpec(controllers=("paper", "", "none"), overrides=SHORT))
    with pytest.raises(SweepError, match="--scenarios has an empty name"):
        expand_league(LeagueSpec(scenarios=("paper-cooperative", " "), overrides=SHORT))


def test_the_command_refuses_an_empty_controller_name(tmp_path, capsys) -> None:
    from friwalk_mj.cli import main

    out = tmp_path / "league"
    assert main(["league", "--controllers", "paper,,none", "--out", str(out)]) == 2
    assert "--controllers 'paper,,none' has an empty name" in capsys.readouterr().err
    assert not out.exists()


def test_the_tables_show_quartiles_per_controller() -> None:
    rows = [
        {
            "status": "finished",
            "scenario": "a",
            "controller": c,
            "completed": True,
            "brake_energy_J": e,
        }
        for c, values in (("p", [1.0, 2.0, 3.0]), ("q", [10.0, 10.0, 10.0]))
        for e in values
    ]
    table = render_markdown(LeagueSpec(controllers=("p", "q"), scenarios=("a",), seeds=3), rows)
    assert "| brake energy [J] | 2 [1.5, 2.5] | 10 [10, 10] |" in table
    assert "| completed | 3 / 3 | 3 / 3 |" in table


def test_the_league_metrics_have_their_definitions() -> None:
    """On the path from the first tick within 0.5 m; in the tunnel when V <= T_d."""
    n = 100
    series = {key: np.zeros(n) for key in SERIES_KEYS}
    series["t"] = 0.01 * np.arange(n)
    series["l"] = np.linspace(1.0, 0.0, n)  # reaches 0.5 m at tick 50 (l = 0.4949...)
    series["V"] = np.where(np.arange(n) < 30, 1.0, 0.1)
    m = compute_metrics(series, 0.01, T_d=0.5, completion_time=None, wall_time=1.0)
    k0 = int(np.argmax(np.abs(series["l"]) <= 0.5))
    assert m["on_path_from_s"] == pytest.approx(series["t"][k0])
    assert m["mean_abs_lateral_error_on_path_m"] == pytest.approx(np.abs(series["l"][k0:]).mean())
    assert m["tunnel_fraction"] == pytest.approx(0.7)
    never = compute_metrics({**series, "l": np.ones(n)}, 0.01, 0.5, None, 1.0)
    assert never["on_path_from_s"] is None and never["mean_abs_lateral_error_on_path_m"] is None


def test_league_folder_is_locked_keeps_its_definition_and_refuses_too_many_runs(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    import fcntl

    from friwalk_mj import league
    from friwalk_mj.cli import main

    argv = ["league", "--controllers", "paper,none", "--scenarios", "paper-cooperative"]
    argv += ["--seeds", "1", "--set", "duration=2", "--set", "plant=unicycle", "--workers", "1"]
    argv += ["--no-progress", "--out", str(tmp_path)]
    assert main(argv) == 0
    capsys.readouterr()
    table = (tmp_path / "league.md").read_bytes()

    def refused(*extra: str) -> str:
        assert main([*argv, *extra]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("friwalk: error: ")
        return lines[0]

    assert "holds another league" in refused("--seeds", "2") and "seeds" in refused("--seeds", "2")
    assert "controllers" in refused("--controllers", "paper,bangbang")
    assert (tmp_path / "league.md").read_bytes() == table
    with open(tmp_path / ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert "in use by another league" in refused()
    assert main([*argv, "--seeds", "2", "--overwrite", "--batch", "2"]) == 0
    manifest = json.loads((tmp_path / "league.json").read_text())
    definition = manifest["definition"]
    assert definition["seeds"] == 2 and (manifest["workers"], manifest["batch"]) == (1, 2)
    assert set(definition["base_scenarios"]) == {"paper-cooperative"}

    def no_listing(*args: object, **kwargs: object) -> None:
        raise AssertionError("the run list is being built")

    monkeypatch.setattr(league, "expand", no_listing)
    with pytest.raises(SweepError, match="at most 1000000"):
        expand_league(LeagueSpec(seeds=100_000_000_000))
