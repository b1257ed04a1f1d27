"""A run folder always describes exactly one run: used folders are refused or replaced whole, a
killed run says it did not finish, and folders that cannot be written are an error up front."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from friwalk_mj.cli import main
from friwalk_mj.run_folder import RunFolderError, prepare

SHORT = ["--plant", "unicycle", "--set", "duration=1"]


def _status(folder: Path) -> str:
    return json.loads((folder / "metrics.json").read_text())["status"]


def test_a_used_folder_is_refused_and_left_as_it_was(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["run", "paper-cooperative", *SHORT, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(["run", "s-curve", *SHORT, "--no-record", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a run already (status: finished)" in err and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_overwrite_replaces_the_whole_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["run", "paper-cooperative", *SHORT, "--out", str(out)]) == 0
    assert (out / "recording.rrd").exists()
    args = ["run", "s-curve", *SHORT, "--no-record", "--out", str(out), "--overwrite"]
    assert main(args) == 0
    assert not (out / "recording.rrd").exists()  # not the old run's recording beside new metrics
    assert json.loads((out / "scenario.json").read_text())["scenario"]["name"] == "s-curve"


def test_a_killed_run_says_it_did_not_finish(tmp_path: Path) -> None:
    """SIGKILL during a run that replaced a finished one: nothing of the old run remains."""
    out = tmp_path / "run"
    assert main(["run", "paper-uncooperative", *SHORT, "--out", str(out)]) == 0
    assert _status(out) == "finished"
    proc = subprocess.Popen(
        [sys.executable, "-m", "friwalk_mj.cli", "run", "paper-cooperative", "--plant",
         "unicycle", "--set", "duration=600", "--set", "path.waypoints=[[0,0],[500,0]]",
         "--out", str(out), "--overwrite"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    rrd, scenario = out / "recording.rrd", out / "scenario.json"

    def started() -> bool:  # the new run's scenario is in, and its recording is growing
        try:
            new = "paper-cooperative" in scenario.read_text()
            return new and rrd.stat().st_size > 100_000
        except OSError:
            return False

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not started():
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert _status(out) == "not finished"
    saved = json.loads((out / "scenario.json").read_text())
    assert saved["scenario"]["name"] == "paper-cooperative"
    assert saved["scenario"]["duration"] == 600.0


def test_without_out_each_run_gets_a_fresh_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    for _ in range(3):
        assert main(["run", "paper-cooperative", *SHORT, "--no-record"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["paper-cooperative", "paper-cooperative-2", "paper-cooperative-3"]
    assert "outputs in runs/paper-cooperative-3/" in capsys.readouterr().out


@pytest.mark.parametrize("where", ["file", "under-a-file", "proc", "foreign"])
def test_folders_that_cannot_hold_the_run_are_an_error_before_it_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    a_file = tmp_path / "notes.txt"
    a_file.write_text("my notes")
    foreign = tmp_path / "data"
    foreign.mkdir()
    (foreign / "survey.csv").write_text("1,2\n")
    out = {
        "file": a_file,
        "under-a-file": a_file / "run",
        "proc": Path("/proc/friwalk-run"),  # not writable, even for root
        "foreign": foreign,
    }[where]
    for extra in ([], ["--overwrite"]):
        assert main(["run", "paper-cooperative", *SHORT, "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("friwalk: error: ") and "Traceback" not in err
        assert "choose another --out" in err
    assert a_file.read_text() == "my notes" and (foreign / "survey.csv").exists()
    with pytest.raises(RunFolderError):
        prepare(out, overwrite=True)


@pytest.mark.parametrize("name", ["/tmp/elsewhere", "../..", "", "a/b", "x" * 101])
def test_a_scenario_name_is_a_name_never_a_path(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["run", "paper-cooperative", *SHORT, "--set", f"name={name}"]) == 2
    assert "a name, not a path; --out chooses the folder" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_a_run_killed_after_its_first_file_is_a_run_that_did_not_finish(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Killed between writing its first two files, a folder is still a run (scenario.json first),
    so a resumed sweep (``--overwrite``) replaces it instead of refusing unknown files."""
    import friwalk_mj.runner as runner

    real = runner.write_json

    def killed_after_one_file(path: Path, content: object) -> None:
        real(path, content)
        monkeypatch.setattr(runner, "write_json", real)
        raise SystemExit("killed")

    monkeypatch.setattr(runner, "write_json", killed_after_one_file)
    out = tmp_path / "run"
    with pytest.raises(SystemExit):
        main(["run", "paper-cooperative", *SHORT, "--out", str(out)])
    assert [p.name for p in out.iterdir()] == ["scenario.json"]
    assert main(["run", "paper-cooperative", *SHORT, "--out", str(out), "--overwrite"]) == 0
    assert _status(out) == "finished"
