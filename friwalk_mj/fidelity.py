"""The fidelity map: where the ideal unicycle's prediction departs from MuJoCo's, over a grid.

``friwalk compare NAME --grid KEY=V1,V2 [--grid ...] [--seeds N] --out DIR`` runs the scenario on
both plants at every grid point and seed: it is a sweep (``friwalk_mj.sweep``: resumable,
parallel, the same folder rules) with ``plant=mujoco,unicycle`` as its last, fastest axis, so the
two plants of one point and seed have the same seed (the same person, disturbances and noise)
and sit side by side in the run order. The pairs give, per metric, the difference MuJoCo minus
unicycle.

A difference *departs* when the median over the seeds of a point is larger than the metric's
tolerance (:data:`TOLERANCES`, each with its reason): below it the two plants tell a user the
same thing.

Outputs in the folder, beside the sweep's own (``runs/``, ``results.csv``, ``summary.*``,
``sweep.json``): ``fidelity.csv`` (one row per grid point and seed: the axis values, each
metric on both plants and the difference), ``fidelity.md`` (per grid point: the medians over
the seeds and which metrics depart) and ``fidelity.png`` (the difference of each metric against
each axis, the tolerance band shaded).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.files import write_text
from friwalk_mj.sweep import SweepResult, run_sweep
from friwalk_mj.sweep.outputs import _csv_text, markdown_cell
from friwalk_mj.sweep.spec import SweepError, SweepSpec, parse_grid

PLANT_AXIS = ("plant", ("mujoco", "unicycle"))


def _axes(spec: SweepSpec) -> list[tuple[str, tuple[str, ...]]]:
    """The map's axes: the grid's (key, values) but the plant's, which pairs the runs."""
    return [(key, tuple(values)) for key, values in spec.grid if key != PLANT_AXIS[0]]


HELD = "held"
"""1 when the run finished (the walker stayed on its wheels to the end: it did not tip over and
the physics did not fail), 0 when it was lost (the run failed)."""
COMPLETED = "completed"
"""1 when the walker reached the end of the path within the scenario's duration, else 0."""


@dataclass(frozen=True)
class Tolerance:
    """How far MuJoCo and the unicycle may differ in a metric before the ideal model misleads:
    ``absolute`` in the metric's unit, or ``relative`` to the unicycle's value, whichever is
    larger, and why."""

    absolute: float
    relative: float
    reason: str

    def allows(self, delta: float, reference: float) -> bool:
        return abs(delta) <= max(self.absolute, self.relative * abs(reference))


# (metrics.json key, label, unit); HELD is computed from the status, COMPLETED counts a failed
# run as not completed.
FIDELITY_METRICS: tuple[tuple[str, str, str], ...] = (
    ("completion_time_s", "completion time", "s"),
    ("mean_abs_lateral_error_m", "mean |l|", "m"),
    ("max_abs_lateral_error_m", "max |l|", "m"),
    ("brake_energy_J", "brake energy", "J"),
    (COMPLETED, "completed (1) or not (0)", ""),
    (HELD, "held (1) or lost (0)", ""),
)
TOLERANCES: dict[str, Tolerance] = {
    "completion_time_s": Tolerance(
        1.0,
        0.05,
        "two steps of the person's gait (1.75 Hz), or 5 % of the walk: the spread of one "
        "person's walking time from walk to walk",
    ),
    "mean_abs_lateral_error_m": Tolerance(
        0.03,
        0.0,
        "3 cm, the localisation noise of a good indoor fix: a difference the walker itself "
        "cannot see",
    ),
    "max_abs_lateral_error_m": Tolerance(
        0.05,
        0.0,
        "5 cm, a tenth of a 1 m corridor's free width beside a 0.5 m walker",
    ),
    "brake_energy_J": Tolerance(
        0.5,
        0.2,
        "20 % (or 0.5 J): the guidance brakes on the errors it sees, so energy follows the "
        "path's small differences; beyond a fifth the braking is a different one",
    ),
    COMPLETED: Tolerance(0.0, 0.0, "any: the path walked on one plant and not on the other"),
    HELD: Tolerance(0.0, 0.0, "any: a walker lost on one plant and held on the other"),
}


def _metric(row: dict[str, Any], key: str) -> float | None:
    if key == HELD:
        return float(row.get("status") == "finished")
    if key == COMPLETED:
        return float(row.get("status") == "finished" and row.get("completed") is True)
    if row.get("status") != "finished":
        return None
    value = row.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


@dataclass(frozen=True)
class FidelityResult:
    """The sweep under the map, the paired rows (one per grid point and seed) and the files."""

    sweep: SweepResult
    pairs: tuple[dict[str, Any], ...]
    files: dict[str, Path]


def fidelity_spec(
    scenario: str,
    grid: Sequence[tuple[str, Sequence[str]]],
    seeds: int = 1,
    overrides: Sequence[str] = (),
) -> SweepSpec:
    """The sweep of the map: ``grid`` and then the plant axis."""
    if not grid:
        raise SweepError("a fidelity map needs at least one --grid axis")
    if any(key == PLANT_AXIS[0] for key, _ in grid):
        raise SweepError("--grid plant: the map compares the plants itself; grid other keys")
    if any(item.partition("=")[0].strip() == PLANT_AXIS[0] for item in overrides):
        raise SweepError("--set plant: the map runs both plants; leave the plant out")
    return SweepSpec(
        scenario=scenario,
        grid=(*((key, tuple(values)) for key, values in grid), PLANT_AXIS),
        seeds=seeds,
        overrides=tuple(overrides),
    )


def pair_rows(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per grid point and seed: the axis values, ``<metric>:mujoco``,
    ``<metric>:unicycle`` and ``<metric>:delta`` (MuJoCo minus unicycle; None when either run
    has no value), ``status:<plant>`` and ``error:<plant>``."""
    axes = [key for key, _ in _axes(spec)]
    by_key: dict[tuple[Any, ...], dict[str, dict[str, Any]]] = {}
    for row in rows:
        key = (*(row[a] for a in axes), row["seed_index"])
        by_key.setdefault(key, {})[row[PLANT_AXIS[0]]] = row
    pairs = []
    for key, plants in by_key.items():
        if set(plants) != set(PLANT_AXIS[1]):
            continue  # an interrupted map: the other plant's run is not done yet
        mj, uni = plants["mujoco"], plants["unicycle"]
        pair: dict[str, Any] = dict(zip(axes, key[:-1], strict=True))
        pair["seed_index"] = key[-1]
        pair["seed"] = mj["seed"]
        for plant, row in plants.items():
            pair[f"status:{plant}"] = row["status"]
            pair[f"error:{plant}"] = row.get("error")
        for metric, _, _ in FIDELITY_METRICS:
            a, b = _metric(mj, metric), _metric(uni, metric)
            pair[f"{metric}:mujoco"], pair[f"{metric}:unicycle"] = a, b
            pair[f"{metric}:delta"] = None if a is None or b is None else a - b
        pairs.append(pair)
    return pairs


def _median(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def point_table(
    spec: SweepSpec, pairs: Sequence[dict[str, Any]]
) -> list[tuple[dict[str, str], dict[str, tuple[float | None, float | None, float | None, bool]]]]:
    """Per grid point (in grid order): its axis values and, per metric, the medians over the
    seeds of MuJoCo, unicycle and the paired difference, and whether that difference departs
    beyond the metric's tolerance."""
    axes = [key for key, _ in _axes(spec)]
    points: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for pair in pairs:
        points.setdefault(tuple(pair[a] for a in axes), []).append(pair)
    table = []
    for values, members in points.items():
        stats = {}
        for metric, _, _ in FIDELITY_METRICS:
            mj = _median([m[f"{metric}:mujoco"] for m in members])
            uni = _median([m[f"{metric}:unicycle"] for m in members])
            delta = _median([m[f"{metric}:delta"] for m in members])
            departs = delta is not None and not TOLERANCES[metric].allows(delta, uni or 0.0)
            stats[metric] = (mj, uni, delta, departs)
        table.append((dict(zip(axes, values, strict=True)), stats))
    return table


def _g(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def render_markdown(spec: SweepSpec, pairs: Sequence[dict[str, Any]]) -> str:
    """fidelity.md: the tolerances, then per grid point each metric's medians and departures."""
    axes = [key for key, _ in _axes(spec)]
    lines = [
        f"# Fidelity map of {spec.scenario}: MuJoCo against the ideal unicycle",
        "",
        f"{len(pairs)} pairs of runs (grid points times {spec.seeds} seeds), the same seed on "
        "both plants. Each cell: MuJoCo / unicycle / difference (medians over the seeds); "
        "**bold** where the difference departs beyond the tolerance.",
        "",
        "| metric | tolerance | why |",
        "| --- | --- | --- |",
    ]
    for metric, label, unit in FIDELITY_METRICS:
        tol = TOLERANCES[metric]
        bound = f"{tol.absolute:g} {unit}".strip()
        if tol.relative:
            bound += f" or {100 * tol.relative:g} %"
        lines.append(f"| {markdown_cell(label)} | {bound} | {tol.reason} |")
    lines += [
        "",
        "| "
        + " | ".join([*axes, *(markdown_cell(label) for _, label, _ in FIDELITY_METRICS)])
        + " |",
        "| " + " | ".join(["---"] * (len(axes) + len(FIDELITY_METRICS))) + " |",
    ]
    for values, stats in point_table(spec, pairs):
        cells = [values[a] for a in axes]
        for metric, _, _ in FIDELITY_METRICS:
            mj, uni, delta, departs = stats[metric]
            text = f"{_g(mj)} / {_g(uni)} / {_g(delta)}"
            cells.append(f"**{text}**" if departs else text)
        lines.append("| " + " | ".join(cells) + " |")
    failed = [p for p in pairs if "failed" in (p["status:mujoco"], p["status:unicycle"])]
    if failed:
        lines += ["", "Runs that failed (held = 0):", ""]
        for p in failed:
            where = ", ".join(f"{a}={p[a]}" for a in axes)
            for plant in PLANT_AXIS[1]:
                if p[f"status:{plant}"] == "failed":
                    lines.append(
                        f"- {where}, seed {p['seed_index']}, {plant}: {p[f'error:{plant}']}"
                    )
    return "\n".join(lines) + "\n"


def write_figure(spec: SweepSpec, pairs: Sequence[dict[str, Any]], path: Path) -> None:
    """fidelity.png: one row per metric, one column per axis; each seed's difference (dots),
    the median (line) and the tolerance band about zero (shaded)."""
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI

    grid = _axes(spec)
    nrows, ncols = len(FIDELITY_METRICS), len(grid)
    fig = Figure(figsize=(max(7.0, 3.8 * ncols + 0.6), 2.3 * nrows + 0.6), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for col, (key, values) in enumerate(grid):
        for row, (metric, label, unit) in enumerate(FIDELITY_METRICS):
            ax = axes[row, col]
            medians = []
            for x, value in enumerate(values):
                members = [p for p in pairs if p[key] == value]
                deltas = [p[f"{metric}:delta"] for p in members]
                shown = [d for d in deltas if d is not None]
                ax.scatter(np.full(len(shown), x), shown, s=10, alpha=0.4, color="C0", lw=0)
                medians.append(_median(deltas))
                refs = [p[f"{metric}:unicycle"] for p in members]
                tol = TOLERANCES[metric]
                half = max(tol.absolute, tol.relative * abs(_median(refs) or 0.0))
                ax.fill_between([x - 0.4, x + 0.4], -half, half, color="0.85", lw=0)
            xs = [x for x, m in enumerate(medians) if m is not None]
            ax.plot(xs, [medians[x] for x in xs], "o-", color="C3", ms=4)
            ax.axhline(0.0, color="0.5", lw=0.8)
            ax.set_xticks(range(len(values)), list(values), fontsize="small")
            ax.set_xlim(-0.5, len(values) - 0.5)
            if row == nrows - 1:
                ax.set_xlabel(key)
            if col == 0:
                ax.set_ylabel(f"Δ {label}" + (f" [{unit}]" if unit else ""), fontsize="small")
            ax.grid(alpha=0.3)
    fig.suptitle(
        f"{spec.scenario}: MuJoCo minus unicycle\n{spec.seeds} seed(s) per point; dots: "
        "seeds, line: median, grey: tolerance",
        fontsize="medium",
    )
    fig.savefig(path, dpi=100)


def run_fidelity(
    spec: SweepSpec,
    out_dir: str | Path,
    workers: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> FidelityResult:
    """Run the map's sweep (resuming one already in ``out_dir``) and write its files."""
    if spec.grid[-1:] != (PLANT_AXIS,):
        raise SweepError("a fidelity map's sweep ends with the plant axis (fidelity_spec)")
    result = run_sweep(spec, out_dir, workers=workers, progress=progress, overwrite=overwrite)
    pairs = pair_rows(spec, result.rows)
    out = result.out_dir
    axes = [key for key, _ in _axes(spec)]
    header = [
        *axes,
        "seed_index",
        "seed",
        "status:mujoco",
        "status:unicycle",
        *(
            f"{m}:{what}"
            for m, _, _ in FIDELITY_METRICS
            for what in ("mujoco", "unicycle", "delta")
        ),
    ]
    files = {
        "fidelity.csv": out / "fidelity.csv",
        "fidelity.md": out / "fidelity.md",
        "fidelity.png": out / "fidelity.png",
    }
    write_text(files["fidelity.csv"], _csv_text(header, ([p[h] for h in header] for p in pairs)))
    write_text(files["fidelity.md"], render_markdown(spec, pairs))
    try:
        write_figure(spec, pairs, files["fidelity.png"])
    except ImportError as error:  # matplotlib missing: the tables are written all the same
        print(f"friwalk compare: fidelity.png not written: {error}", file=sys.stderr)
        del files["fidelity.png"]
    return FidelityResult(sweep=result, pairs=tuple(pairs), files=files)


def add_fidelity_options(parser: argparse.ArgumentParser) -> None:
    """``--grid``, ``--seeds`` and ``--workers`` of ``friwalk compare`` (the map)."""
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="the fidelity map: both plants over this axis (repeatable: the cartesian product)",
    )
    parser.add_argument("--seeds", type=int, default=1, help="map: runs per grid point")
    parser.add_argument("--workers", type=int, help="map: local worker processes")
    parser.add_argument("--no-progress", action="store_true", help="map: no progress bar")


def cmd_fidelity(args: argparse.Namespace) -> int:
    """``friwalk compare ... --grid``: 0 if every run finished, 1 if some failed (a walker that
    tipped over is a result of the map, reported in fidelity.md), 130 if interrupted."""
    from friwalk_mj import scenarios

    if args.against or args.no_guidance:
        raise SweepError("--grid maps MuJoCo against the unicycle: no --against/--no-guidance")
    spec = fidelity_spec(
        args.name, [parse_grid(text) for text in args.grid], args.seeds, args.overrides
    )
    name = scenarios.load(spec.scenario).name
    out = args.out if args.out is not None else Path("runs") / f"fidelity-{name}"
    try:
        result = run_fidelity(
            spec, out, workers=args.workers, progress=not args.no_progress,
            overwrite=args.overwrite,
        )  # fmt: skip
    except KeyboardInterrupt:
        print(f"friwalk: map interrupted; run the same command again to resume ({out}/)",
              file=sys.stderr)  # fmt: skip
        return 130
    departs = sum(stats[m][3] for _, stats in point_table(spec, result.pairs) for m in stats)
    print(
        f"fidelity map of {name}: {len(result.pairs)} pairs of runs, {result.sweep.failed} runs "
        f"failed, {departs} (point, metric) departures beyond tolerance; fidelity.md, "
        f"fidelity.csv and fidelity.png in {result.sweep.out_dir}/"
    )
    return 1 if result.sweep.failed else 0
