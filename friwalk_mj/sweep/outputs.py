"""A sweep's files: results.csv, timing.csv, summary.csv/.md and summary.png."""

from __future__ import annotations

import csv
import io
import json
import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.files import write_text
from friwalk_mj.sweep.spec import RunSpec, SweepSpec

# Per-run figures that depend on the machine, not on the run: kept out of results.csv.
TIMING_KEYS = ("wall_time_s", "realtime_factor")
# metrics.json keys that are not metrics.
_NON_METRIC_KEYS = ("status", "error", "traceback")


def markdown_cell(text: str) -> str:
    """``text`` in a markdown table cell: its bars escaped (``mean |l|`` would split the cell)."""
    return text.replace("|", "\\|")


# (metrics.json key, label, unit) of the summary; keys missing from the metrics are left out.
SUMMARY_METRICS: tuple[tuple[str, str, str], ...] = (
    ("completion_time_s", "completion time", "s"),
    ("mean_abs_lateral_error_after_transient_m", "mean |l| after transient", "m"),
    ("brake_energy_J", "brake energy", "J"),
    ("brake_active_fraction", "brake active fraction", ""),
    ("brake_interventions", "interventions", ""),
    ("human_work_J", "human work", "J"),
    ("rms_yaw_jerk_rad_s3", "yaw jerk RMS", "rad/s^3"),
    ("longest_braking_s", "longest braking", "s"),
)
FIGURE_METRICS: tuple[str, ...] = (
    "completion_time_s",
    "mean_abs_lateral_error_after_transient_m",
    "brake_energy_J",
    "brake_active_fraction",
    "rms_yaw_jerk_rad_s3",
    "human_work_J",
)


# --------------------------------------------------------------------------------------------
# Outputs


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def _csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_format(v) for v in row])
    return buffer.getvalue()


def _row(run: RunSpec, payload: dict[str, Any]) -> dict[str, Any]:
    """A results.csv row (as a dict) from a run and its metrics.json content."""
    row: dict[str, Any] = {
        "run": run.id,
        "status": payload.get("status", "failed"),
        "error": payload.get("error"),
        "point": run.point_index,
        "seed_index": run.seed_index,
        "seed": run.seed,
    }
    row.update(dict(run.point))
    row.update({f"jitter:{key}": value for key, value in run.jitter})
    row.update(_flatten({k: v for k, v in payload.items() if k not in _NON_METRIC_KEYS}))
    return row


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metric groups as dotted columns: ``{"faults": {"brake": x}}`` -> ``faults.brake``."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _metric_keys(rows: Sequence[dict[str, Any]], fixed: Sequence[str]) -> list[str]:
    keys: dict[str, None] = {}
    for row in rows:
        for key in row:
            if key not in fixed and key not in TIMING_KEYS:
                keys.setdefault(key)
    return list(keys)


def _fixed_columns(spec: SweepSpec) -> list[str]:
    return [
        "run",
        "status",
        "error",
        "point",
        "seed_index",
        "seed",
        *[key for key, _ in spec.grid],
        *[f"jitter:{key}" for key, _ in spec.jitter],
    ]


def _numbers(rows: Iterable[dict[str, Any]], key: str) -> np.ndarray:
    values = [row.get(key) for row in rows if row["status"] == "finished"]
    return np.array(
        [float(v) for v in values if isinstance(v, int | float) and not isinstance(v, bool)],
        dtype=float,
    )


Stats = tuple[float | None, float | None, float | None, int]
Table = list[tuple[int, tuple[tuple[str, str], ...], dict[str, int], dict[str, Stats]]]


def summarise(
    spec: SweepSpec, runs: Sequence[RunSpec], rows: Sequence[dict[str, Any]]
) -> tuple[list[tuple[str, str, str]], Table]:
    """Per grid point: counts and (median, q25, q75, n) of each summary metric over finished runs.

    Returns ``(metrics, table)``: the ``SUMMARY_METRICS`` entries present in the rows, and per
    grid point in grid order ``(point_index, point, counts, {key: (median, q25, q75, n)})``
    (completion time only over completed runs: it is None for the others).
    """
    present = {key for row in rows for key in row}
    metrics = [m for m in SUMMARY_METRICS if m[0] in present]
    by_point: dict[int, list[dict[str, Any]]] = {}
    for row in rows:
        by_point.setdefault(row["point"], []).append(row)
    points = {run.point_index: run.point for run in runs}
    table: Table = []
    for index in sorted(points):
        group = by_point.get(index, [])
        counts = {
            "runs": sum(1 for run in runs if run.point_index == index),
            "finished": sum(row["status"] == "finished" for row in group),
            "failed": sum(row["status"] == "failed" for row in group),
            "completed": sum(
                row["status"] == "finished" and row.get("completed") is True for row in group
            ),
        }
        stats: dict[str, Stats] = {}
        for key, _, _ in metrics:
            values = _numbers(group, key)
            if values.size:
                q25, median, q75 = (float(q) for q in np.percentile(values, [25, 50, 75]))
                stats[key] = (median, q25, q75, int(values.size))
            else:
                stats[key] = (None, None, None, 0)
        table.append((index, points[index], counts, stats))
    return metrics, table


def _g(value: float | None) -> str:
    if value is None:
        return "-"
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        return f"{value:.4g}"
    return f"{value:.3e}"


def _write_summary(
    spec: SweepSpec, runs: Sequence[RunSpec], rows: Sequence[dict[str, Any]], out: Path
) -> dict[str, Path]:
    metrics, table = summarise(spec, runs, rows)
    grid_keys = [key for key, _ in spec.grid]
    header = ["point", *grid_keys, "runs", "finished", "failed", "completed"]
    for key, _, _ in metrics:
        header += [f"{key}_median", f"{key}_q25", f"{key}_q75", f"{key}_n"]
    csv_rows = []
    for index, point, counts, stats in table:
        values = [index, *[v for _, v in point], *counts.values()]
        for key, _, _ in metrics:
            values += list(stats[key])
        csv_rows.append(values)
    write_text(out / "summary.csv", _csv_text(header, csv_rows))

    lines = [
        f"# Sweep of {spec.scenario}",
        "",
        f"{len(runs)} runs: {len(table)} grid points x {spec.seeds} seeds"
        + (f"; --set {' '.join(spec.overrides)}" if spec.overrides else "")
        + (
            "; jitter " + ", ".join(f"{k} +-{100 * r:g} %" for k, r in spec.jitter)
            if spec.jitter
            else ""
        )
        + ".",
        "Each cell: median [25 %, 75 %] over the finished runs of the grid point "
        "(completion time over the completed ones).",
        "",
    ]
    md_header = [*grid_keys, "finished / runs", "completed"]
    md_header += [f"{label} [{unit}]" if unit else label for _, label, unit in metrics]
    lines.append("| " + " | ".join(markdown_cell(cell) for cell in md_header) + " |")
    lines.append("|" + "---|" * len(md_header))
    for _, point, counts, stats in table:
        cells = [markdown_cell(str(v)) for _, v in point]
        cells += [f"{counts['finished']} / {counts['runs']}", str(counts["completed"])]
        for key, _, _ in metrics:
            median, q25, q75, n = stats[key]
            cells.append("-" if n == 0 else f"{_g(median)} [{_g(q25)}, {_g(q75)}]")
        lines.append("| " + " | ".join(cells) + " |")
    write_text(out / "summary.md", "\n".join(lines) + "\n")
    files = {"summary.csv": out / "summary.csv", "summary.md": out / "summary.md"}
    try:
        _write_figure(spec, metrics, table, rows, out / "summary.png")
        files["summary.png"] = out / "summary.png"
    except Exception as error:  # a figure is a convenience: never lose the tables for it
        print(f"friwalk sweep: summary.png not written: {error}", file=sys.stderr)
    return files


def _write_figure(
    spec: SweepSpec,
    metrics: list[tuple[str, str, str]],
    table: Table,
    rows: Sequence[dict[str, Any]],
    path: Path,
) -> None:
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI

    shown = [m for m in metrics if m[0] in FIGURE_METRICS]
    if not shown:
        return
    first_key, first_values = spec.grid[0] if spec.grid else ("", ("all",))
    rest = [key for key, _ in spec.grid[1:]]
    series: dict[tuple[str, ...], list[tuple[int, int]]] = {}  # rest values -> (x, point)
    for index, point, _, _ in table:
        point_values = dict(point)
        x = first_values.index(point_values[first_key]) if spec.grid else 0
        label = tuple(f"{key.rsplit('.', 1)[-1]}={point_values[key]}" for key in rest)
        series.setdefault(label, []).append((x, index))
    rows_by_point: dict[int, list[dict[str, Any]]] = {}
    for row in rows:
        rows_by_point.setdefault(row["point"], []).append(row)
    stats_by_point = {index: stats for index, _, _, stats in table}

    ncols = min(3, len(shown))
    nrows = math.ceil(len(shown) / ncols)
    fig = Figure(figsize=(4.6 * ncols, 3.6 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    width = 0.3
    offsets = np.linspace(-width / 2, width / 2, len(series)) if len(series) > 1 else [0.0]
    for ax, (key, axis_label, unit) in zip(axes, shown, strict=False):
        for number, (offset, (name, members)) in enumerate(
            zip(offsets, series.items(), strict=True)
        ):
            color = f"C{number % 10}"
            xs, med, lo, hi = [], [], [], []
            for x, index in members:
                values = _numbers(rows_by_point.get(index, []), key)
                ax.scatter(
                    np.full(values.size, x + offset),
                    values,
                    s=8,
                    alpha=0.35,
                    linewidths=0,
                    color=color,
                )
                median, q25, q75, n = stats_by_point[index][key]
                if n and median is not None and q25 is not None and q75 is not None:
                    xs.append(x + offset)
                    med.append(median)
                    lo.append(median - q25)
                    hi.append(q75 - median)
            if xs:
                ax.errorbar(
                    xs,
                    med,
                    yerr=[lo, hi],
                    fmt="o-",
                    capsize=3,
                    color=color,
                    label=", ".join(name) or None,
                )
        if not any(stats_by_point[index][key][3] for index in stats_by_point):
            ax.text(0.5, 0.5, "no value in any run", transform=ax.transAxes, ha="center")
        ax.set_xticks(range(len(first_values)), list(first_values))
        ax.set_xlim(-0.5, len(first_values) - 0.5)
        ax.set_xlabel(first_key or spec.scenario)
        ax.set_ylabel(f"{axis_label} [{unit}]" if unit else axis_label)
        ax.grid(alpha=0.3)
    for ax in axes[len(shown) :]:
        ax.set_visible(False)
    if rest:
        labelled: dict[str, Any] = {}
        for ax in axes:
            for handle, text in zip(*ax.get_legend_handles_labels(), strict=True):
                labelled.setdefault(text, handle)
        if labelled:
            fig.legend(
                list(labelled.values()),
                list(labelled),
                loc="outside lower center",
                ncols=min(4, len(labelled)),
                fontsize="small",
            )
    fig.suptitle(f"{spec.scenario}: median and interquartile range over {spec.seeds} seeds")
    fig.savefig(path, dpi=110)


def write_outputs(
    spec: SweepSpec, runs: Sequence[RunSpec], rows: Sequence[dict[str, Any]], out: Path
) -> dict[str, Path]:
    """results.csv, timing.csv and the summary from ``rows`` (any order; written in run order)."""
    order = {run.id: run.index for run in runs}
    rows = sorted(rows, key=lambda row: order[row["run"]])
    fixed = _fixed_columns(spec)
    header = fixed + _metric_keys(rows, fixed)
    write_text(
        out / "results.csv",
        _csv_text(header, ([row.get(key) for key in header] for row in rows)),
    )
    timing_header = ["run", "status", *TIMING_KEYS]
    write_text(
        out / "timing.csv",
        _csv_text(timing_header, ([row.get(key) for key in timing_header] for row in rows)),
    )
    files = {"results.csv": out / "results.csv", "timing.csv": out / "timing.csv"}
    files.update(_write_summary(spec, runs, rows, out))
    return files
