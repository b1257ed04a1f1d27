"""friwalk sweep: whatever a run raises is that run's failure, the same with any workers and batch
size; only a signal to the sweep stops it. Arguments that cannot give runs are refused up front."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import pytest

from friwalk_mj.sweep import SweepError, SweepSpec, expand, run_sweep
from friwalk_mj.sweep import cli as sweep_cli

# A user's controller module: released brakes, then at tick 20 what each factory's name says.
PLUGIN = """
import os
import signal


class Raising:
    def __init__(self, raise_it):
        self.raise_it = raise_it
        self.ticks = 0

    def step(self, obs):
        self.ticks += 1
        if self.ticks == 20:
            self.raise_it()
        return (0.0, 0.0)


def _exit():
    raise SystemExit(3)


def _interrupt():
    raise KeyboardInterrupt


def sysexit(ctx):
    return Raising(_exit)


def kbint(ctx):
    return Raising(_interrupt)


def ctrl_c(ctx):
    return Raising(lambda: os.kill(os.getpid(), signal.SIGINT))  # what a terminal sends


def _bad_gain():
    raise ValueError("gain out of range")


def valueerror(ctx):
    return Raising(_bad_gain)
"""

SHORT = ("duration=1", "plant=unicycle")


def _plugin(tmp_path: Path) -> str:
    path = tmp_path / "ctrls.py"
    path.write_text(PLUGIN)
    return str(path)


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _spec(plugin: str) -> SweepSpec:
    """4 x 4 runs, the controllers fastest: every batch of 2 or 4 mixes them."""
    names = ("paper", f"{plugin}:sysexit", f"{plugin}:kbint", "bangbang")
    return SweepSpec(
        "paper-cooperative",
        grid=(("guidance.T_d", ("0.02", "0.1", "0.3", "0.5")), ("controller", names)),
        overrides=SHORT,
    )


def test_systemexit_and_keyboardinterrupt_raised_by_a_run_fail_that_run_only(
    tmp_path: Path,
) -> None:
    """Before, SystemExit ended the sweep with 1 of the runs listed and KeyboardInterrupt
    stopped it as a Ctrl-C (1 worker) or left the run interrupted (2 workers)."""
    spec = _spec(_plugin(tmp_path))
    tables = {}
    for workers, batch in ((1, 1), (1, 4), (2, 1), (2, 4)):
        out = tmp_path / f"w{workers}b{batch}"
        result = run_sweep(spec, out, workers=workers, batch=batch, progress=False)
        assert (result.ran, result.finished, result.failed) == (16, 8, 8)
        manifest = json.loads((out / "sweep.json").read_text())
        assert manifest["interrupted"] is False and manifest["batch"] == batch
        rows = _rows(out)
        for row in rows:
            metrics = json.loads((out / "runs" / row["run"] / "metrics.json").read_text())
            assert metrics["status"] == row["status"]
            if row["controller"].endswith(":sysexit"):
                assert row["status"] == "failed"
                assert row["error"] == "SystemExit: 3 (raised inside the run)"
            elif row["controller"].endswith(":kbint"):
                assert row["status"] == "failed"
                assert row["error"] == "KeyboardInterrupt (raised inside the run)"
                assert float(row["sim_time_s"]) > 0.0  # the partial metrics are kept
                assert "KeyboardInterrupt" in metrics["traceback"]
            else:
                assert row["status"] == "finished" and row["error"] == ""
        tables[workers, batch] = rows
        again = run_sweep(spec, out, workers=workers, batch=batch, progress=False)
        assert (again.ran, again.skipped) == (0, 16)  # failed runs are done
    for rows in tables.values():
        assert rows == tables[1, 1]


@pytest.mark.parametrize("batch", [1, 2])
def test_a_failed_runs_metrics_hold_the_traceback_to_the_users_line(
    tmp_path: Path, batch: int
) -> None:
    plugin = _plugin(tmp_path)
    spec = SweepSpec(
        "paper-cooperative",
        grid=(("controller", (f"{plugin}:valueerror", "paper")),),
        overrides=SHORT,
    )
    out = tmp_path / "out"
    assert run_sweep(spec, out, batch=batch, progress=False).failed == 1
    (row,) = [row for row in _rows(out) if row["status"] == "failed"]
    metrics = json.loads((out / "runs" / row["run"] / "metrics.json").read_text())
    assert "ValueError: gain out of range" in metrics["error"]
    assert 'ctrls.py", line' in metrics["traceback"]  # where the user's code raised
    assert 'raise ValueError("gain out of range")' in metrics["traceback"]


def test_the_command_reports_such_runs_as_failed_and_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = _plugin(tmp_path)
    grid = f"controller=paper,{plugin}:sysexit,{plugin}:kbint,bangbang"
    for workers in ("1", "2"):
        argv = ["sweep", "paper-cooperative", "--grid", grid, "--workers", workers]
        argv += ["--set", SHORT[0], "--set", SHORT[1], "--no-progress"]
        argv += ["--out", str(tmp_path / f"w{workers}")]
        parser = argparse.ArgumentParser(prog="friwalk")
        sweep_cli.add_sweep_parser(parser.add_subparsers(dest="command", required=True))
        assert sweep_cli.cmd_sweep(parser.parse_args(argv)) == 1
        assert "4 runs, 2 finished, 2 failed" in capsys.readouterr().out


@pytest.mark.parametrize("batch", [1, 4])
def test_a_real_ctrl_c_still_interrupts_a_sweep_in_this_process(tmp_path: Path, batch: int) -> None:
    """SIGINT reaching the sweep's process (here sent by a run's controller) is a Ctrl-C: the
    sweep stops, resumable, its interrupted run run again next time."""
    controllers = ("paper", f"{_plugin(tmp_path)}:ctrl_c", "none")
    spec = SweepSpec(
        "paper-cooperative",
        grid=(("guidance.T_d", ("0.02", "0.1", "0.3", "0.5")), ("controller", controllers)),
        overrides=SHORT,
    )
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, workers=1, batch=batch, progress=False)
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    rows = _rows(out)
    assert len(rows) < 12
    stopped = [r for r in rows if r["controller"].endswith(":ctrl_c")]
    assert [r["status"] for r in stopped] == ["interrupted"]


def test_jitter_of_an_integer_field_is_refused_up_front() -> None:
    """Before, the drawn value (6.13 ticks) was refused per run with `wants an integer`."""
    spec = SweepSpec(
        "paper-cooperative", overrides=SHORT, jitter=(("monitor.consistency_ticks", 0.5),)
    )
    with pytest.raises(SweepError, match=r"--jitter monitor.consistency_ticks: .* is an integer"):
        expand(spec)
    real = SweepSpec("paper-cooperative", overrides=SHORT, jitter=(("guidance.T_d", 0.5),))
    assert len(expand(real)) == 1


SETUP_PLUGIN = """
import pathlib


class Odd:
    batch_from = "64"  # a declaration the engine refuses

    def step(self, obs):
        return (0.0, 0.0)


def odd(ctx):
    return Odd()


def flaky(ctx):
    if pathlib.Path(__file__).with_name("broken").exists():
        raise RuntimeError("the factory broke")
    return Odd.__new__(type("Fine", (), {"step": lambda self, obs: (0.0, 0.0)}))
"""


def test_a_run_that_cannot_be_set_up_fails_alike_in_any_batch_and_alone_in_its_folder(
    tmp_path: Path,
) -> None:
    """Its error and its folder (metrics.json only) are the same with and without batching,
    and an earlier unfinished attempt's files do not stay beside the error."""
    plugin = tmp_path / "setup.py"
    plugin.write_text(SETUP_PLUGIN)
    spec = SweepSpec(
        "paper-cooperative",
        grid=(("controller", ("paper", f"{plugin}:odd", f"{plugin}:flaky")),),
        overrides=SHORT,
    )
    seen = {}
    for batch in (1, 4):
        out = tmp_path / f"b{batch}"
        run_sweep(spec, out, workers=1, batch=batch, progress=False)
        rows = {row["controller"].rpartition(":")[2]: row for row in _rows(out)}
        folders = {
            key: sorted(p.name for p in (out / "runs" / row["run"]).iterdir())
            for key, row in rows.items()
        }
        assert rows["odd"]["status"] == "failed" and folders["odd"] == ["metrics.json"]
        assert rows["odd"]["error"].startswith("ScenarioError: controller ")
        assert "Odd.batch_from" in rows["odd"]["error"]
        assert rows["flaky"]["status"] == "finished" and "scenario.json" in folders["flaky"]
        seen[batch] = (rows["odd"]["error"], folders)
        # The flaky run left unfinished, then its factory breaks: its rerun fails at set-up.
        flaky = out / "runs" / rows["flaky"]["run"] / "metrics.json"
        flaky.write_text(json.dumps({"status": "interrupted"}))
        (tmp_path / "broken").touch()
        again = run_sweep(spec, out, workers=1, batch=batch, progress=False)
        (tmp_path / "broken").unlink()
        assert (again.ran, again.failed) == (1, 2)  # the flaky run, and odd's from before
        assert sorted(p.name for p in flaky.parent.iterdir()) == ["metrics.json"]
        assert "the factory broke" in json.loads(flaky.read_text())["error"]
    assert seen[1] == seen[4]
