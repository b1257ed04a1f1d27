"""Run a scenario into a run folder: ``scenario.json``, ``timeseries.parquet``, ``recording.rrd``
and ``metrics.json``."""

from __future__ import annotations

import contextlib
import math
import os
import traceback
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from friwalk_mj.assembly import make_loop
from friwalk_mj.controllers.path import Path as GuidePath
from friwalk_mj.files import write_json
from friwalk_mj.loop import BlockSink, RunAborted, RunResult
from friwalk_mj.records import SERIES_KEYS
from friwalk_mj.run_folder import NOT_FINISHED, prepare
from friwalk_mj.scenarios.scenario import Scenario, to_dict
from friwalk_mj.versions import package_versions

if TYPE_CHECKING:
    from friwalk_mj.timeseries import TimeseriesWriter


def path_polyline(path: GuidePath, spacing: float = 0.05) -> np.ndarray:
    """(N, 2) points along ``path`` every ``spacing`` metres, both ends included."""
    n = max(2, math.ceil(path.length / spacing) + 1)
    return np.array([path.point(s) for s in np.linspace(0.0, path.length, n)])


def run(
    scenario: Scenario | str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    record: bool = True,
    spawn: bool = False,
    keep_series: bool = True,
    should_stop: Callable[[], bool] | None = None,
    origin: Mapping[str, Any] | None = None,
    overwrite: bool = False,
    progress: bool = False,
) -> RunResult:
    """Simulate ``scenario`` and return its ``RunResult`` (metrics and per-tick time series).

    ``scenario`` is a ``Scenario``, or what ``friwalk run`` takes: a registered name, a TOML
    scenario file, a run's scenario.json or its run folder (``friwalk_mj.scenarios.load``; then
    ``origin`` defaults to what was given).
    The run is set up whole first (``friwalk_mj.assembly.make_loop``: the walker's model and
    plant, the controller from its factory, the person): a scenario that cannot run is an error
    before anything is written.
    With ``out_dir``: scenario.json (the resolved scenario, seed, package versions) is written
    before the run, timeseries.parquet (every tick, ``friwalk_mj.timeseries``) and recording.rrd
    (unless ``record`` is False) during it, metrics.json after it with ``status`` =
    ``finished``, ``failed`` or ``interrupted``. A run that stops early still leaves them all
    (the series up to the stop, its columns without rows when it stopped at its first tick) and
    raises ``RunAborted``. ``friwalk_mj.load_run`` reads the folder back.
    ``spawn`` opens the Rerun viewer live. ``keep_series=False`` keeps no series in memory
    (a long run's memory is then bounded; the files still get every tick).
    ``should_stop`` is asked once per tick (``friwalk_mj.loop.ClosedLoop.run``). ``progress``
    shows a progress bar on stderr (``friwalk_mj.progress``).
    ``origin`` (where the scenario came from: the name or file given, the changes made) is kept
    in scenario.json beside the scenario. A folder that holds a run already is refused unless
    ``overwrite`` (then it is replaced whole); ``metrics.json`` says ``not finished`` until the
    run ends (``friwalk_mj.run_folder``).

    Raises:
        TypeError: ``scenario`` is neither a Scenario nor a name or path.
        InvalidParameter: the scenario cannot be loaded or set up (``ScenarioError``, naming
            the key, file or controller); nothing was written, a folder ``overwrite`` would
            replace is left as it was.
        RunFolderError: ``out_dir`` cannot be the run's folder; nothing was run.
        ViewerUnavailable: ``spawn`` on a machine where no viewer can start; nothing was run.
        RunAborted: the run stopped early; its ``result`` has the partial metrics and series.
    """
    scenario, origin = _scenario(scenario, origin)
    if spawn:
        from friwalk_mj.recording import ViewerUnavailable, viewer_unavailable

        reason = viewer_unavailable()
        if reason is not None:
            raise ViewerUnavailable(
                f"--spawn cannot open the Rerun viewer: {reason}. Run without --spawn and open "
                "recording.rrd where there is a display (`rerun FILE`), or see the README's "
                "'Viewing without a display'"
            )
    loop = make_loop(scenario)
    files = RunFiles(
        scenario, out_dir, record=record, spawn=spawn, origin=origin, overwrite=overwrite,
        progress=progress,
    )  # fmt: skip
    try:
        result = loop.run(files.sinks, keep_series=keep_series, should_stop=should_stop)
    except RunAborted as aborted:
        files.aborted(aborted)
        raise
    finally:
        files.close()
    files.finished(result)
    return result


def _scenario(
    given: object, origin: Mapping[str, Any] | None
) -> tuple[Scenario, Mapping[str, Any] | None]:
    """The scenario ``given`` to :func:`run` and its origin (what was given, for a name or path)."""
    if isinstance(given, Scenario):
        return given, origin
    if isinstance(given, str | os.PathLike):
        from friwalk_mj import scenarios

        loaded = scenarios.load(given)
        return loaded, origin if origin is not None else {"given": os.fspath(given)}
    raise TypeError(
        "scenario must be a Scenario (friwalk_mj.scenarios.get, load), or a registered name, "
        f"TOML scenario file, scenario.json or run folder as a str or path; got "
        f"{type(given).__name__} {given!r}"
    )


class ClosingSink(BlockSink, Protocol):
    """A block sink that holds a resource (a progress bar, a file, a recording stream)."""

    def close(self) -> None: ...


class RunFiles:
    """The files and sinks of one run (the arguments of :func:`run`): ``scenario.json`` and a
    ``metrics.json`` that says ``not finished`` when it is made, the series file, recording and
    progress bar as sinks, then :meth:`aborted` (before :meth:`close`) or :meth:`finished`
    (after it). The batched sweep (``friwalk_mj.sweep.backends``) opens one per run.
    """

    def __init__(
        self,
        scenario: Scenario,
        out_dir: str | os.PathLike[str] | None,
        *,
        record: bool = True,
        spawn: bool = False,
        origin: Mapping[str, Any] | None = None,
        overwrite: bool = False,
        progress: bool = False,
    ) -> None:
        self.out = prepare(out_dir, overwrite) if out_dir is not None else None
        self.sinks: list[ClosingSink] = []
        try:
            self._open(scenario, record=record, spawn=spawn, origin=origin, progress=progress)
        except Exception as error:
            self._not_opened(error)
            raise

    def _open(
        self,
        scenario: Scenario,
        *,
        record: bool,
        spawn: bool,
        origin: Mapping[str, Any] | None,
        progress: bool,
    ) -> None:
        out = self.out
        if out is not None:
            # scenario.json first: a folder killed between the two files is then a run that did not
            # finish (which a resumed sweep replaces), not a folder of unknown files it must refuse.
            write_json(
                out / "scenario.json",
                {
                    "scenario": to_dict(scenario),
                    "seed": scenario.seed,
                    "origin": dict(origin or {}),
                    "versions": package_versions(),
                },
            )
            write_json(out / "metrics.json", {"status": NOT_FINISHED})
        if progress:
            from friwalk_mj.progress import RunProgress

            bar = RunProgress(
                scenario.name,
                scenario.duration,
                scenario.path.build().length,
                scenario.control_period,
            )
            self.sinks.append(bar)
        if out is not None:
            from friwalk_mj.timeseries import FILE_NAME, TimeseriesWriter

            series_file = TimeseriesWriter(
                out / FILE_NAME,
                {
                    "scenario": scenario.name,
                    "seed": scenario.seed,
                    "control_period": scenario.control_period,
                },
            )
            self.sinks.append(_SeriesFile(series_file))
        if (out is not None and record) or spawn:
            from friwalk_mj.model import reference_model
            from friwalk_mj.recording import Recorder

            recorder = Recorder(
                out / "recording.rrd" if out is not None and record else None,
                spawn=spawn,
                recording_id=f"{scenario.name}-seed{scenario.seed}",
                path_xy=path_polyline(scenario.path.build()),
                T_d=scenario.guidance.T_d,
                model=reference_model(scenario.walker.scene),
                controller=scenario.controller,
            )
            self.sinks.append(recorder)

    def _not_opened(self, error: Exception) -> None:
        """After ``error`` while opening the files: the sinks opened are closed, and a folder
        that holds the run's scenario.json says in its metrics.json why the run never started."""
        with contextlib.suppress(Exception):
            self.close()
        if self.out is not None and (self.out / "scenario.json").is_file():
            with contextlib.suppress(OSError):
                write_json(
                    self.out / "metrics.json",
                    {"status": "failed", "error": f"{type(error).__name__}: {error}"},
                )

    def aborted(self, aborted: RunAborted) -> None:
        """metrics.json of a run that stopped early: its status, error and partial metrics;
        a failed one's traceback too (the failing line of a user's controller, say)."""
        if self.out is not None:
            cause = aborted.cause
            failed = aborted.status == "failed"
            write_json(
                self.out / "metrics.json",
                {
                    "status": aborted.status,
                    "error": f"{type(cause).__name__}: {cause}",
                    **({"traceback": "".join(traceback.format_exception(cause))} if failed else {}),
                    **aborted.result.metrics,
                },
            )

    def close(self) -> None:
        """Close the sinks (progress bar, series file, recording), every one of them even when
        one fails; the first failure is then raised."""
        first: Exception | None = None
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as error:
                first = first or error
        if first is not None:
            raise first

    def finished(self, result: RunResult) -> None:
        """metrics.json of a finished run."""
        if self.out is not None:
            write_json(self.out / "metrics.json", {"status": "finished", **result.metrics})


class _SeriesFile:
    """The run's ``timeseries.parquet`` writer as a sink, which leaves the file even when the
    run made no tick (it failed or was stopped at its first): every column, no row."""

    def __init__(self, writer: TimeseriesWriter) -> None:
        self._writer = writer
        self._logged = False

    def log_block(self, block: Mapping[str, np.ndarray]) -> None:
        """Append a block of ticks (``TimeseriesWriter.log_block``)."""
        self._logged = True
        self._writer.log_block(block)

    def close(self) -> None:
        """Finish the file (``TimeseriesWriter.close``), with its columns if no tick came."""
        if not self._logged:
            # The controller's diagnostics are known only from a tick: none without one.
            self.log_block({key: np.empty(0) for key in SERIES_KEYS})
        self._writer.close()
