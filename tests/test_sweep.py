"""friwalk sweep: grid x seeds, reproducible across workers and backends, resumable, failure-proof."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from friwalk_mj import sweep
from friwalk_mj.scenarios.scenario import ScenarioError
from friwalk_mj.sweep import SweepSpec, expand, run_sweep
from friwalk_mj.sweep import backends as sweep_backends
from friwalk_mj.sweep import cli as sweep_cli
from friwalk_mj.sweep import engine as sweep_engine
from friwalk_mj.sweep import outputs as sweep_outputs
from friwalk_mj.sweep import spec as sweep_spec

SHORT = ("duration=3", "plant=unicycle")


def _spec(plant: str = "unicycle", **changes) -> SweepSpec:
    fields = {
        "scenario": "paper-cooperative",
        "grid": (("guidance.T_d", ("0.02", "0.5")),),
        "seeds": 2,
        "overrides": ("duration=3", f"plant={plant}"),
        "jitter": (("person.gains.k3", 0.2),),
    }
    fields.update(changes)
    return SweepSpec(**fields)


def _metrics(out: Path, run_id: str) -> dict:
    return json.loads((out / "runs" / run_id / "metrics.json").read_text())


@pytest.mark.parametrize("plant", ["unicycle", "mujoco"])
def test_one_and_two_workers_write_identical_results(tmp_path: Path, plant: str) -> None:
    spec = _spec(plant)
    one = run_sweep(spec, tmp_path / "one", workers=1, progress=False)
    two = run_sweep(spec, tmp_path / "two", workers=2, progress=False)
    assert (one.ran, one.finished, two.ran, two.finished) == (4, 4, 4, 4)
    for name in ("results.csv", "summary.csv", "summary.md"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    assert (tmp_path / "two" / "summary.png").stat().st_size > 0
    summary = (tmp_path / "one" / "summary.md").read_text()
    table = [line for line in summary.splitlines() if line.startswith("|")]
    assert len({len(re.split(r"(?<!\\)\|", row)) for row in table}) == 1, summary  # \| escaped
    header, *lines = (tmp_path / "one" / "results.csv").read_text().splitlines()
    assert len(lines) == 4
    assert "wall_time_s" not in header and "realtime_factor" not in header
    assert "wall_time_s" in (tmp_path / "one" / "timing.csv").read_text().splitlines()[0]
    rows = one.rows
    # Run order: grid point, then seed; seed index i has one seed (and jitter) at every point.
    assert [(r["point"], r["seed_index"]) for r in rows] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert rows[0]["seed"] == rows[2]["seed"] != rows[1]["seed"]
    k3 = [r["jitter:person.gains.k3"] for r in rows]
    assert k3[0] == k3[2] != k3[1]
    assert all(0.8 * 0.8 <= v <= 0.8 * 1.2 for v in k3)  # the person's k3 is 0.8
    # The seeds and the jitter reach the runs: different seeds give different runs.
    assert rows[0]["human_work_J"] != rows[1]["human_work_J"]
    scenario = json.loads(
        (tmp_path / "one" / "runs" / rows[1]["run"] / "scenario.json").read_text()
    )
    assert scenario["seed"] == rows[1]["seed"]
    assert scenario["scenario"]["person"]["gains"]["k3"] == k3[1]
    assert scenario["scenario"]["plant"] == plant


def test_resume_skips_finished_and_failed_runs(tmp_path: Path, capsys) -> None:
    spec = _spec()
    first = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert (first.ran, first.skipped) == (4, 0)
    csv_first = (tmp_path / "results.csv").read_bytes()
    ids = [run.id for run in first.runs]
    paths = [tmp_path / "runs" / run_id / "metrics.json" for run_id in ids]
    # An interrupted sweep: one run was killed after its first file, one was interrupted, one
    # failed.
    for file in paths[1].parent.iterdir():
        if file.name != "scenario.json":
            file.unlink()
    interrupted = _metrics(tmp_path, ids[2]) | {"status": "interrupted"}
    paths[2].write_text(json.dumps(interrupted))
    failed = {"status": "failed", "error": "RuntimeError: earlier failure"}
    paths[3].write_text(json.dumps(failed))
    before = {i: paths[i].stat().st_mtime_ns for i in (0, 3)}

    second = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert (second.ran, second.skipped) == (2, 2)
    assert {i: paths[i].stat().st_mtime_ns for i in (0, 3)} == before
    assert _metrics(tmp_path, ids[2])["status"] == "finished"
    assert [r["status"] for r in second.rows] == ["finished", "finished", "finished", "failed"]
    assert second.rows[3]["error"] == "RuntimeError: earlier failure"

    paths[3].unlink()  # the failed one again: all runs now as in the first sweep
    third = run_sweep(spec, tmp_path, workers=2, progress=True)
    assert (third.ran, third.skipped) == (1, 3)
    bar = capsys.readouterr().err
    assert "(3/4 already done)" in bar and "done=1, failed=0" in bar
    assert (tmp_path / "results.csv").read_bytes() == csv_first
    assert json.loads((tmp_path / "sweep.json").read_text())["skipped"] == 3


def test_files_are_in_run_order_whatever_the_completion_order(tmp_path: Path) -> None:
    spec = _spec()
    result = run_sweep(spec, tmp_path / "a", workers=1, progress=False)
    sweep_outputs.write_outputs(spec, result.runs, list(reversed(result.rows)), tmp_path / "b")
    for name in ("results.csv", "summary.csv", "timing.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def _cli_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="friwalk")
    sweep_cli.add_sweep_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["sweep", *argv])


def test_failing_runs_are_recorded_and_the_sweep_completes(tmp_path: Path, capsys) -> None:
    """A 400 N push spike tips the MuJoCo walker over at t = 0.58 s (PhysicsError, RunAborted):
    a valid scenario that fails at run time. The other runs finish."""
    argv = ["paper-cooperative", "--grid", "faults.push.force=0,400", "--seeds", "2"]
    argv += [
        "--set",
        "duration=3",
        "--set",
        "faults.push.kind=spike",
        "--set",
        "faults.push.start=0.5",
    ]
    argv += ["--workers", "2", "--no-progress", "--out", str(tmp_path)]
    assert sweep_cli.cmd_sweep(_cli_args(*argv)) == 1
    assert "4 runs, 2 finished, 2 failed" in capsys.readouterr().out

    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) == 5
    rows = _read_csv(tmp_path)
    for row in rows:
        if row["faults.push.force"] == "0":
            assert row["status"] == "finished" and row["error"] == ""
        else:
            assert row["status"] == "failed"
            assert "tipped over" in row["error"]
            assert float(row["sim_time_s"]) == pytest.approx(0.58, abs=0.02)  # partial metrics
            metrics = _metrics(tmp_path, row["run"])
            assert metrics["status"] == "failed" and metrics["error"] == row["error"]
    summary = (tmp_path / "summary.md").read_text()
    assert "| 0 | 2 / 2 |" in summary and "| 400 | 0 / 2 |" in summary
    # Failed runs count as done: resuming runs nothing.
    again = run_sweep(sweep_cli.spec_from_args(_cli_args(*argv)), tmp_path, progress=False)
    assert (again.ran, again.skipped, again.failed) == (0, 4, 2)


def test_a_control_period_that_is_no_whole_number_of_steps_is_refused_up_front(
    tmp_path: Path,
) -> None:
    spec = SweepSpec("paper-cooperative", grid=(("control_period", ("0.01", "0.003")),))
    with pytest.raises(ScenarioError, match="not a whole multiple of the physics step"):
        run_sweep(spec, tmp_path, workers=1, progress=False)
    assert not any(tmp_path.iterdir())


def _untimed(rows) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in sweep_outputs.TIMING_KEYS} for row in rows]


def _read_csv(out: Path) -> list[dict[str, str]]:
    import csv

    with open(out / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _crash_on_second_run(job: tuple[sweep.RunSpec, ...]) -> list[dict]:
    """A job function whose process dies on run 1 (as a crash in native code would)."""
    if any(run.index == 1 for run in job):
        os._exit(3)
    return [{"status": "finished", "value": run.index} for run in job]


@pytest.mark.parametrize("batch", [1, 3])
def test_a_dying_worker_fails_only_its_run(batch: int) -> None:
    """With batches, the other runs of the dead worker's batch run again, each alone."""
    runs = expand(_spec(seeds=3))
    work = [tuple(runs[i : i + batch]) for i in range(0, len(runs), batch)]
    results = dict(
        (run.index, payload)
        for run, payload in sweep_backends._local_pool(work, _crash_on_second_run, 2)
    )
    assert sorted(results) == list(range(6))
    assert results[1]["status"] == "failed" and "died" in results[1]["error"]
    assert all(results[i] == {"status": "finished", "value": i} for i in results if i != 1)


def _thread_settings(job: tuple[sweep.RunSpec, ...]) -> list[dict]:
    settings = {name: os.environ.get(name) for name in sweep_backends.THREAD_VARIABLES}
    return [{"status": "finished", **settings} for _ in job]


def test_runs_are_cut_into_batches_in_order_with_a_few_per_worker() -> None:
    runs = expand(_spec(seeds=20))
    assert [len(job) for job in sweep_engine.jobs(runs, 16, 1)] == [10] * 4
    assert [len(job) for job in sweep_engine.jobs(runs, 4, 1)] == [4] * 10
    assert [len(job) for job in sweep_engine.jobs(runs, 16, 2)] == [5] * 8
    assert [len(job) for job in sweep_engine.jobs(runs[:7], 16, 2)] == [1] * 7
    assert [run for job in sweep_engine.jobs(runs, 3, 1) for run in job] == runs


def test_local_workers_get_one_numerical_thread_each(monkeypatch) -> None:
    for name in sweep_backends.THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "7")  # set by the user: kept
    runs = expand(_spec())
    work = [(run,) for run in runs]
    results = [payload for _, payload in sweep_backends._local_pool(work, _thread_settings, 2)]
    assert all(p["OPENBLAS_NUM_THREADS"] == p["OMP_NUM_THREADS"] == "1" for p in results)
    assert all(p["MKL_NUM_THREADS"] == "7" for p in results)
    assert "OPENBLAS_NUM_THREADS" not in os.environ  # this process is left as it was


def test_dask_path_gives_the_same_rows_as_the_local_one(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="the Dask path needs the optional `distributed`")
    from distributed import LocalCluster

    # A user's controller from a file reaches the Dask workers by its name, as the built-ins do.
    example = str(Path(__file__).resolve().parents[1] / "examples" / "my_controller.py") + ":make"
    spec = _spec(grid=(("controller", ("paper", example)),))
    local = run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    # The dashboard on any free port: None falls back to 8787, which another Dask on the machine
    # (or a second test run) may hold.
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0"
    ) as cluster:
        remote = run_sweep(
            spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    assert (remote.ran, remote.finished) == (4, 4)
    assert _untimed(remote.rows) == _untimed(local.rows)
    local_csv = (tmp_path / "local" / "results.csv").read_bytes()
    assert (tmp_path / "dask" / "results.csv").read_bytes() == local_csv
    assert json.loads((tmp_path / "dask" / "sweep.json").read_text())["backend"] == "dask"


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"grid": (("guidance.T_x", ("1",)),)}, "unknown key 'guidance.T_x'"),
        ({"grid": (("guidance.T_d", ("0.5", "abc")),)}, "guidance.T_d wants a number"),
        ({"grid": (("guidance.T_d", ("0.5", "-1")),)}, "T_d must be > 0 and at most 50"),
        ({"grid": (("path.corner_radius", ("1.5", "100")),)}, "path"),
        ({"grid": (("seed", ("1", "2")),)}, "use --seeds"),
        ({"jitter": (("person.gains.k9", 0.1),)}, "person.gains.k9"),
        ({"jitter": (("person.kind", 0.1),)}, "not a number"),
        ({"jitter": (("guidance.T_d", 3.0),)}, "T_d must be > 0 and at most 50"),
        ({"seeds": 0}, "seeds must be"),
        ({"scenario": "no-such"}, "unknown scenario"),
        ({"overrides": ("duration=-1",)}, "duration"),
    ],
)
def test_bad_sweeps_fail_before_any_run(tmp_path: Path, changes: dict, message: str) -> None:
    # seeds=8 with jitter REL 3: seed index 2 draws u = -0.37 < -1/3, which makes T_d negative.
    spec = _spec(**({"seeds": 8} | changes))
    with pytest.raises(ScenarioError) as caught:
        run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert message in str(caught.value)
    assert not (tmp_path / "out").exists()


def test_expansion_is_deterministic_and_ids_are_stable() -> None:
    spec = _spec(grid=(("guidance.T_d", ("0.02", "0.5")), ("person.gains.v_d", ("0.4", "0.8"))))
    runs = expand(spec)
    assert runs == expand(spec)
    assert [(dict(r.point)["guidance.T_d"], dict(r.point)["person.gains.v_d"]) for r in runs] == [
        (t, v) for t in ("0.02", "0.5") for v in ("0.4", "0.8") for _ in range(2)
    ]
    assert len({r.id for r in runs}) == len(runs)
    # Stable across processes and versions (not Python's hash()): pinned values.
    assert [sweep.run_seed(0, i) for i in range(3)] == [3757552657, 673228719, 3241444873]
    assert runs[0].id.startswith("T_d=0.02_v_d=0.4_seed0-")
    # An argument that changes the run changes its id; one that does not (record) does not.
    assert expand(_spec(overrides=("duration=4", "plant=unicycle")))[0].id != expand(_spec())[0].id
    assert expand(_spec(record=True))[0].id == expand(_spec())[0].id
    # The base seed (--set seed=N) moves every run seed.
    assert expand(_spec(overrides=(*SHORT, "seed=1")))[0].seed != expand(_spec())[0].seed


def test_the_set_and_the_grid_give_a_point_its_path_together_as_its_runs() -> None:
    # path.start places the grid's pieces: checked at each point as each run applies it.
    pieces = ('[{"length": 3}]', '[{"length": 4}]')
    runs = expand(_spec(overrides=(*SHORT, "path.start=[1,1]"), grid=(("path.pieces", pieces),)))
    scenarios = [sweep_spec.resolve(run) for run in runs]
    assert [s.path.start for s in scenarios] == [(1.0, 1.0)] * 4
    assert {s.path.pieces[0].length for s in scenarios} == {3.0, 4.0}


def test_grid_and_jitter_parsing() -> None:
    assert sweep.parse_grid("guidance.T_d=0.02, 0.1,0.5") == (
        "guidance.T_d",
        ("0.02", "0.1", "0.5"),
    )
    assert sweep.parse_grid("path.waypoints=[[0,0],[5,0]],[[0,0],[6,0]]") == (
        "path.waypoints",
        ("[[0,0],[5,0]]", "[[0,0],[6,0]]"),
    )
    assert sweep.parse_jitter("person.gains.v_d=0.1") == ("person.gains.v_d", 0.1)
    for bad in ("guidance.T_d", "guidance.T_d=", "=1,2", "guidance.T_d=1,,2"):
        with pytest.raises(ScenarioError):
            sweep.parse_grid(bad)
    for bad in ("k", "k=x", "k=-0.1", "k=nan"):
        with pytest.raises(ScenarioError):
            sweep.parse_jitter(bad)
    args = _cli_args("paper-cooperative", "--grid", "guidance.T_d=0.1,0.2", "--seeds", "3")
    assert sweep_cli.spec_from_args(args) == SweepSpec(
        "paper-cooperative", grid=(("guidance.T_d", ("0.1", "0.2")),), seeds=3
    )
    assert args.out is None and args.workers is None and args.scheduler is None


# --------------------------------------------------------------------------------------------
# A sweep cleans up after itself: its workers, its folder, its arguments


FRIWALK = [sys.executable, "-m", "friwalk_mj.cli"]
# Runs of ~1-2 s each (unicycle plant): long enough that a run is in flight when a signal comes.
SLOW_RUNS = ["--set", "plant=unicycle", "--set", "duration=30", "--seeds", "4"]


def _start_sweep(out: Path, *extra: str, seeds: int = 4, **popen: object) -> subprocess.Popen:
    argv = [*FRIWALK, "sweep", "paper-cooperative", *SLOW_RUNS, "--seeds", str(seeds)]
    argv += ["--workers", "2"]
    return subprocess.Popen(
        [*argv, "--no-progress", "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def _finished_runs(out: Path) -> list[str]:
    """The runs whose metrics.json says finished (a run writes it first as not finished)."""
    paths = out.glob("runs/*/metrics.json")
    return sorted(p.parent.name for p in paths if json.loads(p.read_text())["status"] == "finished")


def _wait_for_a_finished_run(proc: subprocess.Popen, out: Path) -> list[psutil.Process]:
    """Wait until the sweep has finished a run (its workers are busy with the next ones) and
    return its descendant processes (workers, multiprocessing's resource tracker)."""
    deadline = time.monotonic() + 120
    while not _finished_runs(out):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no run finished in 120 s"
        time.sleep(0.05)
    children = psutil.Process(proc.pid).children(recursive=True)
    workers = [c for c in children if "spawn_main" in " ".join(c.cmdline())]
    assert len(workers) == 2, [c.cmdline() for c in children]
    return children


def _still_running(processes: list[psutil.Process], within_s: float) -> list[psutil.Process]:
    """The processes still running after ``within_s`` (a zombie has ended: nobody reaps it)."""
    deadline = time.monotonic() + within_s
    while True:
        alive = []
        for process in processes:
            try:
                if process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
                    alive.append(process)
            except psutil.NoSuchProcess:
                pass
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.05)


def _kill_all(processes: list[psutil.Process]) -> None:
    for process in processes:
        with contextlib.suppress(psutil.NoSuchProcess):
            process.kill()


def test_a_sigkilled_sweep_leaves_no_worker_and_its_folder_resumes(tmp_path: Path) -> None:
    """Workers end with their parent (else they finish their runs and wait forever, re-parented
    to PID 1); the dead sweep's lock does not stop the next sweep, which resumes."""
    out = tmp_path / "out"
    with _start_sweep(out) as proc:
        children: list[psutil.Process] = []
        try:
            children = _wait_for_a_finished_run(proc, out)
            proc.kill()
            proc.wait()
            alive = _still_running(children, within_s=5.0)
            assert not alive, [p.cmdline() for p in alive]
        finally:  # the workers first: they hold the pipes that communicate() reads to the end
            _kill_all(children)
            proc.kill()
            proc.communicate()
    done = len(_finished_runs(out))
    assert 1 <= done < 4 and (out / ".lock").exists()
    again = run_sweep(sweep_cli.spec_from_args(_cli_args("paper-cooperative", *SLOW_RUNS)), out,
                      workers=1, progress=False)  # fmt: skip
    assert (again.skipped, again.ran, again.finished) == (done, 4 - done, 4)


@pytest.mark.parametrize("how", ["SIGTERM to the sweep", "Ctrl-C (SIGINT to its group)"])
def test_a_stopped_sweep_writes_the_tables_of_the_runs_done(tmp_path: Path, how: str) -> None:
    out = tmp_path / "out"
    # 8 runs: at the signal, up to 4 are with the pool (2 running, the rest queued to it, which
    # the pool runs too), the others are cancelled.
    with _start_sweep(out, seeds=8, start_new_session=True) as proc:
        children: list[psutil.Process] = []
        try:
            children = _wait_for_a_finished_run(proc, out)
            if how.startswith("SIGTERM"):
                proc.send_signal(signal.SIGTERM)
            else:
                os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends: workers get it too
            _, err = proc.communicate(timeout=60)
        finally:
            _kill_all(children)
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted; files written for the runs done" in err and "Traceback" not in err
    done = _finished_runs(out)
    rows = _read_csv(out)
    assert 1 <= len(rows) < 8  # the runs in flight finished; the queued ones did not start
    assert sorted(r["run"] for r in rows) == done
    assert all(r["status"] == "finished" for r in rows)
    assert json.loads((out / "sweep.json").read_text())["interrupted"] is True
    assert not _still_running(children, within_s=5.0)


def test_worker_watchdog_ends_a_worker_whose_parent_died(tmp_path: Path) -> None:
    """The portable fallback of the parent-death signal: a worker thread polling getppid()."""
    script = (
        "import os, sys\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "import multiprocessing\n"
        "from friwalk_mj.sweep import backends\n"
        "if __name__ == '__main__':\n"
        "    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'),\n"
        "        initializer=backends._worker_init, initargs=(os.getpid(), False))\n"
        "    print(pool.submit(os.getpid).result(), flush=True)\n"
        "    sys.stdin.read()\n"
    )
    argv = [sys.executable, "-c", script]
    with subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) as proc:
        assert proc.stdout is not None
        worker = psutil.Process(int(proc.stdout.readline()))
        try:
            assert _still_running([worker], within_s=0.0) == [worker]
            proc.kill()
            proc.wait()
            assert not _still_running([worker], within_s=5.0)
        finally:
            _kill_all([worker])


def _main(capsys, *argv: str) -> tuple[int, str]:
    from friwalk_mj.cli import main

    status = main(list(argv))
    return status, capsys.readouterr().err


def _one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("friwalk: error: "), err
    return lines[0]


QUICK = ["--set", "plant=unicycle", "--set", "duration=2", "--workers", "1", "--no-progress"]


def test_a_folder_in_use_by_another_sweep_is_refused(tmp_path: Path, capsys) -> None:
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    holder = {"pid": 4242, "host": "rig-7", "started": "2030-01-01T00:00:00+00:00"}
    with open(out / ".lock", "w") as lock:
        lock.write(json.dumps(holder))
        lock.flush()
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        status, err = _main(capsys, "sweep", "paper-cooperative", *QUICK, "--out", str(out))
        assert status == 2
        line = _one_line_error(err)
        assert "in use by another sweep" in line and "pid 4242 on rig-7" in line
        assert not (out / "runs").exists()
    # Released (as when its process ends, however it ends): the next sweep takes the folder.
    status, _ = _main(capsys, "sweep", "paper-cooperative", *QUICK, "--out", str(out))
    assert status == 0 and len(_read_csv(out)) == 1
    assert json.loads((out / ".lock").read_text())["pid"] == os.getpid()


def test_a_different_sweep_into_a_used_folder_is_refused_unless_overwrite(
    tmp_path: Path, capsys
) -> None:
    out = str(tmp_path / "out")
    first = ["sweep", "paper-cooperative", *QUICK, "--grid", "guidance.T_d=0.02,0.5", "--out", out]
    assert _main(capsys, *first)[0] == 0
    results = (tmp_path / "out" / "results.csv").read_bytes()
    old_runs = {p.name for p in (tmp_path / "out" / "runs").iterdir()}

    other = ["sweep", "paper-cooperative", *QUICK, "--grid", "guidance.T_d=0.1", "--out", out]
    status, err = _main(capsys, *other)
    assert status == 2
    line = _one_line_error(err)
    assert "holds another sweep" in line and "grid" in line and "--overwrite" in line
    assert (tmp_path / "out" / "results.csv").read_bytes() == results
    status, err = _main(capsys, *first, "--record")  # record is part of the definition too
    assert status == 2 and "record" in _one_line_error(err)

    # The same definition resumes; --overwrite replaces the folder's contents.
    again = run_sweep(sweep_cli.spec_from_args(_cli_args(*first[1:])), out, progress=False)
    assert (again.skipped, again.ran) == (2, 0)
    assert _main(capsys, *other, "--overwrite")[0] == 0
    assert not old_runs & {p.name for p in (tmp_path / "out" / "runs").iterdir()}
    assert [r["guidance.T_d"] for r in _read_csv(tmp_path / "out")] == ["0.1"]
    definition = json.loads((tmp_path / "out" / "sweep.json").read_text())["definition"]
    assert definition["grid"] == [["guidance.T_d", ["0.1"]]]
    assert definition["base_scenario"]["name"] == "paper-cooperative"

    # A folder with files that no sweep wrote is never emptied.
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("years of work")
    status, err = _main(capsys, *other[:-1], str(tmp_path / "mine"), "--overwrite")
    assert status == 2 and "not a sweep folder" in _one_line_error(err)
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "years of work"


def test_scheduler_addresses_are_checked_by_their_form() -> None:
    check = sweep_backends.check_scheduler_address
    for good in ("tcp://10.0.0.5:8786", "tls://sched.lab:8786", "127.0.0.1:8786", "[::1]:1"):
        assert check(good) == good
    for bad, message in [
        ("tcp://:8786", "wants [SCHEME://]HOST:PORT"),
        ("tcp://host:70000", "port '70000'"),
        ("tcp://host:0", "port '0'"),
        ("http://host:8786", "scheme 'http'"),
        ("tcp://a host:8786", "wants"),
        (8786, "wants an address"),
    ]:
        with pytest.raises(sweep.SweepError, match=re.escape(message)):
            check(bad)


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("nonsense", "wants [SCHEME://]HOST:PORT"),
        ("tcp://", "wants [SCHEME://]HOST:PORT"),
        ("tcp://host:notaport", "port 'notaport'"),
    ],
)
def test_a_malformed_scheduler_address_is_refused_at_once(
    tmp_path: Path, address: str, message: str
) -> None:
    pytest.importorskip("distributed", reason="--scheduler needs the optional `distributed`")
    argv = [*FRIWALK, "sweep", "paper-cooperative", "--set", "plant=unicycle", "--no-progress"]
    done = subprocess.run(
        [*argv, "--scheduler", address, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=30,  # it used to hang 60 s in the Dask client's clean-up
    )
    assert done.returncode == 2
    assert message in _one_line_error(done.stderr)
    assert not (tmp_path / "out").exists()


def test_a_scheduler_that_does_not_answer_fails_after_the_connect_timeout(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="--scheduler needs the optional `distributed`")
    import socket

    with socket.socket() as silent:  # accepts connections and never says a word
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        argv = [*FRIWALK, "sweep", "paper-cooperative", "--set", "plant=unicycle"]
        done = subprocess.run(
            [*argv, "--no-progress", "--scheduler", address, "--out", str(tmp_path / "out")],
            capture_output=True,
            text=True,
            timeout=40,
        )
    assert done.returncode == 2
    assert f"did not answer within {sweep_backends.CONNECT_TIMEOUT_S:g} s" in _one_line_error(
        done.stderr
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        ("guidance.T_d=0.5,0.5", "lists 0.5 more than once"),
        ("guidance.T_d=0.5,0.50", "give the same scenario"),
    ],
)
def test_a_repeated_grid_value_is_refused(tmp_path: Path, capsys, grid: str, message: str) -> None:
    out = tmp_path / "out"
    status, err = _main(capsys, "sweep", "paper-cooperative", *QUICK, "--grid", grid, "--out",
                        str(out))  # fmt: skip
    assert status == 2 and message in _one_line_error(err)
    assert not out.exists()


def test_too_many_runs_are_refused_before_any_is_listed(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    status, err = _main(capsys, "sweep", "paper-cooperative", "--seeds", "100000000000",
                        "--out", str(tmp_path / "out"))  # fmt: skip
    assert status == 2 and "100000000000 runs" in _one_line_error(err)
    assert not (tmp_path / "out").exists()

    def no_listing(*args: object, **kwargs: object) -> None:
        raise AssertionError("the run list is being built")

    monkeypatch.setattr(sweep_spec.scenarios, "load", no_listing)  # the first step of the list
    monkeypatch.setattr(sweep_spec, "RunSpec", no_listing)
    with pytest.raises(sweep.SweepError, match="more than the 1000000 a sweep may have"):
        expand(SweepSpec("paper-cooperative", seeds=100_000_000_000))
    grid = tuple((f"person.gains.k{i}", tuple(str(v) for v in range(100))) for i in (1, 2, 3, 4))
    with pytest.raises(sweep.SweepError, match="100000000 runs"):
        expand(SweepSpec("paper-cooperative", grid=grid))


def _table(out: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in ("wall_time_s", "realtime_factor")}
            for row in _read_csv(out)]  # fmt: skip


def test_batched_sweeps_give_the_files_of_one_run_at_a_time(tmp_path: Path) -> None:
    """MuJoCo runs in batches (4 per job in this process, 2 per job on 2 workers) give the rows
    and run files of the sweep run one at a time, a tipped-over walker's failure included; a
    resumed batched sweep runs nothing."""
    spec = _spec(
        plant="mujoco",
        grid=(("faults.push.force", ("0", "400")),),
        seeds=8,
        overrides=("duration=1.5", "plant=mujoco", "faults.push.kind=spike",
                   "faults.push.start=0.5"),
    )  # fmt: skip
    alone = run_sweep(spec, tmp_path / "alone", workers=1, batch=1, progress=False)
    batched = run_sweep(spec, tmp_path / "batched", workers=1, batch=16, progress=False)
    pooled = run_sweep(spec, tmp_path / "pooled", workers=2, batch=16, progress=False)
    assert alone.failed == 8 and alone.finished == 8
    for other in (batched, pooled):
        assert _table(other.out_dir) == _table(alone.out_dir)
        for run in alone.runs:
            a, b = _metrics(alone.out_dir, run.id), _metrics(other.out_dir, run.id)
            for key in ("wall_time_s", "realtime_factor", "traceback"):
                a.pop(key, None), b.pop(key, None)
            assert a == b, run.id
    for result, size in ((alone, 1), (batched, 16), (pooled, 16)):
        assert json.loads((result.out_dir / "sweep.json").read_text())["batch"] == size
    again = run_sweep(spec, tmp_path / "batched", workers=1, batch=16, progress=False)
    assert (again.ran, again.skipped) == (0, 16)


def test_a_bad_batch_size_is_refused_before_anything_runs(tmp_path: Path) -> None:
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ScenarioError, match="batch"):
            run_sweep(_spec(), tmp_path / "x", batch=bad, progress=False)  # type: ignore[arg-type]
    assert not (tmp_path / "x").exists()


def test_a_sweep_resumed_after_its_controller_file_was_edited_is_refused(tmp_path: Path) -> None:
    """The runs done ran the old code: resuming would mix two controllers in one table."""
    file = tmp_path / "ctrl.py"
    file.write_text(
        "def make(context):\n    return Steer()\nclass Steer:\n    def step(self, obs):\n        return (0.0, 0.0)\n"
    )
    spec = _spec(grid=(("controller", (f"{file}:make", "paper")),), seeds=1, jitter=())
    out = tmp_path / "out"
    assert run_sweep(spec, out, progress=False).ran == 2
    assert run_sweep(spec, out, progress=False).skipped == 2  # unchanged: resumes
    file.write_text(file.read_text().replace("(0.0, 0.0)", "(0.1, 0.1)"))
    with pytest.raises(
        sweep.SweepError, match=rf"its own_files \({re.escape(str(file))}\) differs"
    ):
        run_sweep(spec, out, progress=False)
    assert run_sweep(spec, out, progress=False, overwrite=True).ran == 2


def test_a_relative_file_in_set_or_grid_is_the_same_file_for_every_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run's overrides carry the file's absolute path: a worker started in another folder
    (a Dask worker, say) runs the file the sweep hashed, not one of its own folder."""
    (tmp_path / "sub").mkdir()
    controller = tmp_path / "sub" / "ctrl.py"
    controller.write_text("def make(context):\n    return None\n")
    monkeypatch.chdir(tmp_path)
    runs = expand(_spec(grid=(("controller", ("sub/ctrl.py:make", "paper")),), seeds=1))
    assert f"controller={controller}:make" in runs[0].overrides
    monkeypatch.chdir(tmp_path / "sub")
    assert sweep_spec.resolve(runs[0]).controller == f"{controller}:make"
    assert sweep_spec.own_files(runs) == {
        str(controller): sweep_spec._content_hash(str(controller))
    }


def test_a_folder_of_an_earlier_version_is_said_to_be_one(tmp_path: Path) -> None:
    spec = _spec(seeds=1, jitter=(), grid=())
    assert run_sweep(spec, tmp_path, progress=False).ran == 1
    manifest = json.loads((tmp_path / "sweep.json").read_text())
    del manifest["definition"]["own_files"]  # as a sweep of an earlier version stored it
    (tmp_path / "sweep.json").write_text(json.dumps(manifest))
    with pytest.raises(sweep.SweepError, match=r"written by an earlier version .*no own_files"):
        run_sweep(spec, tmp_path, progress=False)
