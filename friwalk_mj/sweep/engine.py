"""The engine under sweeps and leagues: run a list of runs, skipping those already done, on a
backend, and hand every run's metrics.json content to the caller's writer, even when stopped.

Order of the checks, so that a mistake costs nothing: the backend arguments (the form of a
scheduler address) before anything, the scheduler's answer before the folder is touched, the
folder's lock and definition (``folder.claim``: one sweep at a time, only the sweep it was made
for) before any run. The lock is held until the writer has written the files.
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from friwalk_mj.files import write_json
from friwalk_mj.sweep.backends import (
    Job,
    _dask,
    _in_process,
    _local_pool,
    check_backend,
    connect_scheduler,
    default_workers,
    execute_job,
    noting_signals,
    read_metrics,
)
from friwalk_mj.sweep.folder import claim
from friwalk_mj.sweep.spec import RunSpec, SweepError

DONE_STATUSES = ("finished", "failed")
# Runs per batch by default: 1, one run at a time on the scalar loop, until the batched engine
# pays. Its walkers' ticks still run per walker (only the physics is batched), and side by side
# it measured 0.8-1.0x the per-run loop on one worker (BENCHMARKS.md, "Batched engine"); the
# results are the same either way, so batching is asked for with --batch N.
DEFAULT_BATCH = 1


def check_batch(batch: object) -> None:
    """SweepError unless ``batch`` is None or a whole number >= 1."""
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise SweepError(f"batch must be a whole number >= 1, got {batch!r}")


# Jobs per worker at least, when batches are cut: a stopped sweep finishes the jobs in flight
# (two per worker) and a sweep's tail is one job per worker, so a few jobs per worker keep both
# short, and balance the workers, at the cost of smaller batches in small sweeps only.
JOBS_PER_WORKER = 4


def jobs(runs: Sequence[RunSpec], batch: int, workers: int) -> list[Job]:
    """``runs`` in order, cut into batches of at most ``batch`` runs, smaller when that gives
    each of ``workers`` at least ``JOBS_PER_WORKER`` of them."""
    size = max(1, min(batch, len(runs) // (JOBS_PER_WORKER * max(1, workers))))
    return [tuple(runs[i : i + size]) for i in range(0, len(runs), size)]


@dataclass(frozen=True)
class Execution:
    """What a batch of runs did.

    ``payloads`` maps the id of every run that has a result (all of them unless stopped) to its
    metrics.json content; ``skipped`` counts the runs found done and not run again, ``ran``
    those run this time; ``batch`` is the batch size asked for (``--batch``; jobs may be
    smaller: :func:`jobs`).
    """

    payloads: dict[str, dict[str, Any]]
    skipped: int
    ran: int
    wall_time_s: float
    backend: str
    workers: int | None
    scheduler: str | None
    interrupted: bool
    batch: int

    def manifest(
        self, definition: dict[str, Any], spec: Any, runs: Sequence[RunSpec], **extra: Any
    ) -> dict[str, Any]:
        """The content of a sweep's or league's manifest (``sweep.json``, ``league.json``): its
        ``definition``, its ``spec`` (a dataclass), ``extra`` entries, the runs' ids and overrides
        and how this execution went."""
        return {
            "definition": definition,
            "spec": asdict(spec),
            **extra,
            "runs": [{"id": run.id, "overrides": list(run.overrides)} for run in runs],
            "backend": self.backend,
            "workers": self.workers,
            "scheduler": self.scheduler,
            "batch": self.batch,
            "skipped": self.skipped,
            "ran": self.ran,
            "interrupted": self.interrupted,
            "wall_time_s": self.wall_time_s,
        }


Writer = Callable[[Execution], None]


def execute_runs(
    runs: Sequence[RunSpec],
    out: Path,
    writer: Writer,
    *,
    manifest: str,
    definition: dict[str, Any],
    overwrite: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    record: bool = False,
    label: str = "sweep",
    batch: int | None = None,
) -> Execution:
    """Run every run not already done in ``out`` (``out/runs/<id>/``) and call ``writer`` with
    the outcome, also when Ctrl-C stops it (the runs done so far; then it re-raises).

    Args:
        runs: the runs, in the order their results are reported.
        out: the sweep's folder, taken for this sweep by ``folder.claim``.
        writer: writes the caller's files from the outcome (``manifest`` among them, with
            ``definition``).
        manifest: the caller's file that stores the definition (``sweep.json``).
        definition: what decides the runs (``folder`` module docstring).
        overwrite: empty a folder that holds another sweep instead of refusing it.
        workers: local processes (default: the CPUs available; 1 runs in this process).
        scheduler: a Dask scheduler address (``tcp://HOST:PORT``) to run on instead.
        progress: show a progress bar (stderr), titled ``label``.
        record: keep each run's recording.rrd.
        batch: runs stepped in lockstep per worker (``friwalk_mj.batch``; default
            :data:`DEFAULT_BATCH`, fewer when there are fewer runs per worker; 1: each run
            alone on the scalar loop). The results do not depend on it.

    Any exception a run raises is that run's failure, a ``SystemExit`` or ``KeyboardInterrupt``
    its own code raises too; only SIGINT or SIGTERM to this process stops the sweep
    (``backends.noting_signals``), the same on every backend, with any workers and batch.

    Raises:
        SweepError: bad workers or scheduler, a scheduler that does not answer, a folder in use
            or holding another sweep; nothing has run then.
        KeyboardInterrupt: Ctrl-C or SIGTERM; ``writer`` has written the runs done first.
    """
    check_backend(workers, scheduler)
    check_batch(batch)
    client = connect_scheduler(scheduler) if scheduler is not None else None
    try:
        # Noted, so that a KeyboardInterrupt a run raises itself is its failure, not a Ctrl-C.
        with noting_signals(), claim(out, manifest, definition, overwrite):
            return _execute(
                runs,
                out / "runs",
                writer,
                client,
                scheduler,
                workers,
                progress,
                record,
                label,
                DEFAULT_BATCH if batch is None else batch,
            )
    finally:
        if client is not None:
            client.close()


def _execute(
    runs: Sequence[RunSpec],
    runs_dir: Path,
    writer: Writer,
    client: Any,
    scheduler: str | None,
    workers: int | None,
    progress: bool,
    record: bool,
    label: str,
    batch: int,
) -> Execution:
    runs_dir.mkdir(parents=True, exist_ok=True)

    payloads: dict[str, dict[str, Any]] = {}
    todo: list[RunSpec] = []
    for run in runs:
        payload = read_metrics(runs_dir / run.id / "metrics.json")
        if payload is not None and payload.get("status") in DONE_STATUSES:
            payloads[run.id] = payload
        else:
            todo.append(run)
    skipped = len(payloads)

    call = functools.partial(execute_job, runs_dir=str(runs_dir), record=record)
    n_workers: int | None
    if client is not None:
        backend = "dask"
        results = _dask(jobs(todo, batch, 1), call, client)
        n_workers = None
    else:
        n_workers = min(workers or default_workers(), max(1, len(todo)))
        backend = "in-process" if n_workers == 1 else "process-pool"
        work = jobs(todo, batch, n_workers)
        results = _in_process(work, call) if n_workers == 1 else _local_pool(work, call, n_workers)

    start = time.perf_counter()
    ran = done = failed = 0
    interrupted = False
    bar = _progress_bar(len(todo), skipped, len(runs), label, progress)
    try:
        for run, payload in results:
            metrics_path = runs_dir / run.id / "metrics.json"
            if not metrics_path.exists():  # a worker that cannot write here, or died
                write_json(metrics_path, payload)
            payloads[run.id] = payload
            ran += 1
            done += payload.get("status") == "finished"
            failed += payload.get("status") == "failed"
            if bar is not None:
                bar.set_postfix(done=done, failed=failed, refresh=False)
                bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        close = getattr(results, "close", None)
        if close is not None:
            close()  # a pool's shutdown, the cancel of a Dask run's futures
        if bar is not None:
            bar.close()
        if interrupted:  # runs that finished while the batch stopped: on disk, not yet seen
            for run in todo:
                payload = read_metrics(runs_dir / run.id / "metrics.json")
                if run.id not in payloads and payload and payload.get("status") in DONE_STATUSES:
                    payloads[run.id] = payload
        execution = Execution(
            payloads={run.id: payloads[run.id] for run in runs if run.id in payloads},
            skipped=skipped,
            ran=ran,
            wall_time_s=time.perf_counter() - start,
            backend=backend,
            workers=n_workers,
            scheduler=scheduler,
            interrupted=interrupted,
            batch=batch,
        )
        writer(execution)
    return execution


def _progress_bar(todo: int, skipped: int, total: int, name: str, enabled: bool) -> Any:
    if not enabled or todo == 0:
        return None
    from tqdm import tqdm

    desc = f"{name}" + (f" ({skipped}/{total} already done)" if skipped else "")
    bar = tqdm(total=todo, desc=desc, unit="run", dynamic_ncols=True, file=sys.stderr)
    bar.set_postfix(done=0, failed=0, refresh=False)
    return bar
