"""The fidelity map: both plants over a grid through the sweep engine, paired per point and seed."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from friwalk_mj.cli import main
from friwalk_mj.fidelity import TOLERANCES, Tolerance, fidelity_spec, pair_rows
from friwalk_mj.sweep import SweepError


def test_a_two_point_map_pairs_the_plants_and_resumes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "map"
    args = ["compare", "paper-cooperative", "--set", "duration=3", "--grid",
            "walker.floor_friction=1.0,0.05", "--workers", "1", "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    rows = list(csv.DictReader(io.StringIO((out / "fidelity.csv").read_text())))
    assert [r["walker.floor_friction"] for r in rows] == ["1.0", "0.05"]
    # Each pair is the two plants' runs of the sweep (results.csv), same seed, MuJoCo minus
    # unicycle; the unicycle never slips, so its runs at both frictions are the same run.
    runs = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    assert [(r["walker.floor_friction"], r["plant"]) for r in runs] == [
        ("1.0", "mujoco"), ("1.0", "unicycle"), ("0.05", "mujoco"), ("0.05", "unicycle")]  # fmt: skip
    assert len({r["seed"] for r in runs}) == 1
    for row in rows:
        for metric in ("mean_abs_lateral_error_m", "brake_energy_J"):
            mj = float(next(r[metric] for r in runs if r["walker.floor_friction"] ==
                            row["walker.floor_friction"] and r["plant"] == "mujoco"))  # fmt: skip
            assert float(row[f"{metric}:mujoco"]) == mj
            delta = float(row[f"{metric}:mujoco"]) - float(row[f"{metric}:unicycle"])
            assert float(row[f"{metric}:delta"]) == pytest.approx(delta, abs=1e-15)
    assert rows[0]["brake_energy_J:unicycle"] == rows[1]["brake_energy_J:unicycle"]
    # On a floor of friction 0.05 the braked rear wheels slide: MuJoCo departs from the
    # unicycle beyond tolerance there, and not on the dry floor.
    report = (out / "fidelity.md").read_text()
    dry, slippery = (line for line in report.splitlines() if line.startswith(("| 1.0 ", "| 0.05 ")))
    assert "**" not in dry and "**" in slippery
    assert (out / "fidelity.png").stat().st_size > 20_000
    assert "4 runs" not in capsys.readouterr().err
    # The same command again resumes: nothing is run twice.
    assert main(args) == 0
    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["skipped"] == 4 and sweep["ran"] == 0


def test_map_refusals() -> None:
    with pytest.raises(SweepError, match="plant"):
        fidelity_spec("paper-cooperative", [("plant", ("mujoco",))])
    with pytest.raises(SweepError, match="plant"):
        fidelity_spec("paper-cooperative", [("slope", ("0",))], overrides=["plant=mujoco"])
    with pytest.raises(SweepError, match="at least one"):
        fidelity_spec("paper-cooperative", [])
    assert main(["compare", "paper-cooperative", "--grid", "walker.slope=0", "--against",
                 "controller=none"]) == 2  # fmt: skip


def test_pairs_and_tolerances() -> None:
    spec = fidelity_spec("paper-cooperative", [("walker.slope", ("0.0",))])
    base = {"walker.slope": "0.0", "seed_index": 0, "seed": 7, "completed": True,
            "completion_time_s": 30.0, "mean_abs_lateral_error_m": 0.1,
            "max_abs_lateral_error_m": 0.5, "brake_energy_J": 2.0}  # fmt: skip
    rows = [
        {**base, "plant": "mujoco", "status": "failed", "error": "tipped over"},
        {**base, "plant": "unicycle", "status": "finished"},
    ]
    (pair,) = pair_rows(spec, rows)
    # A failed run is lost (held 0), not completed, and has no metric values.
    assert pair["held:mujoco"] == 0.0 and pair["held:unicycle"] == 1.0 and pair["held:delta"] == -1
    assert pair["completed:mujoco"] == 0.0 and pair["completed:unicycle"] == 1.0
    assert pair["brake_energy_J:mujoco"] is None and pair["brake_energy_J:delta"] is None
    assert pair_rows(spec, rows[:1]) == []  # an unpaired run (interrupted map) is left out
    assert Tolerance(1.0, 0.05, "").allows(2.0, 40.0) and not Tolerance(1.0, 0.05, "").allows(
        2.1, 40.0
    )
    assert not TOLERANCES["held"].allows(-1.0, 1.0) and TOLERANCES["held"].allows(0.0, 1.0)
