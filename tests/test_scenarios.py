"""Scenario registry, overrides and the command line's handling of user mistakes."""

from __future__ import annotations

import dataclasses
import json

import pytest

from friwalk_mj import scenarios
from friwalk_mj.cli import main
from friwalk_mj.scenarios import ScenarioError, with_overrides


def test_registry_has_the_paper_experiments() -> None:
    assert {"paper-cooperative", "paper-cooperative-tight", "paper-uncooperative"} <= set(
        scenarios.names()
    )
    assert scenarios.get("paper-cooperative").guidance.T_d == 0.5
    assert scenarios.get("paper-cooperative-tight").guidance.T_d == 0.02


@pytest.mark.parametrize("name", [n for n in scenarios.names() if n.startswith("paper-")])
def test_every_paper_scenario_starts_as_the_paper_says(name: str) -> None:
    scenario = scenarios.get(name)
    path = scenario.path.build()
    assert path.point(0.0) == pytest.approx((0.0, 0.0))
    assert scenario.initial_pose[:2] == (1.0, 1.0)
    # Perpendicular to the path and pointing away from it (the path starts along +x, below).
    assert abs(scenario.initial_pose[2] - path.heading(0.0)) == pytest.approx(1.5707963, abs=1e-6)


def test_overrides_parse_by_field_type() -> None:
    base = scenarios.get("paper-cooperative")
    changed = with_overrides(
        base,
        [
            "guidance.T_d=0.02",
            "duration=60",
            "seed=7",
            "person.gains.v_d=0.8",
            "guidance.policy=stop_and_release",
            "path.waypoints=[[0,0],[5,0],[5,5]]",
        ],
    )
    assert changed.guidance.T_d == 0.02
    assert changed.duration == 60.0
    assert changed.seed == 7 and isinstance(changed.seed, int)
    assert changed.person.gains.v_d == 0.8
    assert changed.guidance.policy == "stop_and_release"
    assert changed.path.waypoints == ((0.0, 0.0), (5.0, 0.0), (5.0, 5.0))
    assert base.guidance.T_d == 0.5  # frozen: the registry's copy is untouched
    assert dataclasses.replace(changed, seed=1).seed == 1


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("guidance.T_x=1", "unknown key 'guidance.T_x'"),
        ("nonsense=1", "unknown key 'nonsense'"),
        ("guidance.T_d=abc", "guidance.T_d wants a number"),
        ("seed=1.5", "seed wants an integer"),
        ("guidance.policy=stop", "guidance.policy must be one of"),
        ("guidance.T_d=-1", "T_d must be > 0 and at most 50"),
        ("guidance.gains.k_delta=0.1", "k_delta must lie in"),
        ("guidance=3", "guidance is a group"),
        ("path.waypoints=[[0,0],", "path.waypoints wants a JSON list"),
        ("path.corner_radius=1e-6", "path.corner_radius must lie in [0.01, 100000] m"),
        ('path.pieces=[{"length": 3, "curvature": 1e-9}]', "too gentle to lay as an arc"),
        ("duration", "--set wants KEY=VALUE"),
    ],
)
def test_bad_overrides_say_what_is_allowed(override: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace("[", r"\[")):
        with_overrides(scenarios.get("paper-cooperative"), [override])


@pytest.mark.parametrize("name", scenarios.names())
def test_every_scenario_is_named_as_registered_and_valid(name: str) -> None:
    from friwalk_mj.assembly import check_scenario

    scenario = scenarios.get(name)
    assert scenario.name == name and scenario.description
    check_scenario(scenario)


def test_unknown_scenario_lists_names() -> None:
    with pytest.raises(ScenarioError, match="paper-cooperative"):
        scenarios.get("nope")


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "nope"],
        ["run", "paper-cooperative", "--set", "guidance.T_x=1"],
        ["run", "paper-cooperative", "--set", "duration=abc"],
        ["run", "paper-cooperative", "--set", "path.waypoints=[[0,0],[0,0]]"],
        ["run", "paper-cooperative", "--set", "guidance.T_d=-0.5"],
        ["run", "paper-cooperative", "--set", "guidance.gains.k_delta=4"],
        ["run", "paper-cooperative", "--set", "guidance.gains.k3=0"],
        ["run", "paper-cooperative", "--set", "control_period=0.003"],
        ["run", "paper-cooperative", "--set", "initial_pose=[1, NaN, 0]"],
        ["run", "paper-cooperative", "--set", "duration=0"],
        ["run", "paper-cooperative", "--set", "sensors.encoder_noise_deg=-1"],
        ["run", "paper-cooperative", "--set", "brake.kind=magnetic"],
        ["run", "paper-cooperative", "--set", "brake=friction"],
        ["run", "paper-cooperative", "--set", "estimator=kalman"],
        ["run", "paper-cooperative", "--set", "faults.brake.level=2"],
        ["run", "paper-cooperative", "--set", "walker.floor_friction=-1"],
        ["run", "paper-cooperative", "--plant", "unicycle", "--set", "seed=x"],
        ["compare", "nope"],
        ["reproduce", "--quick", "--set", "guidance.gains.k1=-1"],
    ],
)
def test_cli_user_mistakes_exit_2_without_traceback(argv, capsys, tmp_path) -> None:
    """Each class of bad input: one readable line, exit 2, nothing written."""
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("friwalk: error: ")
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_python_api_raises_the_specific_type() -> None:
    from friwalk_mj.controllers.guidance import GuidanceParams
    from friwalk_mj.controllers.validation import InvalidParameter

    with pytest.raises(InvalidParameter, match="T_d"):
        GuidanceParams(T_d=0.0)
    with pytest.raises(InvalidParameter, match="unknown scenario"):
        scenarios.get("nope")


def test_cli_list_prints_every_scenario(capsys) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in scenarios.names():
        assert name in out


def test_cli_run_writes_metrics_and_resolved_scenario(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "paper-cooperative",
            "--plant",
            "unicycle",
            "--set",
            "duration=2",
            "--set",
            "seed=3",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    resolved = json.loads((out / "scenario.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(2.0)
    assert resolved["scenario"]["seed"] == 3
    assert resolved["scenario"]["duration"] == 2.0
    assert "mujoco" in resolved["versions"]
