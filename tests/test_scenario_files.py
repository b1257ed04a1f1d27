"""Scenario files (TOML), paths given piece by piece, `friwalk show`, re-running a run folder,
scenario folders, and the printed name of a scenario that is not the registered one."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import pytest

from friwalk_mj import scenarios
from friwalk_mj.cli import main
from friwalk_mj.models import SCENE_XML
from friwalk_mj.runner import run
from friwalk_mj.scenarios import PathPiece, PathSpec, ScenarioError

VOLATILE = ("wall_time_s", "realtime_factor")


def _metrics(folder: Path) -> dict:
    data = json.loads((folder / "metrics.json").read_text())
    return {k: v for k, v in data.items() if k not in VOLATILE}


def _write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    file = tmp_path / name
    file.write_text(text)
    return file


# ---------------------------------------------------------------------------------------------
# Reading TOML


def test_a_file_with_a_base_changes_only_what_it_names(tmp_path: Path) -> None:
    file = _write(
        tmp_path,
        'base = "paper-cooperative"\nduration = 30\n\n[guidance]\nT_d = 0.02\n\n'
        "[guidance.gains]\nk3 = 2.0\n\n[person]\nsteady_force = 6\n",
    )
    base = scenarios.get("paper-cooperative")
    loaded = scenarios.load(file)
    assert loaded.name == "mine"  # the file's stem: it is not paper-cooperative any more
    assert loaded.duration == 30.0 and isinstance(loaded.duration, float)
    assert loaded.guidance.T_d == 0.02 and loaded.guidance.gains.k3 == 2.0
    assert loaded.guidance.gains.k4 == base.guidance.gains.k4
    assert loaded.person.steady_force == 6.0 and loaded.person.kind == base.person.kind
    assert loaded.path == base.path and loaded.initial_pose == base.initial_pose
    expected = dataclasses.replace(
        base,
        name="mine",
        description=loaded.description,
        duration=30.0,
        guidance=scenarios.with_overrides(
            base, ["guidance.T_d=0.02", "guidance.gains.k3=2"]
        ).guidance,
        person=dataclasses.replace(base.person, steady_force=6.0),
    )
    assert loaded == expected


def test_a_file_without_base_needs_a_path_and_starts_on_it(tmp_path: Path) -> None:
    file = _write(tmp_path, "[path]\nwaypoints = [[1, 2], [1, 12]]\n", "straight north.toml")
    loaded = scenarios.load(file)
    assert loaded.name == "straight-north"
    assert loaded.initial_pose == pytest.approx((1.0, 2.0, math.pi / 2))
    assert loaded.guidance == scenarios.get("paper-cooperative").guidance  # the defaults
    with pytest.raises(ScenarioError, match=r"empty\.toml: a scenario file needs \[path\]"):
        scenarios.load(_write(tmp_path, "duration = 3\n", "empty.toml"))


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('base = "nope"', r"base: unknown scenario 'nope'; choose one of: paper-cooperative"),
        ("bse = 'paper-cooperative'", r"unknown key 'bse'; base, name, .* exist at the top"),
        ('base = "paper-cooperative"\n[guidance]\nTd = 1', r"unknown key 'guidance.Td'; T_d, "),
        ('base = "paper-cooperative"\nduration = "long"', r"duration wants a number, got 'long'"),
        ('base = "paper-cooperative"\nseed = 1.5', r"seed wants an integer, got 1.5"),
        ('base = "paper-cooperative"\nduration = -3', r"duration"),
        ('base = "paper-cooperative"\n[guidance]\nT_d = -1', r"guidance.T_d"),
        ('base = "paper-cooperative"\nplant = "bullet"', r"plant must be one of mujoco, unicycle"),
        ('base = "paper-cooperative"\nguidance = 3', r"guidance wants a table of its fields"),
        ("base = [", r"not valid TOML"),
        ('base = "paper-cooperative"\n[path]\npieces = [{length = 2, radius = 1, curvature = 1}]',
         r"curvature or its radius, not both"),
        ('base = "paper-cooperative"\n[path]\npieces = [{length = 20, curvature = 1}]',
         r"more than a full circle"),
        ('base = "paper-cooperative"\n[path]\npieces = [{lenght = 2}]', r"unknown key 'path.pieces\[0\].lenght'"),
    ],
)  # fmt: skip
def test_file_errors_name_the_file_and_the_key_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, expected: str
) -> None:
    file = _write(tmp_path, text + "\n", "bad.toml")
    with pytest.raises(ScenarioError, match=expected):
        scenarios.load(file)
    assert main(["run", str(file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"friwalk: error: {file}: ") and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_missing_file_or_unknown_source_says_what_is_allowed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: cannot read it" in capsys.readouterr().err
    assert main(["show", "no-such-scenario"]) == 2
    err = capsys.readouterr().err
    assert "not a registered name (paper-cooperative" in err and ".toml scenario file" in err


def test_set_applies_on_top_of_the_file(tmp_path: Path) -> None:
    file = _write(tmp_path, 'base = "paper-cooperative"\nduration = 30\n')
    out = tmp_path / "run"
    args = ["run", str(file), "--plant", "unicycle", "--set", "duration=1.5", "--out", str(out)]
    assert main([*args, "--no-record"]) == 0
    saved = json.loads((out / "scenario.json").read_text())
    assert saved["scenario"]["duration"] == 1.5 and saved["scenario"]["plant"] == "unicycle"
    assert saved["origin"]["given"] == str(file)
    assert saved["origin"]["changes"] == ["duration=1.5", "plant=unicycle"]


# ---------------------------------------------------------------------------------------------
# Paths given piece by piece


def test_pieces_make_a_u_turn_that_waypoints_cannot() -> None:
    radius = 0.45
    spec = PathSpec(
        start=(0.0, -radius),
        pieces=(PathPiece(5.0), PathPiece(math.pi * radius, radius=radius), PathPiece(5.0)),
    )
    path = spec.build()
    assert path.length == pytest.approx(10.0 + math.pi * radius)
    assert path.end == pytest.approx((0.0, radius), abs=1e-12)
    assert path.heading(path.length) == pytest.approx(math.pi)
    assert path.curvature(6.0) == pytest.approx(1.0 / radius)
    # Curvature and signed radius are the same piece; a right turn has a negative radius.
    right = PathSpec(pieces=(PathPiece(1.0, radius=-2.0),)).build()
    assert right.curvature(0.5) == pytest.approx(-0.5)
    assert PathSpec(pieces=(PathPiece(1.0, curvature=-0.5),)).build().end == pytest.approx(
        right.end
    )
    with pytest.raises(ScenarioError, match=r"waypoints .* or pieces .*not both"):
        PathSpec(waypoints=((0, 0), (1, 0)), pieces=(PathPiece(1.0),))
    with pytest.raises(ScenarioError, match="not neither"):
        PathSpec()


def test_set_switches_a_path_from_waypoints_to_pieces_and_back() -> None:
    base = scenarios.get("paper-cooperative")
    curved = scenarios.with_overrides(
        base, ['path.pieces=[{"length": 3}, {"length": 1.5, "radius": -1}]']
    )
    assert curved.path.waypoints == () and len(curved.path.pieces) == 2
    assert curved.path.pieces[1] == PathPiece(1.5, radius=-1.0)
    back = scenarios.with_overrides(curved, ["path.waypoints=[[0,0],[4,0]]"])
    assert back.path.pieces == () and back.path.waypoints == ((0.0, 0.0), (4.0, 0.0))
    with pytest.raises(ScenarioError, match=r"path.pieces\[0\] wants a table"):
        scenarios.with_overrides(base, ["path.pieces=[3]"])


def test_a_field_of_the_other_path_form_is_refused_not_ignored(tmp_path: Path) -> None:
    waypoints = scenarios.get("paper-cooperative")  # a waypoints path
    for key in ("path.heading=0.3", "path.start=[1,2]"):
        with pytest.raises(ScenarioError, match="place a path given by pieces"):
            scenarios.with_overrides(waypoints, [key])
    file = _write(tmp_path, 'base = "paper-cooperative"\n[path]\nheading = 0.3\n', "h.toml")
    with pytest.raises(ScenarioError, match="place a path given by pieces"):
        scenarios.load(file)
    pieces = scenarios.with_overrides(waypoints, ['path.pieces=[{"length": 3}]'])
    assert pieces.path.corner_radius == 1.0  # the waypoints' 1.5 went with them
    with pytest.raises(ScenarioError, match=r"corner_radius .* rounds the corners"):
        scenarios.with_overrides(pieces, ["path.corner_radius=0.5"])
    # Switching back clears the pieces' start and heading; --set takes the path's keys in any
    # order, as a file's [path] table does.
    placed = scenarios.with_overrides(pieces, ["path.heading=0.5", "path.start=[1,1]"])
    back = scenarios.with_overrides(placed, ["path.waypoints=[[0,0],[4,0]]"])
    assert (back.path.start, back.path.heading) == ((0.0, 0.0), 0.0)
    either = scenarios.with_overrides(
        waypoints, ["path.start=[2,1]", 'path.pieces=[{"length": 3}]']
    )
    assert either.path.start == (2.0, 1.0) and either.initial_pose == (2.0, 1.0, 0.0)


# ---------------------------------------------------------------------------------------------
# friwalk show


@pytest.mark.parametrize("name", scenarios.names())
def test_show_prints_a_file_that_loads_as_the_same_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    assert main(["show", name]) == 0
    file = _write(tmp_path, capsys.readouterr().out, "shown.toml")
    assert scenarios.load(file) == scenarios.get(name)
    assert main(["show", name, "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == json.loads(json.dumps(scenarios.to_dict(scenarios.get(name))))


def test_show_of_a_file_and_of_its_name_run_to_the_same_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    changes = ["--set", "duration=3"]
    assert main(["show", "s-curve", *changes]) == 0
    file = _write(tmp_path, capsys.readouterr().out, "s-curve-copy.toml")
    assert main(["run", "s-curve", *changes, "--no-record", "--out", str(tmp_path / "a")]) == 0
    assert main(["run", str(file), "--no-record", "--out", str(tmp_path / "b")]) == 0
    assert _metrics(tmp_path / "a") == _metrics(tmp_path / "b")
    out = capsys.readouterr().out
    assert "s-curve (changed: duration=3; not the registered scenario)" in out
    assert "s-curve (from " in out and "s-curve-copy.toml; not the registered scenario)" in out


# ---------------------------------------------------------------------------------------------
# Re-running a run


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
def test_a_run_folder_runs_again_to_identical_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], plant: str
) -> None:
    first, second, third = tmp_path / "first", tmp_path / "second", tmp_path / "third"
    changes = ["--set", "duration=4", "--set", "seed=12345", "--plant", plant, "--no-record"]
    assert main(["run", "noisy-localisation", *changes, "--out", str(first)]) == 0
    assert main(["run", str(first / "scenario.json"), "--no-record", "--out", str(second)]) == 0
    assert main(["run", str(first), "--no-record", "--out", str(third)]) == 0
    assert _metrics(first) == _metrics(second) == _metrics(third)
    assert scenarios.load(second).seed == 12345
    assert "Traceback" not in capsys.readouterr().err


def test_other_package_versions_warn_but_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = dataclasses.replace(scenarios.get("paper-cooperative"), plant="unicycle", duration=1)
    run(scenario, tmp_path / "old", record=False)
    saved = json.loads((tmp_path / "old" / "scenario.json").read_text())
    saved["versions"]["mujoco"] = "3.0.0"
    (tmp_path / "old" / "scenario.json").write_text(json.dumps(saved))
    with pytest.warns(scenarios.VersionMismatch, match=r"mujoco 3\.0\.0 -> "):
        assert scenarios.load(tmp_path / "old") == scenario
    assert main(["run", str(tmp_path / "old"), "--no-record", "--out", str(tmp_path / "new")]) == 0
    err = capsys.readouterr().err
    assert err.startswith("friwalk: warning: ") and "mujoco 3.0.0 -> " in err


def test_a_broken_scenario_json_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "scenario.json").write_text('{"scenario": {"name": "x", "duration": "soon"}}')
    assert main(["run", str(tmp_path)]) == 2
    assert "scenario.json: " in capsys.readouterr().err
    (tmp_path / "scenario.json").write_text("[1, 2")
    assert main(["run", str(tmp_path / "scenario.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Relative file paths: from the scenario file's folder, kept absolute


CONTROLLER = (
    "def make(context):\n    return Steady()\nclass Steady:\n    def step(self, obs):\n"
    "        return (0.3, 0.0)\n"
)


def _model_copy(folder: Path) -> None:
    """The packaged walker's MJCF copied into ``folder`` (a user's own model)."""
    folder.mkdir(parents=True)
    for name in (SCENE_XML.name, "friwalk.xml"):
        shutil.copy(SCENE_XML.parent / name, folder / name)


def test_relative_paths_in_a_file_are_taken_from_its_folder_and_its_run_runs_anywhere(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    lab, elsewhere = tmp_path / "lab", tmp_path / "elsewhere"
    _model_copy(lab / "mymodel")
    elsewhere.mkdir()
    (lab / "pctrl.py").write_text(CONTROLLER)
    file = _write(
        lab,
        'base = "paper-cooperative"\ncontroller = "pctrl.py:make"\nduration = 1\n'
        'plant = "unicycle"\n\n[walker]\nmodel = "mymodel/scene.xml"\n',
        "sharp.toml",
    )
    monkeypatch.chdir(tmp_path)  # neither path is there: both are beside the file
    assert main(["run", "lab/sharp.toml", "--no-record", "--out", "runs/sharp"]) == 0
    saved = json.loads((tmp_path / "runs" / "sharp" / "scenario.json").read_text())["scenario"]
    assert saved["controller"] == f"{lab / 'pctrl.py'}:make"
    assert saved["walker"]["model"] == str(lab / "mymodel" / "scene.xml")
    assert (
        json.loads((tmp_path / "runs" / "sharp" / "metrics.json").read_text())["brake_energy_J"]
        > 0.0
    )  # the file's controller braked
    # The run folder runs again from another folder; the file shows and loads back from there.
    monkeypatch.chdir(elsewhere)
    assert main(["run", "../runs/sharp", "--no-record", "--out", "again"]) == 0
    assert _metrics(tmp_path / "runs" / "sharp") == _metrics(elsewhere / "again")
    capsys.readouterr()
    assert main(["show", str(file)]) == 0
    shown = _write(elsewhere, capsys.readouterr().out, "shown.toml")
    assert f'controller = "{lab / "pctrl.py"}:make"' in shown.read_text()
    assert scenarios.load(shown) == scenarios.load(file)
    # A missing file's error says where it was looked for.
    _write(lab, 'base = "paper-cooperative"\ncontroller = "gone.py:make"\n', "gone.toml")
    _write(lab, 'base = "paper-cooperative"\n[walker]\nmodel = "gone.xml"\n', "nomodel.toml")
    assert main(["run", str(lab / "gone.toml")]) == 2
    assert f"controller file '{lab / 'gone.py'}' does not exist" in capsys.readouterr().err
    assert main(["show", str(lab / "nomodel.toml")]) == 2
    assert f"no MJCF file '{lab / 'gone.xml'}'" in capsys.readouterr().err


def test_each_file_of_a_base_chain_takes_its_paths_from_its_own_folder(
    lab: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A base's controller from the base's folder, the file's model from the file's; --set and
    Python from the current folder; module and built-in names as they are."""
    (lab / "pctrl.py").write_text(CONTROLLER)
    _write(lab, 'base = "paper-cooperative"\ncontroller = "pctrl.py:make"\n', "steady.toml")
    other = tmp_path / "other"
    _model_copy(other / "mymodel")
    _write(other, 'base = "steady"\n[walker]\nmodel = "mymodel/scene.xml"\n', "c.toml")
    scenarios.add_folder(lab)
    monkeypatch.chdir(tmp_path)
    loaded = scenarios.load("other/c.toml")
    assert loaded.controller == f"{lab / 'pctrl.py'}:make"
    assert loaded.walker.model == str(other / "mymodel" / "scene.xml")
    _model_copy(tmp_path / "cwd-model")
    changed = scenarios.with_overrides(loaded, ["walker.model=cwd-model/scene.xml"])
    assert changed.walker.model == str(tmp_path / "cwd-model" / "scene.xml")
    for name in ("json:dumps", "bangbang", "friwalk_mj.controllers.interface:Released"):
        _write(other, f'base = "steady"\ncontroller = "{name}"\n', "named.toml")
        assert scenarios.load(other / "named.toml").controller == name
    _write(other, 'base = "steady"\n[walker]\nmodel = "friwalk"\n', "packaged.toml")
    assert scenarios.load(other / "packaged.toml").walker.model == "friwalk"


# ---------------------------------------------------------------------------------------------
# Scenario folders


@pytest.fixture
def lab(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A lab folder of two scenario files; the registry is restored afterwards."""
    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "corridor.toml").write_text(
        'base = "paper-cooperative"\ndescription = "our corridor"\nduration = 2\nplant = "unicycle"\n'
    )
    (folder / "loop.toml").write_text(
        'description = "a circle"\nduration = 2\nplant = "unicycle"\n'
        "[path]\npieces = [{length = 6.2831853, radius = 1}]\n"
    )
    monkeypatch.setattr(scenarios, "_folders", [])
    monkeypatch.delenv(scenarios.FOLDERS_VARIABLE, raising=False)
    return folder


def test_a_scenarios_folder_registers_its_files(
    lab: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    assert "corridor" not in scenarios.names()
    assert main(["--scenarios-dir", str(lab), "list"]) == 0
    listing = capsys.readouterr().out
    assert "corridor" in listing and "our corridor" in listing and str(lab) in listing
    assert scenarios.get("loop").path.pieces[0].radius == 1.0
    monkeypatch.setattr(scenarios, "_folders", [])
    monkeypatch.setenv(scenarios.FOLDERS_VARIABLE, str(lab))
    assert scenarios.names()[-2:] == ["corridor", "loop"]
    assert main(["run", "loop", "--no-record", "--out", str(tmp_path / "loop")]) == 0
    assert "loop on unicycle" in capsys.readouterr().out  # a registered name, as it is


def test_a_scenario_file_may_not_take_a_built_in_name(lab: Path) -> None:
    (lab / "paper-cooperative.toml").write_text('base = "paper-cooperative"\n')
    scenarios.add_folder(lab)
    with pytest.raises(ScenarioError, match="name of the built-in scenario 'paper-cooperative'"):
        scenarios.names()


def test_sweep_and_league_take_a_scenario_file(
    lab: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = lab / "loop.toml"
    args = ["sweep", str(file), "--grid", "guidance.T_d=0.1,0.3", "--workers", "1"]
    assert main([*args, "--no-progress", "--out", str(tmp_path / "sweep")]) == 0
    rows = (tmp_path / "sweep" / "results.csv").read_text().splitlines()
    assert len(rows) == 3
    league = ["league", "--scenarios", str(file), "--controllers", "paper,none", "--seeds", "1"]
    assert main([*league, "--workers", "1", "--no-progress", "--out", str(tmp_path / "lg")]) == 0
    assert "2 runs" in capsys.readouterr().out
    # An edited file is another scenario: the folder holds another sweep now (refused unless
    # --overwrite), and its runs get other ids, none is skipped as done.
    file.write_text(file.read_text().replace("duration = 2", "duration = 1"))
    assert main([*args, "--no-progress", "--out", str(tmp_path / "sweep")]) == 2
    assert "its base_scenario (duration) differs" in capsys.readouterr().err  # which field
    assert main([*args, "--no-progress", "--out", str(tmp_path / "sweep"), "--overwrite"]) == 0
    assert "(0 already done" in capsys.readouterr().out
    again = (tmp_path / "sweep" / "results.csv").read_text().splitlines()
    assert not {r.split(",")[0] for r in rows[1:]} & {r.split(",")[0] for r in again[1:]}


def test_show_writes_out_the_person_a_seed_draws(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    changes = ["--set", "seed=5", "--set", "duration=4", "--set", "plant=unicycle"]
    assert main(["show", "older-adults-paper-path", *changes, "--sampled-person"]) == 0
    shown = capsys.readouterr().out
    assert shown.startswith("# Seed 5 draws a ") and "from the population older-adults" in shown
    file = _write(tmp_path, shown, "that-person.toml")
    person = scenarios.load(file).person
    assert person.population == "none"
    assert person != scenarios.get("older-adults-paper-path").person
    # The same run: the population's draw, or that person written out.
    a, b = tmp_path / "a", tmp_path / "b"
    run_args = ["--no-record", "--out"]
    assert main(["run", "older-adults-paper-path", *changes, *run_args, str(a)]) == 0
    assert main(["run", str(file), *run_args, str(b)]) == 0
    assert _metrics(a) == _metrics(b)
    assert main(["show", "paper-cooperative", "--sampled-person"]) == 2
    assert "not drawn from a population" in capsys.readouterr().err


def test_every_file_key_of_a_file_is_taken_from_its_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A person's file too (person.kind), not only the controller's and the walker's."""
    sub = tmp_path / "lab"
    sub.mkdir()
    file = _write(
        sub,
        'base = "paper-cooperative"\ncontroller = "ctrl.py:make"\n'
        '[person]\nkind = "people/mine.py:make"\n',
    )
    monkeypatch.chdir(tmp_path)
    scenario = scenarios.load(file)
    assert scenario.controller == f"{sub / 'ctrl.py'}:make"
    assert scenario.person.kind == f"{sub / 'people' / 'mine.py'}:make"


def test_a_run_folder_from_before_the_path_forms_were_kept_apart_loads(tmp_path: Path) -> None:
    """An earlier version kept a base's corner_radius beside pieces (and a start beside
    waypoints) in scenario.json: that run still loads, as the same scenario."""
    base = scenarios.get("paper-cooperative")
    pieces = scenarios.with_overrides(base, ['path.pieces=[{"length": 3}]', "duration=0.1"])
    out = tmp_path / "run"
    assert main(["run", str(_write(tmp_path, scenarios.to_toml(pieces), "p.toml")), "--plant",
                 "unicycle", "--no-record", "--out", str(out)]) == 0  # fmt: skip
    stored = json.loads((out / "scenario.json").read_text())
    stored["scenario"]["path"]["corner_radius"] = 1.5  # as the earlier version wrote it
    (out / "scenario.json").write_text(json.dumps(stored))
    assert scenarios.load(out).path == scenarios.load(tmp_path / "p.toml").path
