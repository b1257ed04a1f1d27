"""``friwalk reproduce``: the quick version writes every output; the full run checks the paper's claims."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.cli import main
from friwalk_mj.loop import RunResult
from friwalk_mj.reproduce import ReproduceConfig, holding_limit, reproduce
from friwalk_mj.reproduce.report import _largest_held
from friwalk_mj.scenarios import Scenario

FIGURES = (
    "fig5_paths.png",
    "fig6_brakes.png",
    "fig7_V.png",
    "fig8_uncooperative.png",
    "holding_limit.png",
    "time_ratio.png",
    "holding_limit_by_brake.png",
    "walk_time_vs_push.png",
)


def test_quick_reproduce_writes_every_figure_and_the_table(tmp_path: Path, capsys) -> None:
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    for name in FIGURES:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
    table = (tmp_path / "results.md").read_text()
    for row in ("paper-cooperative |", "paper-cooperative-tight |", "paper-uncooperative |"):
        assert row in table
    assert "Largest uncooperative push held" in table
    assert "Brake models: viscous (paper) against friction" in table
    results = json.loads((tmp_path / "results.json").read_text())
    assert set(results["guided"]) == {
        "paper-cooperative",
        "paper-cooperative-tight",
        "paper-uncooperative",
    }


def _limit_lost_from(push: float) -> dict:
    """The holding-limit search on runs faked to leave the tunnel from ``push`` [N m] on."""

    def run(scenario: Scenario) -> RunResult:
        lost = scenario.person.push_amplitude >= push
        metrics = {"max_abs_lateral_error_m": 3.0 if lost else 0.5, "completion_time_s": None}
        return RunResult(metrics, {"v": np.array([0.6])})  # type: ignore[arg-type]

    return holding_limit(scenarios.get("paper-uncooperative"), 0.6, ReproduceConfig(), run)


def test_a_holding_limit_beyond_the_search_is_a_lower_bound() -> None:
    inside = _limit_lost_from(0.5)  # pushes tried: 0.6 0.3 0.45 0.525 0.4875 0.50625
    assert inside["largest_push_held_Nm"] == pytest.approx(0.4875, abs=1e-12)
    assert inside["first_push_lost_Nm"] == pytest.approx(0.50625, abs=1e-12)
    assert inside["held_for_s"] == 300.0
    assert _largest_held(inside) == "0.487"
    beyond = _limit_lost_from(5.0)  # every push held, up to 1.2 * 63/64
    assert beyond["largest_push_held_Nm"] == pytest.approx(1.2 * 63 / 64, abs=1e-12)
    assert beyond["first_push_lost_Nm"] is None
    assert _largest_held(beyond) == ">= 1.181 (none lost; the search's upper end 1.20)"


def test_reproduce_validates_overrides_first(tmp_path: Path, capsys) -> None:
    assert main(["reproduce", "--quick", "--set", "guidance.nope=1", "--out", str(tmp_path)]) == 2
    assert not (tmp_path / "results.md").exists()


@pytest.mark.slow
def test_full_reproduce_shows_the_papers_claims(tmp_path: Path) -> None:
    """The claims of the paper's section V that hold in MuJoCo (see README, Results)."""
    results = reproduce(
        tmp_path,
        ReproduceConfig(
            holding_speeds=(0.3, 0.6),
            speed_gains=(0.25, 4.0),
            pushes=(0.2, 0.5, 0.9),
            long_duration=600.0,
        ),
        progress=False,
    )
    g, u = results["guided"], results["unguided"]
    loose, tight, unco = (
        g["paper-cooperative"],
        g["paper-cooperative-tight"],
        g["paper-uncooperative"],
    )
    # T_d = 0.5: after the transient V stays below T_d.
    assert loose["completed"] and loose["fraction_V_below_Td"] == 1.0
    # T_d = 0.02: tighter after the transient, more braking, longer walk.
    assert tight["completed"]
    assert (
        tight["mean_abs_lateral_error_after_transient_m"]
        < loose["mean_abs_lateral_error_after_transient_m"]
    )
    assert tight["brake_energy_J"] > loose["brake_energy_J"]
    assert tight["completion_time_s"] > loose["completion_time_s"]
    # The uncooperative person is held near the path with guidance, lost without.
    assert unco["completed"] and unco["max_abs_lateral_error_m"] <= 2.0
    assert not u["paper-uncooperative"]["completed"]
    assert u["paper-uncooperative"]["max_abs_lateral_error_m"] > 20.0
    # The viscous brakes' holding limit grows with walking speed (authority b_max |w|).
    limits = results["holding_limit"]
    assert limits[1]["largest_push_held_Nm"] > limits[0]["largest_push_held_Nm"]
    # The time ratio depends on how hard the person regulates speed: lazier person, larger ratio.
    ratios = results["time_ratio"]
    assert ratios[0]["ratio"] > ratios[1]["ratio"] > 1.0
    # "Over 500 s": a push the viscous brakes lose, a friction brake holds; a stronger one it
    # holds too but slows the walk past 500 s (a viscous brake cannot slow a walker to a crawl).
    walk = results["walk_time_vs_push"]
    assert walk["viscous"][0]["completion_time_s"] is not None
    assert not walk["viscous"][1]["held"]
    assert walk["friction"][1]["held"] and walk["friction"][1]["completion_time_s"] is not None
    assert walk["friction"][2]["held"] and walk["friction"][2]["completion_time_s"] is None
    assert walk["friction"][2]["sim_time_s"] >= 500.0
