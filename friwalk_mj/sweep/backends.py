"""Where a sweep's runs run: in this process, on a local process pool or on a Dask cluster.

Each backend yields (run, metrics.json content) in completion order; the sweep writes its files
in run order whatever that order was.

Decisions:

- Local workers end when the sweep process dies (SIGKILL, a crash, the OOM killer), so they do
  not finish their runs and then wait forever for work, re-parented to PID 1. On Linux each
  worker asks for SIGKILL at its parent's death (``prctl(PR_SET_PDEATHSIG)``, through ctypes);
  elsewhere a daemon thread in each worker polls ``os.getppid()`` every ``PARENT_POLL_S`` and
  ends the worker once it differs from the parent's pid captured at start (the parent's death
  re-parents it). A worker killed mid-run leaves no metrics.json (files are written atomically),
  so resuming runs that run again. Linux sends the signal when the *thread* that started the
  worker ends: the workers are started by the thread that runs the sweep, which outlives them.
  Windows does not re-parent, so there the workers still outlive a killed sweep.
- What a run raises is its failure, whatever it is: an exception, and also a ``SystemExit`` or a
  ``KeyboardInterrupt`` that its own code (a user's controller) raises, unless a signal stopped
  the sweep. A ``KeyboardInterrupt`` is a Ctrl-C only when SIGINT or SIGTERM reached the sweep's
  process: ``noting_signals`` (around a sweep, in its process) notes them before their handlers
  run. Workers ignore SIGINT and note nothing, so there any of them is the run's. A run that
  raised one of these in a batch stopped the batched loop's every walker: its runs still
  running run again, each alone, where it fails alone.
- Dask: ``--scheduler`` must read ``[SCHEME://]HOST:PORT`` (scheme tcp, tls, ws or wss; port
  1-65535); anything else is refused at once, before distributed is imported. A well-formed
  address must then answer Dask's ``identity`` call within ``CONNECT_TIMEOUT_S``, asked from a
  thread of its own; only then is the ``Client`` made. (A ``Client`` made on an address that
  does not answer, or answers something else, hangs in its constructor or in its clean-up.)
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

from friwalk_mj.files import read_json, write_json
from friwalk_mj.sweep.spec import RunSpec, SweepError, resolve

if TYPE_CHECKING:
    from friwalk_mj.loop import RunAborted

# <linux/prctl.h>: the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1
# How often a worker without PR_SET_PDEATHSIG checks that its parent lives [s].
PARENT_POLL_S = 0.5
# How long a Dask scheduler has to answer [s]: one on the network answers in milliseconds; this
# leaves room for a TLS handshake and a busy scheduler, and is short enough to wait for.
CONNECT_TIMEOUT_S = 5.0
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
_SCHEDULER_FORM = "[SCHEME://]HOST:PORT, e.g. tcp://10.0.0.5:8786"

# Thread-pool sizes of numerical libraries: 1 in local workers (as Dask's nanny sets them).
THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)


class _SignalNote:
    """The SIGINT or SIGTERM that reached this process while a sweep ran in it
    (:func:`noting_signals`), or None."""

    def __init__(self) -> None:
        self.received: int | None = None


_SIGNALS = _SignalNote()
_NOTED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def noting_signals() -> Iterator[None]:
    """Note SIGINT and SIGTERM in this process while the block runs, then hand them to the
    handler they had (Python's, or ``friwalk``'s: it raises KeyboardInterrupt), so that a
    ``KeyboardInterrupt`` a run raises itself is told from a Ctrl-C (:func:`stopped_by_signal`).

    A signal without a Python handler (ignored, or the default action of SIGTERM: the process
    ends) is left as it is. Outside the main thread no handler can be set, and no signal's
    KeyboardInterrupt reaches the thread either.
    """
    saved = _SIGNALS.received
    _SIGNALS.received = None
    previous: dict[int, Callable[[int, Any], Any]] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _NOTED_SIGNALS:
            handler = signal.getsignal(sig)
            if callable(handler):
                previous[sig] = handler

        def note(signum: int, frame: Any) -> None:
            _SIGNALS.received = signum
            previous[signum](signum, frame)

        for signum in previous:
            signal.signal(signum, note)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _SIGNALS.received = saved


def stopped_by_signal() -> bool:
    """Whether SIGINT or SIGTERM reached this process during the sweep (:func:`noting_signals`)."""
    return _SIGNALS.received is not None


def _own(error: BaseException) -> bool:
    """Whether ``error``, raised by a run, is that run's failure: any ``Exception``, and any
    other (``SystemExit``, ``KeyboardInterrupt``...) unless a signal is stopping the sweep."""
    return isinstance(error, Exception) or not stopped_by_signal()


# --------------------------------------------------------------------------------------------
# One run (the same function on every backend)


def read_metrics(path: Path) -> dict[str, Any] | None:
    """A run's metrics.json as a dict, or None when it is missing or unreadable."""
    data = read_json(path)
    return data if isinstance(data, dict) else None


def execute(run: RunSpec, runs_dir: str, record: bool) -> dict[str, Any]:
    """Run one sweep run into ``runs_dir/<id>/`` and return its metrics.json content.

    Never raises for a failed run: any exception becomes ``status: failed`` with ``error`` and
    ``traceback`` (the runner's for a ``RunAborted``), written to metrics.json like a normal run's,
    and so does a ``SystemExit`` or ``KeyboardInterrupt`` the run raises itself (module
    docstring); only one that a signal to the sweep caused goes on out (a ``KeyboardInterrupt``
    the loop caught then gives ``status: interrupted``).
    """
    from friwalk_mj.loop import RunAborted
    from friwalk_mj.runner import run as run_scenario

    run_dir = _cleared(Path(runs_dir) / run.id)
    metrics_path = run_dir / "metrics.json"
    try:
        scenario = resolve(run)
        run_scenario(scenario, run_dir, record=record, keep_series=False, overwrite=True)
    except RunAborted as aborted:
        # The runner wrote metrics.json with status, error and the partial metrics.
        if aborted.status == "interrupted" and not stopped_by_signal():
            return _interrupted_itself(aborted, metrics_path)
    except BaseException as error:
        if not _own(error):
            raise
        return _failure(error, metrics_path)
    written = read_metrics(metrics_path)
    if written is None:
        return {"status": "failed", "error": f"no readable metrics.json in {run_dir}"}
    return written


def _cleared(run_dir: Path) -> Path:
    """``run_dir`` without what an earlier, unfinished attempt left in it (the sweep owns its
    run folders and runs only unfinished runs), so that a run that fails before its first
    tick leaves its error alone, not beside an earlier attempt's files."""
    if run_dir.is_dir():
        shutil.rmtree(run_dir)
    return run_dir


def _error_text(error: BaseException) -> str:
    """``error`` for the ``error`` column; one that is no ``Exception`` says whose it was."""
    if isinstance(error, Exception):
        return f"{type(error).__name__}: {error}"
    said = f": {error}" if str(error) else ""
    return f"{type(error).__name__}{said} (raised inside the run)"


def _failure(error: BaseException, metrics_path: Path) -> dict[str, Any]:
    """The metrics.json content of a run that raised ``error`` (with the traceback being
    handled), written where it can be."""
    payload = {
        "status": "failed",
        "error": _error_text(error),
        "traceback": traceback.format_exc(),
    }
    _write_payload(metrics_path, payload)
    return payload


def _interrupted_itself(aborted: RunAborted, metrics_path: Path) -> dict[str, Any]:
    """The metrics.json content of a run whose own code raised the ``KeyboardInterrupt`` that
    the loop reported as ``aborted`` (status interrupted, with no signal to the sweep): the
    runner's content, partial metrics and all, as a failure."""
    cause = aborted.cause
    payload = {
        **(read_metrics(metrics_path) or {}),
        "status": "failed",
        "error": _error_text(cause),
        "traceback": "".join(traceback.format_exception(cause)),
    }
    _write_payload(metrics_path, payload)
    return payload


def _write_payload(metrics_path: Path, payload: dict[str, Any]) -> None:
    try:
        write_json(metrics_path, payload)
    except OSError:
        pass  # not writable from here: the sweep writes it on its side


Job = tuple[RunSpec, ...]
"""Runs that go to a worker together: one, or a batch run in lockstep."""


def execute_job(job: Job, runs_dir: str, record: bool) -> list[dict[str, Any]]:
    """Run a job's runs and return their metrics.json contents, in order: one run as
    :func:`execute` (the scalar loop), several as :func:`execute_batch`."""
    if len(job) == 1:
        return [execute(job[0], runs_dir, record)]
    return execute_batch(job, runs_dir, record)


def execute_batch(runs: Sequence[RunSpec], runs_dir: str, record: bool) -> list[dict[str, Any]]:
    """Run ``runs`` in lockstep (``friwalk_mj.batch``) into ``runs_dir/<id>/``, each with the
    files :func:`execute` gives it, written as each run ends; return their metrics.json
    contents in order. A run that cannot start, or fails, is that run's failure only.

    A ``KeyboardInterrupt`` or ``SystemExit`` that a run raises itself (no signal to the sweep:
    module docstring) stops the batched loop, every walker still running with it; those runs
    are then run again, each alone (:func:`execute`), so that the one that raised it fails
    alone and the others give what they give in any batch."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.loop import Outcome, run_loops
    from friwalk_mj.loop import ClosedLoop, RunAborted, RunResult
    from friwalk_mj.runner import RunFiles

    payloads: dict[int, dict[str, Any]] = {}
    started: list[tuple[int, RunFiles, ClosedLoop]] = []

    def close_unfinished() -> None:
        for k, files, _ in started:
            if k not in payloads:
                with contextlib.suppress(Exception):
                    files.close()

    for k, run in enumerate(runs):
        run_dir = _cleared(Path(runs_dir) / run.id)
        files = None
        try:
            scenario = resolve(run)
            loop = make_loop(scenario)  # set up before any file, as friwalk_mj.runner.run does
            files = RunFiles(scenario, run_dir, record=record, overwrite=True)
            started.append((k, files, loop))
        except BaseException as error:
            if files is not None:
                with contextlib.suppress(Exception):
                    files.close()
            if not _own(error):
                close_unfinished()
                raise
            payloads[k] = _failure(error, run_dir / "metrics.json")

    def done(i: int, outcome: Outcome) -> None:
        k, files, _ = started[i]
        metrics_path = Path(runs_dir) / runs[k].id / "metrics.json"
        try:
            if isinstance(outcome, RunAborted):
                files.aborted(outcome)
                files.close()
            else:
                files.close()
                if not isinstance(outcome, RunResult):
                    raise outcome
                files.finished(outcome)
        except Exception as error:
            payloads[k] = _failure(error, metrics_path)
            return
        written = read_metrics(metrics_path)
        if written is None:
            written = {"status": "failed", "error": f"no readable {metrics_path}"}
        payloads[k] = written

    try:
        run_loops(
            [loop for _, _, loop in started],
            [files.sinks for _, files, _ in started],
            keep_series=False,
            on_done=done,
        )
    except BaseException as error:  # a SystemExit a walker's code raised, or a signal's
        close_unfinished()
        if not _own(error):
            raise
    stopped = [
        k
        for k in range(len(runs))
        if k not in payloads
        or (payloads[k].get("status") == "interrupted" and not stopped_by_signal())
    ]
    for k in stopped:
        if stopped_by_signal():  # a Ctrl-C during these: the runs left wait for a resume
            payloads[k] = {"status": "interrupted", "error": "stopped before it ran again"}
            continue
        payloads[k] = execute(runs[k], runs_dir, record)
    return [payloads[k] for k in range(len(runs))]


def _lost(error: BaseException) -> dict[str, Any]:
    return {"status": "failed", "error": _error_text(error)}


# --------------------------------------------------------------------------------------------
# Backends: each yields (run, metrics.json content) in completion order.

Call = Callable[[Job], list[dict[str, Any]]]


def _worker_init(parent: int, death_signal: bool = True) -> None:
    """Set up a local worker of the sweep process ``parent``: no Ctrl-C, ends with its parent
    (``death_signal=False``: by the watchdog thread only, the fallback where prctl is missing)."""
    # Ctrl-C reaches the whole process group; the parent decides (cancel queued, finish running).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if death_signal and _die_with_parent():
        if os.getppid() != parent:  # it died before the signal was asked for
            os._exit(1)
        return
    threading.Thread(
        target=_watch_parent, args=(parent,), name="friwalk-parent-watch", daemon=True
    ).start()


def _die_with_parent() -> bool:
    """Ask Linux for SIGKILL when the parent dies; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)  # at once, from this thread: the run in flight is abandoned, as on SIGKILL


def _ping() -> int:
    return os.getpid()


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Environment for spawned workers: one BLAS/OpenMP thread each, unless the user set them.

    A run's linear algebra is too small for BLAS threads, which only spin: a process per CPU
    with one BLAS thread per CPU each oversubscribed the CPUs (measured: two runs side by side
    20 % slower each, 1.5x instead of 1.8x for 2 workers). ``friwalk_mj/__init__.py`` sets the
    same default, but only if it is imported before numpy; a worker re-imports its parent's main
    module first. A spawned process copies the environment as it starts, so it is changed here
    only while the workers start.
    """
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool whose workers have started and imported this module (else SweepError).

    One ping per worker: each submit to a pool without an idle worker spawns one, so the workers
    start (import numpy, MuJoCo...) side by side, all of them here, in ``_worker_environment``.
    """
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )
    try:
        with _worker_environment():
            for ping in [pool.submit(_ping) for _ in range(workers)]:
                ping.result()
    except BrokenProcessPool:
        pool.shutdown(wait=True, cancel_futures=True)
        raise SweepError(
            "sweep worker processes die as they start; a script that runs a sweep with "
            "workers > 1 must call it under `if __name__ == '__main__':` (processes are spawned)"
        ) from None
    return pool


def _in_process(jobs: Iterable[Job], call: Call) -> Iterator[tuple[RunSpec, dict[str, Any]]]:
    for job in jobs:
        payloads = call(job)
        yield from zip(job, payloads, strict=True)
        if any(p.get("status") == "interrupted" for p in payloads):  # Ctrl-C caught by the loop
            raise KeyboardInterrupt


def _isolated(run: RunSpec, call: Call) -> dict[str, Any]:
    pool = _spawn_pool(1)
    try:
        return pool.submit(call, (run,)).result()[0]
    except BrokenProcessPool as error:
        return {"status": "failed", "error": f"worker process died running it ({error})"}
    except BaseException as error:  # what the worker raised (module docstring)
        if not _own(error):
            raise
        return _lost(error)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _local_pool(
    jobs: Sequence[Job], call: Call, workers: int
) -> Iterator[tuple[RunSpec, dict[str, Any]]]:
    pending = deque(jobs)
    suspects: list[RunSpec] = []
    while pending or suspects:
        for run in suspects:  # in flight when a worker died: one at a time, each alone
            yield run, _isolated(run, call)
        suspects = []
        if not pending:
            break
        pool = _spawn_pool(workers)
        inflight: dict[Any, Job] = {}
        try:
            while pending or inflight:
                while pending and len(inflight) < 2 * workers:
                    job = pending.popleft()
                    inflight[pool.submit(call, job)] = job
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                broken = False
                for future in sorted(done, key=lambda f: inflight[f][0].index):
                    job = inflight.pop(future)
                    try:
                        payloads = future.result()
                    except BrokenProcessPool:
                        suspects.extend(job)
                        broken = True
                        continue
                    except BaseException as error:  # e.g. the result did not pickle
                        if not _own(error):
                            raise
                        payloads = [_lost(error)] * len(job)
                    yield from zip(job, payloads, strict=True)
                if broken:
                    suspects.extend(run for job in inflight.values() for run in job)
                    inflight.clear()
                    break
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        suspects.sort(key=lambda r: r.index)


# --------------------------------------------------------------------------------------------
# Dask


def _require_distributed() -> tuple[Any, Any]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SweepError(
            "--scheduler needs the optional dependency distributed: pip install 'friwalk-mj[dask]'"
        ) from None
    return Client, as_completed


def check_scheduler_address(address: object) -> str:
    """``address`` if it reads ``[SCHEME://]HOST:PORT`` (module docstring), else SweepError."""
    if not isinstance(address, str):
        raise SweepError(f"--scheduler wants an address {_SCHEDULER_FORM}, got {address!r}")
    scheme, sep, rest = address.strip().rpartition("://")
    host, colon, port = rest.rpartition(":")
    if (sep and not scheme) or not colon or not host.strip("[]") or any(c in host for c in " /"):
        raise SweepError(f"--scheduler wants {_SCHEDULER_FORM}, got {address!r}")
    if sep and scheme not in SCHEDULER_SCHEMES:
        raise SweepError(
            f"--scheduler {address!r}: scheme {scheme!r} is not one of "
            f"{', '.join(SCHEDULER_SCHEMES)}"
        )
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise SweepError(f"--scheduler {address!r}: port {port!r} is not a number in 1-65535")
    return address.strip()


def check_backend(workers: object, scheduler: object) -> None:
    """SweepError for workers or a scheduler that cannot be used (nothing is contacted)."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise SweepError(f"workers must be an integer >= 1, got {workers!r}")
    if workers is not None and scheduler is not None:
        raise SweepError("workers are for local runs; with a scheduler the Dask cluster decides")
    if scheduler is not None:
        check_scheduler_address(scheduler)
        _require_distributed()


async def _identity(address: str, timeout: float) -> Any:
    from distributed.comm import connect
    from distributed.security import Security

    comm = await connect(address, timeout=timeout, **Security().get_connection_args("client"))
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def _ask_identity(address: str, timeout: float) -> Any:
    """The scheduler's answer to ``identity``, asked in a thread with its own event loop (the
    caller's thread may run one: a notebook); raises what the call raised."""
    outcome: list[Any] = []

    def ask() -> None:
        try:
            outcome.append(asyncio.run(asyncio.wait_for(_identity(address, timeout), timeout)))
        except BaseException as error:
            outcome.append(error)

    thread = threading.Thread(target=ask, name="friwalk-scheduler-probe", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)  # wait_for has ended the call by then
    if not outcome:
        raise TimeoutError
    if isinstance(outcome[0], BaseException):
        raise outcome[0]
    return outcome[0]


def connect_scheduler(address: str) -> Any:
    """A ``distributed.Client`` on the scheduler at ``address``; SweepError, in one line, when
    the address is malformed or nothing answers there as a Dask scheduler within
    ``CONNECT_TIMEOUT_S``."""
    address = check_scheduler_address(address)
    Client, _ = _require_distributed()
    timeout = CONNECT_TIMEOUT_S
    try:
        reply = _ask_identity(address, timeout)
    except TimeoutError:  # before OSError: a TimeoutError is one
        raise SweepError(
            f"the Dask scheduler {address} did not answer within {timeout:g} s"
        ) from None
    except OSError as error:
        raise SweepError(f"cannot reach the Dask scheduler {address}: {error}") from None
    except Exception as error:
        raise SweepError(
            f"{address} answered, but not as a Dask scheduler ({type(error).__name__})"
        ) from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise SweepError(f"{address} answered, but is not a Dask scheduler")
    try:
        return Client(address, set_as_default=False, timeout=timeout)
    except (OSError, ValueError) as error:
        raise SweepError(f"cannot reach the Dask scheduler {address}: {error}") from None


def _dask(jobs: Sequence[Job], call: Call, client: Any) -> Iterator[tuple[RunSpec, dict[str, Any]]]:
    _, as_completed = _require_distributed()
    futures = []
    try:
        for job in jobs:
            key = f"friwalk-sweep-{job[0].id}" + (f"-{len(job)}" if len(job) > 1 else "")
            futures.append(client.submit(call, job, key=key, pure=False))
        by_key = {future.key: job for future, job in zip(futures, jobs, strict=True)}
        for future in as_completed(futures, loop=client.loop):
            job = by_key[future.key]
            try:
                payloads = future.result()
            except BaseException as error:  # KilledWorker, a worker without friwalk-mj...
                if not _own(error):
                    raise
                payloads = [_lost(error)] * len(job)
            yield from zip(job, payloads, strict=True)
    finally:
        if futures:
            client.cancel(futures)


def default_workers() -> int:
    """The CPUs this process may run on."""
    if hasattr(os, "process_cpu_count"):
        return os.process_cpu_count() or 1
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1
