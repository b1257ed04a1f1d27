"""Run a scenario into a run folder: ``scenario.json``, ``timeseries.parquet``, ``recording.rrd``
and ``metrics.json``."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from friwalk_mj.assembly import simulate
from friwalk_mj.controllers.path import Path as GuidePath
from friwalk_mj.files import write_json
from friwalk_mj.loop import BlockSink, RunAborted, RunResult
from friwalk_mj.run_folder import NOT_FINISHED, prepare
from friwalk_mj.scenarios.scenario import Scenario, to_dict
from friwalk_mj.versions import package_versions


def path_polyline(path: GuidePath, spacing: float = 0.05) -> np.ndarray:
    """(N, 2) points along ``path`` every ``spacing`` metres, both ends included."""
    n = max(2, math.ceil(path.length / spacing) + 1)
    return np.array([path.point(s) for s in np.linspace(0.0, path.length, n)])


def run(
    scenario: Scenario,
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

    With ``out_dir``: scenario.json (the resolved scenario, seed, package versions) is written
    before the run, timeseries.parquet (every tick, ``friwalk_mj.timeseries``) and recording.rrd
    (unless ``record`` is False) during it, metrics.json after it with ``status`` =
    ``finished``, ``failed`` or ``interrupted``. A run that stops early still leaves them all
    (the series up to the stop) and raises ``RunAborted``. ``friwalk_mj.load_run`` reads the
    folder back.
    ``spawn`` opens the Rerun viewer live. ``keep_series=False`` keeps no series in memory
    (a long run's memory is then bounded; the files still get every tick).
    ``should_stop`` is asked once per tick (``friwalk_mj.loop.ClosedLoop.run``). ``progress``
    shows a progress bar on stderr (``friwalk_mj.progress``).
    ``origin`` (where the scenario came from: the name or file given, the changes made) is kept
    in scenario.json beside the scenario. A folder that holds a run already is refused unless
    ``overwrite`` (then it is replaced whole); ``metrics.json`` says ``not finished`` until the
    run ends (``friwalk_mj.run_folder``).

    Raises:
        RunFolderError: ``out_dir`` cannot be the run's folder; nothing was run.
        ViewerUnavailable: ``spawn`` on a machine where no viewer can start; nothing was run.
        RunAborted: the run stopped early; its ``result`` has the partial metrics and series.
    """
    if spawn:
        from friwalk_mj.recording import ViewerUnavailable, viewer_unavailable

        reason = viewer_unavailable()
        if reason is not None:
            raise ViewerUnavailable(
                f"--spawn cannot open the Rerun viewer: {reason}. Run without --spawn and open "
                "recording.rrd where there is a display (`rerun FILE`), or see the README's "
                "'Viewing without a display'"
            )
    files = RunFiles(
        scenario, out_dir, record=record, spawn=spawn, origin=origin, overwrite=overwrite,
        progress=progress,
    )  # fmt: skip
    try:
        result = simulate(
            scenario,
            sinks=files.sinks,
            keep_series=keep_series,
            should_stop=should_stop,
        )
    except RunAborted as aborted:
        files.aborted(aborted)
        raise
    finally:
        files.close()
    files.finished(result)
    return result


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
        self.out = out = prepare(out_dir, overwrite) if out_dir is not None else None
        self.sinks: list[ClosingSink] = []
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
            self.sinks.append(series_file)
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

    def aborted(self, aborted: RunAborted) -> None:
        """metrics.json of a run that stopped early: its status, error and partial metrics."""
        if self.out is not None:
            write_json(
                self.out / "metrics.json",
                {
                    "status": aborted.status,
                    "error": f"{type(aborted.cause).__name__}: {aborted.cause}",
                    **aborted.result.metrics,
                },
            )

    def close(self) -> None:
        """Close the sinks (progress bar, series file, recording)."""
        for sink in self.sinks:
            sink.close()

    def finished(self, result: RunResult) -> None:
        """metrics.json of a finished run."""
        if self.out is not None:
            write_json(self.out / "metrics.json", {"status": "finished", **result.metrics})
