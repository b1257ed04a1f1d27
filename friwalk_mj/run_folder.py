"""Run folders: making one for a run, and reading it back (``friwalk_mj.load_run(DIR)``).

A run folder (``friwalk_mj.runner.run``) holds ``scenario.json``, ``metrics.json``,
``timeseries.parquet`` and, unless it was run with ``record=False``, ``recording.rrd``, all of
one run. Decisions:

- A used folder is never written into: a second run there would leave the first one's files
  beside its own (an old recording beside new metrics). It is refused, or, when asked
  (``overwrite``, ``--overwrite``), removed whole first; a folder that holds files but no
  ``scenario.json`` is not a run folder and is never removed.
- Nothing is written before the run is set up whole (``friwalk_mj.assembly.make_loop``: the
  walker's model and plant, the controller from its factory, the person): a scenario that
  cannot start is an error that leaves no folder, and leaves one it would replace as it was.
- ``scenario.json`` is written first, then ``metrics.json`` with ``status: "not finished"``,
  replaced (atomically) when the run ends, so a run killed by SIGKILL or a power cut leaves a
  folder that says it did not finish (a missing ``metrics.json`` says so too), never the
  metrics of an earlier run.
- Without a folder named, ``friwalk run NAME`` takes ``runs/NAME``, or ``runs/NAME-2``, ... the
  first that is free, so running a command twice keeps both runs.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.files import read_json
from friwalk_mj.scenarios import Scenario, read_run

NOT_FINISHED = "not finished"


class RunFolderError(InvalidParameter):
    """A folder that is not a run folder, or a run folder that cannot be read; says why."""


def free_folder(parent: Path, name: str) -> Path:
    """``parent/name``, or ``parent/name-2``, ``-3``, ...: the first that does not exist."""
    candidate, k = parent / name, 1
    while candidate.exists():
        k += 1
        candidate = parent / f"{name}-{k}"
    return candidate


def prepare(folder: str | os.PathLike[str], overwrite: bool = False) -> Path:
    """Make ``folder`` an empty, writable run folder (see the module docstring).

    Raises:
        RunFolderError: it is a file; it holds a run and ``overwrite`` is False; it holds other
            files; it cannot be made or written.
    """
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{path} is a file, not a folder: choose another --out")
    if path.is_dir() and any(path.iterdir()):
        if not (path / "scenario.json").is_file():
            raise RunFolderError(
                f"{path} holds files but no run (no scenario.json): choose another --out"
            )
        if not overwrite:
            previous = read_json(path / "metrics.json")
            status = previous.get("status", "?") if isinstance(previous, dict) else NOT_FINISHED
            raise RunFolderError(
                f"{path} holds a run already (status: {status}); choose another --out, or "
                "--overwrite to replace it"
            )
        try:
            shutil.rmtree(path)
        except OSError as error:
            raise RunFolderError(f"cannot remove the old run in {path}: {error}") from None
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise RunFolderError(
            f"cannot write to {path}: {error.strerror or error}; choose another --out"
        ) from None
    return path


class RunData(NamedTuple):
    """A run read back from its folder.

    Attributes:
        path: the run folder.
        metrics: the content of metrics.json (``status`` and the metrics, docs/metrics.md);
            ``{"status": "not finished"}`` when the run never wrote it (killed).
        scenario: the scenario the run ran (seed included): ``friwalk_mj.run`` of it runs the
            same run again.
        series: one array per column (docs/columns.md), one entry per control tick; from
            timeseries.parquet, else from recording.rrd (fewer columns: no pose), else empty
            (neither file there, or neither readable).
        series_source: the file the series come from (None when there is none).
    """

    path: Path
    metrics: dict[str, Any]
    scenario: Scenario
    series: dict[str, np.ndarray]
    series_source: Path | None


def load_run(folder: str | os.PathLike[str]) -> RunData:
    """The metrics, scenario and per-tick series of a run folder.

    Raises:
        RunFolderError: ``folder`` is not a folder or holds no readable scenario.json.
    """
    from friwalk_mj.timeseries import FILE_NAME, read_timeseries

    path = Path(folder)
    if not path.is_dir():
        what = "a file, not a folder" if path.exists() else "no such folder"
        raise RunFolderError(f"{path} is not a run folder ({what})")
    if not (path / "scenario.json").is_file():
        raise RunFolderError(f"{path} is not a run folder: it has no scenario.json")
    scenario = read_run(path)
    metrics = read_json(path / "metrics.json")
    if not isinstance(metrics, dict):
        metrics = {"status": NOT_FINISHED}
    series: dict[str, np.ndarray] = {}
    source = None
    parquet, rrd = path / FILE_NAME, path / "recording.rrd"
    if parquet.is_file():
        try:
            series, source = read_timeseries(parquet), parquet
        except OSError:  # a killed run's Parquet has no footer: fall back to the recording
            series = {}
    if not series and rrd.is_file():
        from friwalk_mj.recording import RecordingError, read_recording

        try:
            series, source = read_recording(rrd), rrd
        except RecordingError:  # the metrics and the scenario are still the run's
            series = {}
    return RunData(path, metrics, scenario, series, source)
