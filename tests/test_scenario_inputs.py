"""Bad scenario input is a clear error that loses nothing, and the ways of changing a scenario
agree: scenario files based on each other, a file's partial ``[path]`` against ``--set``, the
initial pose of a new path, numpy numbers, controller parameters, and listing a scenarios
folder that holds a broken file."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

import friwalk_mj
from friwalk_mj import scenarios
from friwalk_mj.cli import main
from friwalk_mj.scenarios import ScenarioError, with_overrides

SHORT = dict(plant="unicycle", duration=0.1)


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty scenarios folder, registered; the registry is restored afterwards."""
    lab = tmp_path / "lab"
    lab.mkdir()
    monkeypatch.setattr(scenarios, "_folders", [])
    monkeypatch.delenv(scenarios.FOLDERS_VARIABLE, raising=False)
    scenarios.add_folder(lab)
    return lab


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.startswith("friwalk: error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


# ---------------------------------------------------------------------------------------------
# Bases that form a cycle


def test_files_whose_bases_form_a_cycle_are_named(
    folder: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (folder / "a.toml").write_text('base = "b"\nduration = 1.0\n')
    (folder / "b.toml").write_text('base = "a"\n')
    (folder / "c.toml").write_text('base = "c"\n')
    with pytest.raises(scenarios.BaseCycle, match=r"a\.toml -> .*b\.toml -> .*a\.toml"):
        scenarios.get("a")
    with pytest.raises(ScenarioError, match=r"c\.toml: its base is the file itself"):
        scenarios.load(folder / "c.toml")
    assert main(["run", "c", "--out", str(tmp_path / "out")]) == 2
    assert "c.toml: its base is the file itself" in _one_error_line(capsys)
    assert main(["list"]) == 2  # one line per broken file, the built-ins listed
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("friwalk: error: ") for line in lines)
    assert "a.toml -> " in lines[0] and "b.toml -> " in lines[0] and "cycle" in lines[0]
    assert "its base is the file itself" in lines[2] and "paper-cooperative" in out
    assert not (tmp_path / "out").exists()


def test_a_chain_of_bases_without_a_cycle_still_loads(folder: Path) -> None:
    (folder / "first.toml").write_text('base = "paper-cooperative"\nduration = 7\n')
    (folder / "second.toml").write_text('base = "first"\nseed = 3\n')
    (folder / "third.toml").write_text('base = "second"\n')
    third = scenarios.get("third")
    assert third.duration == 7.0 and third.seed == 3
    assert scenarios.get("first").duration == 7.0  # the chain left nothing behind


# ---------------------------------------------------------------------------------------------
# A file's [path] and --set agree


def _same_but_name(a: scenarios.Scenario, b: scenarios.Scenario) -> None:
    assert dataclasses.replace(a, name=b.name, description=b.description) == b


@pytest.mark.parametrize(
    ("text", "assignments"),
    [
        ('base = "hallway-right-angles"\n[path]\ncorner_radius = 0.8', ["path.corner_radius=0.8"]),
        ('base = "s-curve"\n[path]\npieces = [{length = 3.0}]\nheading = 0.3',
         ["path.heading=0.3", 'path.pieces=[{"length": 3}]']),
        ('base = "paper-cooperative"\n[path]\nwaypoints = [[0, 0], [5, 0], [5, 5]]',
         ["path.waypoints=[[0,0],[5,0],[5,5]]"]),
        ('base = "paper-cooperative"\n[path]\nwaypoints = [[20, 20], [30, 20]]',
         ["path.waypoints=[[20,20],[30,20]]"]),
        ('base = "paper-cooperative"\n[path]\nstart = [2.0, 1.0]\npieces = [{length = 3.0}]',
         ["path.start=[2,1]", 'path.pieces=[{"length": 3}]']),
        ('base = "s-curve"\ninitial_pose = [0.5, -0.5, 0.1]\n[path]\nwaypoints = [[0, 0], [9, 0]]',
         ["path.waypoints=[[0,0],[9,0]]", "initial_pose=[0.5,-0.5,0.1]"]),
    ],
)  # fmt: skip
def test_a_files_path_table_changes_the_bases_path_as_set_does(
    tmp_path: Path, text: str, assignments: list[str]
) -> None:
    file = tmp_path / "mine.toml"
    file.write_text(text + "\n")
    base = scenarios.get(text.split('"')[1])
    _same_but_name(scenarios.load(file), with_overrides(base, assignments))


def test_a_new_path_starts_the_walker_on_it_unless_the_pose_is_given() -> None:
    base = scenarios.get("paper-cooperative")
    moved = with_overrides(base, ["path.waypoints=[[20,20],[30,20]]"])
    assert moved.initial_pose == (20.0, 20.0, 0.0)
    north = with_overrides(base, ["path.waypoints=[[1,2],[1,12]]"])
    assert north.initial_pose == pytest.approx((1.0, 2.0, math.pi / 2))
    for order in (1, -1):  # the same list's initial_pose wins, in either order
        given = ["initial_pose=[20,21,0]", "path.waypoints=[[20,20],[30,20]]"][::order]
        assert with_overrides(base, given).initial_pose == (20.0, 21.0, 0.0)
    # Rounding the corners keeps the walker where the base puts it: the path starts there still.
    hallway = scenarios.get("hallway-right-angles")
    assert with_overrides(hallway, ["path.corner_radius=0.8"]).initial_pose == (0.0, -0.3, 0.0)
    # Moving where a path of pieces starts moves the walker with it.
    pieces = with_overrides(base, ['path.pieces=[{"length": 3}]'])
    assert pieces.initial_pose == (0.0, 0.0, 0.0)
    turned = with_overrides(pieces, ["path.heading=0.5", "path.start=[1,1]"])
    assert turned.initial_pose == (1.0, 1.0, 0.5)


def test_set_takes_a_list_as_toml_too_and_says_json_or_toml() -> None:
    base = scenarios.get("paper-cooperative")
    as_toml = with_overrides(base, ["path.pieces=[{length = 3.0}, {length = 1.5, radius = -1}]"])
    as_json = with_overrides(base, ['path.pieces=[{"length": 3.0}, {"length": 1.5, "radius": -1}]'])
    assert as_toml == as_json and len(as_toml.path.pieces) == 2
    with pytest.raises(ScenarioError, match=r"path.pieces wants a JSON list or a TOML array, such"):
        with_overrides(base, ["path.pieces=[{length = 3.0}"])
    with pytest.raises(ScenarioError, match=r'such as \[\{"length": 3.0\}\] \(JSON\)'):
        with_overrides(base, ["path.pieces=[{length = 3.0}\nduration = 3"])  # one value only


# ---------------------------------------------------------------------------------------------
# numpy numbers


def test_numpy_numbers_are_stored_as_python_numbers_and_the_run_is_written(
    tmp_path: Path,
) -> None:
    base = dataclasses.replace(scenarios.get("paper-cooperative"), **SHORT)
    scenario = dataclasses.replace(
        base,
        seed=np.int64(5),
        duration=np.int64(1),
        guidance=dataclasses.replace(base.guidance, T_d=np.float32(0.1)),
        initial_pose=(np.float64(1.0), np.int32(1), np.float32(0.5)),
        controller_params={"gain": np.int64(2), "rate": np.float64(0.5), "on": np.True_},
    )
    assert type(scenario.seed) is int and scenario.seed == 5
    assert type(scenario.duration) is int and scenario.duration == 1  # as duration=1 would be
    assert type(scenario.guidance.T_d) is float and scenario.guidance.T_d == pytest.approx(0.1)
    assert [type(x) for x in scenario.initial_pose] == [float, int, float]
    assert scenario.controller_params == {"gain": 2, "rate": 0.5, "on": True}
    assert [type(v) for v in scenario.controller_params.values()] == [int, float, bool]
    scenario = dataclasses.replace(scenario, duration=0.1)
    friwalk_mj.run(scenario, tmp_path / "run", record=False)
    saved = json.loads((tmp_path / "run" / "scenario.json").read_text())["scenario"]
    assert saved["seed"] == 5 and saved["guidance"]["T_d"] == pytest.approx(0.1)
    assert scenarios.load(tmp_path / "run") == scenario


# ---------------------------------------------------------------------------------------------
# controller_params


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "1e400"])
def test_controller_params_must_be_finite(
    text: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    argv = ["run", "paper-cooperative", "--set", f"controller_params.gain={text}"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    assert "controller_params.gain must be a finite number" in _one_error_line(capsys)
    assert not (tmp_path / "out").exists()
    file = tmp_path / "mine.toml"
    file.write_text(f'base = "paper-cooperative"\n[controller_params]\ngain = {text}\n')
    with pytest.raises(
        ScenarioError, match=r"mine\.toml: controller_params.gain must be a finite number"
    ):
        scenarios.load(file)
    base = scenarios.get("paper-cooperative")
    with pytest.raises(ScenarioError, match=r"controller_params\.gain must be a finite number"):
        dataclasses.replace(base, controller_params={"gain": float(text)})


@pytest.mark.parametrize("key", ["controller_params.gains", "person.params.gains"])
def test_a_free_parameter_is_no_list_from_set_as_from_a_file(key: str) -> None:
    """A list from --set was taken for the text '[1,2]'; a scenario file's list is refused."""
    with pytest.raises(ScenarioError, match=r"=\[1,2\]: a parameter takes a number, text or"):
        with_overrides(scenarios.get("paper-cooperative"), [f"{key}=[1,2]"])


def test_a_run_folder_with_controller_params_runs_again(tmp_path: Path) -> None:
    argv = ["run", "paper-cooperative", "--plant", "unicycle", "--set", "duration=0.1"]
    argv += ["--set", "controller_params.gain=2.5", "--set", "controller_params.mode=fast"]
    assert main([*argv, "--no-record", "--out", str(tmp_path / "a")]) == 0
    assert main(["run", str(tmp_path / "a"), "--no-record", "--out", str(tmp_path / "b")]) == 0
    assert scenarios.load(tmp_path / "b").controller_params == {"gain": 2.5, "mode": "fast"}


# ---------------------------------------------------------------------------------------------
# One statement of what is allowed


@pytest.mark.parametrize(
    ("key", "values", "allowed"),
    [
        ("duration", ["-1", "0", "86401", "nan", "inf"], "duration must be > 0 and at most 86400 s"),
        ("goal_tolerance", ["-1", "0", "11"], "goal_tolerance must be > 0 and at most 10 m"),
        ("path.pieces", ['[{"length": 0}]', '[{"length": -1}]', '[{"length": 1e6}]'],
         "path.pieces.length must be > 0 and at most 100000 m"),
    ],
)  # fmt: skip
def test_a_range_is_stated_the_same_for_every_value_outside_it(
    key: str, values: list[str], allowed: str
) -> None:
    base = scenarios.get("paper-cooperative")
    for value in values:
        with pytest.raises(ScenarioError, match=allowed) as caught:
            with_overrides(base, [f"{key}={value}"])
        assert "lie in" not in str(caught.value) and "finite" not in str(caught.value)


# ---------------------------------------------------------------------------------------------
# Listing a folder that holds a broken file


def test_entries_list_the_good_files_and_say_why_a_file_is_broken(folder: Path) -> None:
    (folder / "broken.toml").write_text('base = "paper-cooperative"\nduration = \n')
    (folder / "good.toml").write_text('base = "paper-cooperative"\ndescription = "ours"\n')
    (folder / "typo.toml").write_text('base = "paper-cooperative"\n[guidence]\nT_d = 0.1\n')
    listed = {entry.name: entry for entry in scenarios.entries()}
    assert [entry.name for entry in scenarios.entries()] == scenarios.names()
    assert listed["good"] == scenarios.Entry("good", "ours", folder / "good.toml")
    assert listed["paper-cooperative"].source is None and listed["paper-cooperative"].error is None
    assert listed["broken"].description == "" and listed["broken"].source == folder / "broken.toml"
    assert listed["broken"].error.startswith(f"{folder / 'broken.toml'}: not valid TOML")
    assert "unknown key 'guidence'" in listed["typo"].error
    assert scenarios.get("good").description == "ours"


def test_list_shows_the_good_files_and_names_the_broken_one(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (folder / "broken.toml").write_text('base = "paper-cooperative"\nduration = \n')
    (folder / "good.toml").write_text('base = "paper-cooperative"\ndescription = "ours"\n')
    assert main(["list"]) == 2
    out, err = capsys.readouterr()
    assert "good" in out and "ours" in out and "paper-cooperative" in out
    assert err.startswith("friwalk: error: ") and "broken.toml: not valid TOML" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_file_registered_under_its_file_name_runs_as_the_registered_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "fig8.toml").write_text(
        'name = "figure-eight"\nbase = "paper-cooperative"\nduration = 0.3\nplant = "unicycle"\n'
    )
    monkeypatch.setattr(scenarios, "_folders", [])
    monkeypatch.setenv(scenarios.FOLDERS_VARIABLE, str(lab))
    for changes, verdict in (([], "the registered scenario"), (["--set", "duration=0.2"], "not")):
        out = tmp_path / f"run{len(changes)}"
        assert main(["run", "fig8", *changes, "--no-record", "--out", str(out)]) == 0
        assert (
            f"figure-eight (from fig8{', changed: duration=0.2' if changes else ''}; {verdict}"
            in (capsys.readouterr().out)
        )
        origin = json.loads((out / "scenario.json").read_text())["origin"]
        assert origin["is_registered_scenario"] == (not changes)
