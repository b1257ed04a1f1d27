"""``friwalk league``: controllers side by side on the same scenarios, people and seeds.

Every controller runs every scenario with every seed; seed index i has the same seed for every
controller (common random numbers: the same person, disturbances and sensor noise), so the
differences are the controllers'. The runs go through the sweep engine (parallel, resumable,
Dask), and every run is judged by the same metrics with the same definitions
(docs/metrics.md): tracking from where the walker first reached the path, the share of time in
the safety tunnel V <= T_d, the brakes' activity and energy, the person's work, the yaw jerk.

The folder is the sweep's (``friwalk_mj.sweep.folder``): one league at a time (``.lock``), and
only the league it was made for. The league's definition is its controllers, scenario names and
the scenarios they loaded as, seeds, overrides and record; it is stored in league.json before
any run. The same league resumes; another one is refused unless ``overwrite``.

Outputs in the league folder: ``runs/<id>/``, ``league.csv`` (one row per run),
``league.md`` (a table per scenario, the controllers side by side: median [25 %, 75 %]),
``league.png`` and ``league.json`` (the definition, the spec and the run list), ``.lock``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.files import write_json, write_text
from friwalk_mj.scenarios import to_dict
from friwalk_mj.sweep import SweepResult
from friwalk_mj.sweep.backends import check_backend
from friwalk_mj.sweep.engine import Execution, check_batch, execute_runs
from friwalk_mj.sweep.outputs import _csv_text, _flatten, markdown_cell
from friwalk_mj.sweep.spec import MAX_RUNS, RunSpec, SweepError, SweepSpec, expand, own_files

# The default suite: the paper's experiments, and people and paths where the controllers differ
# (a cooperative person follows the path without any guidance, so it alone does not separate them).
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "paper-cooperative",
    "paper-uncooperative",
    "hallway-right-angles",
    "lazy-person",
    "s-curve",
    "noisy-localisation",
)
DEFAULT_CONTROLLERS: tuple[str, ...] = ("paper", "bangbang", "none")

# (metrics.json key, label, unit) of the league's tables and figure.
LEAGUE_METRICS: tuple[tuple[str, str, str], ...] = (
    ("completion_time_s", "completion time", "s"),
    ("mean_abs_lateral_error_on_path_m", "mean |l| on the path", "m"),
    ("max_abs_lateral_error_m", "max |l|", "m"),
    ("tunnel_fraction", "time in the tunnel", ""),
    ("brake_active_fraction", "brake active", ""),
    ("brake_interventions", "interventions", ""),
    ("brake_energy_J", "brake energy", "J"),
    ("human_work_J", "person's work", "J"),
    ("rms_yaw_jerk_rad_s3", "yaw jerk RMS", "rad/s^3"),
    ("brake_level_variation_per_s", "brake level variation", "1/s"),
)
FIGURE_METRICS: tuple[str, ...] = (
    "completion_time_s",
    "mean_abs_lateral_error_on_path_m",
    "tunnel_fraction",
    "brake_active_fraction",
    "brake_energy_J",
    "rms_yaw_jerk_rad_s3",
)
_FIXED = ("run", "status", "error", "scenario", "controller", "seed_index", "seed")


@dataclass(frozen=True)
class LeagueSpec:
    """What a league runs.

    Attributes:
        controllers: controller names (``paper``, ``bangbang``, ``none``, ``module:factory``,
            ``file.py:factory``).
        scenarios: scenario names.
        seeds: runs per scenario and controller.
        overrides: ``KEY=VALUE`` applied to every run.
        record: keep each run's recording.rrd.
    """

    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    seeds: int = 5
    overrides: tuple[str, ...] = ()
    record: bool = False


@dataclass(frozen=True)
class LeagueResult(SweepResult):
    """A league's runs and rows (run order: scenario, then controller, then seed)."""


def split_names(text: str, option: str) -> tuple[str, ...]:
    """The names of a comma-separated list (``--controllers paper,bangbang``), stripped.

    SweepError, naming ``option``, for an empty entry (``paper,,none``, a trailing comma): a
    name left out by mistake is not dropped without a word.
    """
    names = tuple(name.strip() for name in text.split(","))
    if not text.strip():
        raise SweepError(f"{option} wants at least one name (names separated by commas)")
    if not all(names):
        raise SweepError(
            f"{option} {text!r} has an empty name (entry {names.index('') + 1} of "
            f"{len(names)}); give the names separated by single commas, none left empty"
        )
    return names


def expand_league(spec: LeagueSpec) -> list[RunSpec]:
    """Every run of the league, validated before any starts (names, controllers, overrides)."""
    if not spec.controllers:
        raise SweepError("a league needs at least one controller")
    if not spec.scenarios:
        raise SweepError("a league needs at least one scenario")
    for what, names in (("controller", spec.controllers), ("scenario", spec.scenarios)):
        empty = [i for i, name in enumerate(names) if not name.strip()]
        if empty:
            raise SweepError(
                f"--{what}s has an empty name (entry {empty[0] + 1} of {len(names)}: "
                f"{names[empty[0]]!r}); every entry must name a {what}"
            )
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise SweepError(f"--{what}s lists {', '.join(repeated)} twice")
    total = len(spec.controllers) * len(spec.scenarios) * spec.seeds
    if total > MAX_RUNS:
        raise SweepError(f"{total} runs is more than a league runs (at most {MAX_RUNS})")
    runs: list[RunSpec] = []
    for name in spec.scenarios:
        sweep = SweepSpec(
            scenario=name,
            grid=(("controller", tuple(spec.controllers)),),
            seeds=spec.seeds,
            overrides=spec.overrides,
            record=spec.record,
        )
        runs += [replace(run, index=len(runs) + i) for i, run in enumerate(expand(sweep))]
    return runs


def league_definition(spec: LeagueSpec, runs: Sequence[RunSpec]) -> dict[str, Any]:
    """What decides a league's runs: the spec and the scenario each name loaded as."""
    bases: dict[str, Any] = {}
    for run in runs:
        bases.setdefault(run.scenario, run.base)
    return {
        "controllers": spec.controllers,
        "scenarios": spec.scenarios,
        "base_scenarios": {name: to_dict(base) for name, base in bases.items()},
        "seeds": spec.seeds,
        "overrides": spec.overrides,
        "record": spec.record,
        "own_files": own_files(runs),
    }


def _row(run: RunSpec, payload: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "run": run.id,
        "status": payload.get("status", "failed"),
        "error": payload.get("error"),
        "scenario": run.scenario,
        "controller": dict(run.point)["controller"],
        "seed_index": run.seed_index,
        "seed": run.seed,
    }
    metrics = {k: v for k, v in payload.items() if k not in ("status", "error", "traceback")}
    row.update(_flatten(metrics))
    return row


def _values(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    values = [row.get(key) for row in rows if row["status"] == "finished"]
    return np.array(
        [float(v) for v in values if isinstance(v, int | float) and not isinstance(v, bool)],
        dtype=float,
    )


def _cell(values: np.ndarray) -> str:
    if not values.size:
        return "-"
    q25, median, q75 = np.percentile(values, [25, 50, 75])
    return f"{median:.3g} [{q25:.3g}, {q75:.3g}]"


def render_markdown(spec: LeagueSpec, rows: Sequence[dict[str, Any]]) -> str:
    """A table per scenario: the controllers side by side, median [25 %, 75 %] of each metric."""
    lines = [
        "# League",
        "",
        f"Controllers {', '.join(spec.controllers)} on {len(spec.scenarios)} scenarios, "
        f"{spec.seeds} seeds each (the same seeds for every controller)"
        + (f"; --set {' '.join(spec.overrides)}" if spec.overrides else "")
        + ". Each cell: median [25 %, 75 %] over the finished runs; completion time over the "
        "completed ones.",
        "",
    ]
    for scenario in spec.scenarios:
        lines += [f"## {scenario}", "", "| metric | " + " | ".join(spec.controllers) + " |"]
        lines.append("|---|" + "---|" * len(spec.controllers))
        groups = {
            c: [r for r in rows if r["scenario"] == scenario and r["controller"] == c]
            for c in spec.controllers
        }
        completed = [
            f"{sum(r.get('completed') is True for r in g)} / {len(g)}" for g in groups.values()
        ]
        lines.append("| completed | " + " | ".join(completed) + " |")
        failed = [str(sum(r["status"] == "failed" for r in g)) for g in groups.values()]
        if any(f != "0" for f in failed):
            lines.append("| failed runs | " + " | ".join(failed) + " |")
        for key, label, unit in LEAGUE_METRICS:
            cells = [_cell(_values(g, key)) for g in groups.values()]
            name = markdown_cell(f"{label} [{unit}]" if unit else label)
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _write_figure(spec: LeagueSpec, rows: Sequence[dict[str, Any]], path: Path) -> None:
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI

    shown = [m for m in LEAGUE_METRICS if m[0] in FIGURE_METRICS]
    n_rows, n_cols = len(shown), len(spec.scenarios)
    fig = Figure(figsize=(2.6 * n_cols + 1.0, 2.2 * n_rows + 0.6), layout="constrained")
    axes = fig.subplots(n_rows, n_cols, squeeze=False)
    for j, scenario in enumerate(spec.scenarios):
        for i, (key, label, unit) in enumerate(shown):
            ax = axes[i, j]
            data = []
            for controller in spec.controllers:
                group = [
                    r for r in rows if r["scenario"] == scenario and r["controller"] == controller
                ]
                data.append(_values(group, key))
            positions = range(len(spec.controllers))
            for k, values in enumerate(data):
                if values.size:
                    ax.boxplot(values, positions=[k], widths=0.6, showfliers=False)
                    jitter = np.linspace(-0.15, 0.15, values.size) if values.size > 1 else [0.0]
                    ax.scatter(np.asarray(jitter) + k, values, s=6, alpha=0.5, color=f"C{k}")
            ax.set_xticks(list(positions), [c.rsplit(":", 1)[-1] for c in spec.controllers])
            ax.tick_params(axis="x", labelsize=7, rotation=30)
            ax.tick_params(axis="y", labelsize=7)
            ax.grid(alpha=0.3, axis="y")
            if j == 0:
                ax.set_ylabel(f"{label}{f' [{unit}]' if unit else ''}", fontsize=8)
            if i == 0:
                ax.set_title(scenario, fontsize=9)
    fig.suptitle(f"League: distributions over {spec.seeds} seeds", fontsize=10)
    fig.savefig(path, dpi=100)


def run_league(
    spec: LeagueSpec,
    out_dir: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
    batch: int | None = None,
) -> LeagueResult:
    """Run every run of the league not already done in ``out_dir`` and write its files.

    ``overwrite``: empty ``out_dir`` first if it holds another league (or this one).
    ``batch``: runs stepped in lockstep per worker (``friwalk_mj.sweep.engine.execute_runs``).

    Raises:
        ScenarioError: a bad controller, scenario, override, seed count, workers or scheduler
            address, before anything runs.
        SweepError: the scheduler does not answer, or ``out_dir`` is in use by another league or
            holds another league (and not ``overwrite``); nothing has run then.
        KeyboardInterrupt: Ctrl-C; the files are written for the runs done so far first.
    """
    check_backend(workers, scheduler)
    check_batch(batch)
    runs = expand_league(spec)
    by_id = {run.id: run for run in runs}
    out = Path(out_dir).resolve()
    files: dict[str, Path] = {}
    defined = league_definition(spec, runs)

    def write(execution: Execution) -> None:
        rows = [_row(by_id[i], p) for i, p in execution.payloads.items()]
        metric_keys: dict[str, None] = {}
        for row in rows:
            for key in row:
                if key not in _FIXED and key not in ("wall_time_s", "realtime_factor"):
                    metric_keys.setdefault(key)
        header = [*_FIXED, *metric_keys]
        write_text(
            out / "league.csv", _csv_text(header, ([r.get(k) for k in header] for r in rows))
        )
        write_text(out / "league.md", render_markdown(spec, rows) + "\n")
        files.update({"league.csv": out / "league.csv", "league.md": out / "league.md"})
        try:
            _write_figure(spec, rows, out / "league.png")
            files["league.png"] = out / "league.png"
        except Exception as error:  # a figure is a convenience: never lose the tables for it
            print(f"friwalk league: league.png not written: {error}", file=sys.stderr)
        write_json(out / "league.json", execution.manifest(defined, spec, runs))
        files["league.json"] = out / "league.json"

    execution = execute_runs(
        runs,
        out,
        write,
        manifest="league.json",
        definition=defined,
        overwrite=overwrite,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        batch=batch,
        record=spec.record,
        label="league",
    )
    return LeagueResult(
        out_dir=out,
        runs=tuple(runs),
        rows=tuple(_row(by_id[i], p) for i, p in execution.payloads.items()),
        skipped=execution.skipped,
        ran=execution.ran,
        wall_time_s=execution.wall_time_s,
        files=files,
    )
