"""``friwalk sweep``: a scenario over a cartesian grid of parameters times seeds.

Each run is a normal run (``runs/<id>/metrics.json``, ``scenario.json``,
``timeseries.parquet``, optionally its recording) of the scenario with dotted overrides, in this order: the sweep's ``--set`` overrides,
the grid point's values, ``seed=<run seed>``, then the jittered values. Any scenario field is a
grid or jitter key (``person.gains.v_d``, ``sensors.pose_noise_xy``, ``walker.payload_mass``...).

Decisions:

- Order: grid points in ``itertools.product`` order of the grid as given (last key fastest), then
  seed index. Results are always written in this order, never in completion order, so the files
  do not depend on the number of workers or the backend.
- Seeds: run seed = first word of ``numpy.random.SeedSequence(base, spawn_key=(i,))`` with
  ``base`` the scenario's seed (after ``--set``) and ``i`` the seed index. Seed index i has the
  same seed at every grid point (common random numbers: grid points are compared on the same
  people, disturbances and sensor noise).
- Jitter (``KEY=REL``): the run's value of KEY is v (1 + REL u), u ~ U(-1, 1), one u per jitter
  key in the order given, from a generator seeded with ``SeedSequence(run seed,
  spawn_key=(JITTER_STREAM,))``: a stream of its own, independent of the run's person and sensor
  streams. Like the seed, it depends on the seed index only, so each grid point sees the same
  population. The drawn values are columns ``jitter:KEY`` of ``results.csv``. A drawn value is
  a real number: an integer field is refused up front (sweep it with ``--grid``), not rounded.
- Run id (its directory name): readable grid values and seed index, then 10 hex digits of a
  BLAKE2b hash of the scenario name and the run's full override list. Changing any argument that
  changes a run changes its id, so resuming never reuses a run made with other parameters.
- Resume: a run whose ``metrics.json`` says ``finished`` or ``failed`` is not run again (an
  ``interrupted`` run, or one with no metrics, is). Each metrics.json is written atomically.
- Failures: an exception in a run (``RunAborted`` or any other) makes a ``failed`` run with its
  ``error``; the sweep goes on. So does a ``SystemExit`` or ``KeyboardInterrupt`` that the run's
  own code raises (a user's controller): only SIGINT or SIGTERM to the sweep's process stops the
  sweep (``backends`` module docstring), whatever the workers and the batch size. A worker
  process that dies (a crash in native code) breaks a local pool: the runs that were in flight
  are then retried one by one, each in a fresh process, and the one whose process dies again is
  recorded as failed.
- Reproducible files: ``results.csv`` and ``summary.csv`` hold no wall-clock figures (those are in
  ``timing.csv``), so 1 worker, N workers and Dask give byte-identical files.
- Workers: local runs use a process pool (``spawn``: no fork of a threaded parent), ``workers``
  processes (default: the CPUs this process may use); 1 worker runs in this process. Workers
  ignore Ctrl-C: on Ctrl-C (or SIGTERM to ``friwalk``) the sweep cancels the queued runs, lets
  the runs in flight finish, writes its files and raises KeyboardInterrupt; running it again
  resumes. Workers end when the sweep process dies (``backends`` module docstring): a killed
  sweep leaves no process behind.
- Dask (``scheduler="tcp://HOST:PORT"``, optional dependency ``distributed``): the same per-run
  function through ``client.submit``. Workers write the run directories, so the output folder
  must be at the same path on every worker (one machine, or a shared file system); metrics.json
  is also written on this side when it is not visible here, so results.csv and resume still work.
  A malformed address is refused at once, one that does not answer after
  ``backends.CONNECT_TIMEOUT_S``.
- The folder (``folder`` module docstring): one sweep at a time (``OUT/.lock``; a second sweep
  stops with SweepError naming the holder), and only the sweep it was made for: its definition
  (``spec.definition``: scenario, base scenario, grid, seeds, overrides, jitter, record) is
  stored in sweep.json before any run; another sweep is refused unless ``overwrite``, which
  empties the folder first.

Outputs in the sweep folder: ``runs/<id>/``, ``results.csv`` (one row per run: id, status,
error, grid point, seed, jittered values, every metric but the wall-clock ones), ``timing.csv``
(wall time per run), ``summary.csv`` and ``summary.md`` (per grid point: median and interquartile
range of the main metrics over finished runs), ``summary.png``, ``sweep.json`` (the spec, the run
list and the sweep's wall time).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from friwalk_mj.files import write_json
from friwalk_mj.sweep.backends import check_backend
from friwalk_mj.sweep.engine import DONE_STATUSES, Execution, check_batch, execute_runs
from friwalk_mj.sweep.outputs import _row, write_outputs
from friwalk_mj.sweep.spec import (
    RunSpec,
    SweepError,
    SweepSpec,
    definition,
    expand,
    jitter_draws,
    parse_grid,
    parse_jitter,
    resolve,
    run_seed,
    split_values,
)

__all__ = [
    "DONE_STATUSES",
    "RunSpec",
    "SweepError",
    "SweepResult",
    "SweepSpec",
    "definition",
    "expand",
    "jitter_draws",
    "parse_grid",
    "parse_jitter",
    "resolve",
    "run_seed",
    "run_sweep",
    "split_values",
]


@dataclass(frozen=True)
class SweepResult:
    """A sweep's outcome: every run and its row of results.csv, in run order.

    ``rows`` holds the runs that have a result (all of them unless the sweep was interrupted);
    ``skipped`` counts the runs found done and not run again, ``ran`` those run this time.
    """

    out_dir: Path
    runs: tuple[RunSpec, ...]
    rows: tuple[dict[str, Any], ...]
    skipped: int
    ran: int
    wall_time_s: float
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def finished(self) -> int:
        return sum(row["status"] == "finished" for row in self.rows)

    @property
    def failed(self) -> int:
        return sum(row["status"] == "failed" for row in self.rows)


# --------------------------------------------------------------------------------------------
# The sweep


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    batch: int | None = None,
) -> SweepResult:
    """Run every run of ``spec`` not already done in ``out_dir`` and write the sweep's files.

    Args:
        spec: the sweep.
        out_dir: sweep folder; runs go to ``out_dir/runs/<id>/``.
        workers: local processes (default: the CPUs available; 1 runs in this process).
            Not used with ``scheduler``.
        scheduler: a Dask scheduler address (``tcp://HOST:PORT``) to run on instead.
        progress: show a progress bar (stderr).
        overwrite: empty ``out_dir`` first if it holds another sweep (or this one).
        batch: runs stepped in lockstep per worker (``friwalk_mj.batch``; default
            ``engine.DEFAULT_BATCH``; 1: one run at a time). The results do not depend on it.

    Raises:
        ScenarioError: a bad scenario name, grid key or value, jitter or seed count, workers or
            scheduler address, before anything runs.
        SweepError: the scheduler does not answer, or ``out_dir`` is in use by another sweep or
            holds another sweep (and not ``overwrite``); nothing has run then.
        KeyboardInterrupt: Ctrl-C; the files are written for the runs done so far first.
    """
    check_backend(workers, scheduler)
    check_batch(batch)
    runs = expand(spec)
    out = Path(out_dir).resolve()
    files: dict[str, Path] = {}
    defined = definition(spec, runs)

    def write(execution: Execution) -> None:
        by_id = {run.id: run for run in runs}
        rows = [_row(by_id[i], payload) for i, payload in execution.payloads.items()]
        files.update(write_outputs(spec, runs, rows, out))
        write_json(
            out / "sweep.json",
            execution.manifest(defined, spec, runs, base_scenario=defined["base_scenario"]),
        )
        files["sweep.json"] = out / "sweep.json"

    execution = execute_runs(
        runs,
        out,
        write,
        manifest="sweep.json",
        definition=defined,
        overwrite=overwrite,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        batch=batch,
        record=spec.record,
        label=f"sweep {spec.scenario}",
    )
    by_id = {run.id: run for run in runs}
    return SweepResult(
        out_dir=out,
        runs=tuple(runs),
        rows=tuple(_row(by_id[i], p) for i, p in execution.payloads.items()),
        skipped=execution.skipped,
        ran=execution.ran,
        wall_time_s=execution.wall_time_s,
        files=files,
    )
