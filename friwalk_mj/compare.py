"""Two runs of one scenario side by side: MuJoCo against the ideal unicycle (the default), or
two controllers, or guided against unguided, on the same plant (``against``: ``KEY=VALUE``
changes that make the second run, e.g. ``controller=none``).

The comparison is open loop in neither: each run has its own closed loop, so differences in the
physics (caster scrub and swivel, contact slip, wheel inertia, the centre-of-mass offset, the
integrator) or in the guidance show up as differences in the path walked, the braking and the
time taken. Same seed for both: the same person, disturbances and sensor noise.

Outputs in the comparison folder: one run folder per run (``<label>/``: scenario.json,
metrics.json, timeseries.parquet, recording.rrd), ``comparison.json`` and ``comparison.md``
(the metrics side by side, the differences and a measured account of where they come from),
``comparison.png`` (both travelled paths over the desired one, lateral error, speed, brake
torques and the position difference over time) and ``comparison.rrd`` (one recording: both
walkers in the same 3D view, each quantity of both runs in the same plot, entities named by the
run's label, ``world/<label>/walker``, ``brakes/<label>/left``, and the differences under
``difference/``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.assembly import make_plant
from friwalk_mj.controllers.angles import wrap_angle
from friwalk_mj.files import write_json, write_text
from friwalk_mj.loop import RunResult
from friwalk_mj.scenarios.overrides import parse_assignment, with_overrides
from friwalk_mj.scenarios.scenario import Scenario, ScenarioError
from friwalk_mj.sweep.spec import _get as _field

COMPARED_METRICS = (
    "completion_time_s",
    "mean_abs_lateral_error_m",
    "max_abs_lateral_error_m",
    "brake_energy_J",
    "brake_active_fraction",
    "brake_interventions",
    "infeasible_fraction",
    "human_work_J",
    "max_V_after_transient",
)


@dataclasses.dataclass(frozen=True)
class Comparison:
    """Both runs, their labels (``first`` as given, ``second`` with the ``against`` changes) and
    their differences (``summary``: JSON-ready)."""

    first: RunResult
    second: RunResult
    labels: tuple[str, str]
    summary: dict[str, Any]


PLANT_COMPARISON = ("plant=mujoco", "plant=unicycle")
_LABEL = re.compile(r"[A-Za-z0-9_\-]+")


def _get(result: RunResult, key: str) -> Any:
    metrics: Mapping[str, Any] = result.metrics
    return metrics[key]


def _delta(a: Any, b: Any) -> float | None:
    if a is None or b is None:
        return None
    return float(a) - float(b)


def runs_to_compare(scenario: Scenario, against: Sequence[str] = ()) -> tuple[Scenario, Scenario]:
    """The two scenarios: ``scenario`` on MuJoCo and on the unicycle when ``against`` is empty,
    else ``scenario`` and ``scenario`` with the ``against`` overrides (``KEY=VALUE``).

    Raises:
        ScenarioError: an override that does not parse or fit, or changes that change nothing.
    """
    if not against:
        return (
            with_overrides(scenario, [PLANT_COMPARISON[0]]),
            with_overrides(scenario, [PLANT_COMPARISON[1]]),
        )
    second = with_overrides(scenario, list(against))
    if second == scenario:
        raise ScenarioError(f"--against {' '.join(against)} changes nothing in {scenario.name}")
    return scenario, second


def run_labels(first: Scenario, second: Scenario, against: Sequence[str] = ()) -> tuple[str, str]:
    """Readable, distinct entity-safe names of the two runs: the plant names by default; else
    the values of the changed keys (``paper`` and ``none`` for ``controller=none``), or
    ``<leaf>=<value>`` when the values are not plain words."""
    keys = [parse_assignment(item)[0] for item in against] if against else ["plant"]
    keys = [k for k in dict.fromkeys(keys) if _field(first, k) != _field(second, k)]
    words = [[str(_field(run, k)) for k in keys] for run in (first, second)]
    if not all(_LABEL.fullmatch(w) for ws in words for w in ws):
        words = [
            [f"{k.rsplit('.', 1)[-1]}={_field(run, k)}" for k in keys] for run in (first, second)
        ]
    labels = tuple(re.sub(r"[^A-Za-z0-9_\-]+", "_", "+".join(ws)) for ws in words)
    if labels[0] == labels[1] or not labels[0]:
        return "a", "b"
    return labels[0], labels[1]


def _account(
    a: RunResult, b: RunResult, labels: tuple[str, str], summary: dict[str, Any], dt: float
) -> list[str]:
    """Short, measured explanations of where and why the runs differ."""
    s_a, s_b = a.series, b.series
    n = summary["common_ticks"]
    la, lb = labels
    plants = labels == ("mujoco", "unicycle")
    lines = []
    if plants:
        slip = np.abs(s_a["lateral_slip"])
        lines.append(
            f"Rear-axle side slip in MuJoCo: max {slip.max() * 1000:.1f} mm/s, RMS "
            f"{math.sqrt(float(np.mean(slip**2))) * 1000:.2f} mm/s (the unicycle has none by "
            "construction)."
        )
    v_a, v_b = float(np.mean(s_a["v"][:n])), float(np.mean(s_b["v"][:n]))
    lines.append(
        f"Mean forward speed over the common {n * dt:.1f} s: {la} {v_a:.3f} m/s, {lb} "
        f"{v_b:.3f} m/s."
        + (
            " The unicycle leaves out the casters' rolling, swivel and spin inertia, the "
            "chassis pitch and the contacts' compliance (its rolling radius is the nominal r; "
            "MuJoCo's is shortened by the contact penetration)."
            if plants
            else ""
        )
    )
    dpos = np.hypot(s_a["x"][:n] - s_b["x"][:n], s_a["y"][:n] - s_b["y"][:n])
    t = s_a["t"][:n]
    k = int(np.argmax(dpos))
    omega = np.abs(s_b["omega"][:n])
    turning = omega > 0.1
    growth = np.diff(dpos, prepend=0.0)
    share = float(growth[turning].clip(min=0).sum() / max(growth.clip(min=0).sum(), 1e-12))
    lines.append(
        f"The largest position difference, {dpos[k] * 100:.1f} cm, is at t = {t[k]:.1f} s; "
        f"{100 * share:.0f} % of its growth happens while the walker turns faster than "
        f"0.1 rad/s ({100 * float(np.mean(turning)):.0f} % of the time)"
        + (
            ": turning is where the casters scrub and swing and the rear wheels slip sideways."
            if plants
            else "."
        )
    )
    e_a, e_b = a.metrics["brake_energy_J"], b.metrics["brake_energy_J"]
    lines.append(
        f"Brake energy: {la} {e_a:.2f} J, {lb} {e_b:.2f} J. Every difference in the walked "
        "path feeds back through the guidance (it brakes on the errors it sees), so small "
        "differences grow in the closed loop."
    )
    released = _released(a, b, labels)
    if released:
        lines.append(released)
    offset = summary.get("com_offset_m")
    if plants and offset:
        lines.append(
            f"Both plants keep the centre-of-mass offset a = {offset:.3f} m ahead of the axle "
            "(m v' = F + m a omega^2, J omega' = N - m a v omega) and the wheels' spin inertia, so "
            "these are not a source of difference."
        )
    return lines


def _released(a: RunResult, b: RunResult, labels: tuple[str, str]) -> str | None:
    """The share of each run the safety monitor held the guidance off, with the false alarms
    (detections with no fault of that group injected) that caused it; None when neither was."""
    shares = [run.metrics["faults"]["degraded_fraction"] for run in (a, b)]
    if not max(shares) > 0.0:
        return None
    alarms = []
    for label, run in zip(labels, (a, b), strict=True):
        groups = {
            group: entry["false_alarm_ticks"]
            for group, entry in run.metrics["faults"].items()
            if isinstance(entry, dict) and entry.get("false_alarm_ticks")
        }
        said = ", ".join(f"{group} {ticks}" for group, ticks in groups.items()) or "none"
        alarms.append(f"{label}: {said}")
    text = (
        f"The safety monitor held the guidance off (released, degraded) for "
        f"{100 * shares[0]:.1f} % of the {labels[0]} run and {100 * shares[1]:.1f} % of the "
        f"{labels[1]} run; false-alarm ticks by group (no fault of it injected): "
        f"{'; '.join(alarms)}."
    )
    encoder_alarms = a.metrics["faults"]["encoder"]["false_alarm_ticks"]
    if labels == ("mujoco", "unicycle") and encoder_alarms:
        text += (
            " In MuJoCo a braked rear wheel that skids or lifts (fast walking, slopes, a "
            "slippery floor) makes its encoder disagree with the IMU, which the monitor "
            "cannot tell from a broken encoder; the unicycle's wheels never skid."
        )
    return text


def compare(
    scenario: Scenario,
    out_dir: str | Path | None = None,
    against: Sequence[str] = (),
    *,
    overwrite: bool = False,
    record: bool = True,
) -> Comparison:
    """Run the two runs of :func:`runs_to_compare`; with ``out_dir`` write their run folders and
    the comparison files (module docstring; ``record=False``: no recordings).

    Raises:
        ScenarioError: bad ``against`` changes.
        RunFolderError: a run folder under ``out_dir`` holds a run and not ``overwrite``.
    """
    from friwalk_mj.runner import run

    first, second = runs_to_compare(scenario, against)
    labels = run_labels(first, second, against)
    out = Path(out_dir) if out_dir is not None else None
    results = []
    for label, each in zip(labels, (first, second), strict=True):
        folder = out / label if out is not None else None
        results.append(run(each, folder, record=record, overwrite=overwrite))
    a, b = results
    n = min(len(a.series["t"]), len(b.series["t"]))
    dpos, dtheta = _differences(a, b, n)
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "controller": first.controller,
        "labels": list(labels),
        "against": list(against) or list(PLANT_COMPARISON[1:]),
        "common_ticks": int(n),
        "position_difference_max_m": float(dpos.max()),
        "position_difference_rms_m": float(np.sqrt(np.mean(dpos**2))),
        "heading_difference_max_rad": float(dtheta.max()),
        "heading_difference_rms_rad": float(np.sqrt(np.mean(dtheta**2))),
        "completion_time_s": {
            labels[0]: a.metrics["completion_time_s"],
            labels[1]: b.metrics["completion_time_s"],
        },
        "metric_deltas": {key: _delta(_get(a, key), _get(b, key)) for key in COMPARED_METRICS},
    }
    if labels == ("mujoco", "unicycle"):
        summary["com_offset_m"] = make_plant(second).params.a
    summary["account"] = _account(a, b, labels, summary, scenario.control_period)
    if out is not None:
        from friwalk_mj.runner import path_polyline

        desired = path_polyline(first.path.build())
        write_json(out / "comparison.json", summary)
        write_text(out / "comparison.md", render_markdown(summary, a, b, recorded=record))
        write_figure(out / "comparison.png", first, a, b, labels, dpos, desired)
        if record:
            _record(out / "comparison.rrd", first, a, b, labels, (dpos, dtheta), desired)
    return Comparison(first=a, second=b, labels=labels, summary=summary)


def _differences(a: RunResult, b: RunResult, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and heading [rad] difference of the two runs over their common ticks."""
    dx = a.series["x"][:n] - b.series["x"][:n]
    dy = a.series["y"][:n] - b.series["y"][:n]
    dtheta = np.abs(wrap_angle(a.series["theta"][:n] - b.series["theta"][:n]))
    return np.hypot(dx, dy), dtheta


def _record(
    path: Path,
    scenario: Scenario,
    a: RunResult,
    b: RunResult,
    labels: tuple[str, str],
    differences: tuple[np.ndarray, np.ndarray],
    desired: np.ndarray,
) -> None:
    """comparison.rrd: both walkers, and their position and heading ``differences`` over the
    common ticks (:func:`_differences`); ``desired``: the path's polyline."""
    from friwalk_mj.model import reference_model
    from friwalk_mj.recording import record_runs

    dpos, dtheta = differences
    t = a.series["t"][: len(dpos)]
    record_runs(
        path,
        [(labels[0], a.series), (labels[1], b.series)],
        recording_id=f"{scenario.name}-seed{scenario.seed}-{labels[0]}-vs-{labels[1]}",
        path_xy=desired,
        T_d=scenario.guidance.T_d,
        model=reference_model(scenario.walker.scene),
        controller=scenario.controller,
        extra={"difference/position_m": (t, dpos), "difference/heading_rad": (t, dtheta)},
    )


def write_figure(
    path: Path,
    scenario: Scenario,
    a: RunResult,
    b: RunResult,
    labels: tuple[str, str],
    dpos: np.ndarray,
    desired: np.ndarray,
) -> None:
    """comparison.png: both travelled paths over the ``desired`` one (its polyline), the
    lateral error, the speed, the brake torques and the position difference ``dpos`` [m] over
    the common ticks."""
    from matplotlib.figure import Figure  # no pyplot: no global backend, no GUI

    n = len(dpos)
    fig = Figure(figsize=(12, 9), layout="constrained")
    grid = fig.add_gridspec(3, 2)
    ax_path = fig.add_subplot(grid[0:2, 0])
    ax_l, ax_v = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    ax_tau, ax_d = fig.add_subplot(grid[2, 0]), fig.add_subplot(grid[2, 1])
    ax_path.plot(desired[:, 0], desired[:, 1], color="0.6", lw=3, label="desired path")
    for k, (label, result) in enumerate(zip(labels, (a, b), strict=True)):
        s, color = result.series, f"C{k}"
        ax_path.plot(s["x"], s["y"], color=color, lw=1.2, label=label)
        ax_l.plot(s["t"], s["l"], color=color, label=label)
        ax_v.plot(s["t"], s["v"], color=color, label=label)
        ax_tau.plot(s["t"], s["tau_b_left"], color=color, label=f"{label} left")
        ax_tau.plot(s["t"], s["tau_b_right"], color=color, ls="--", label=f"{label} right")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title="Travelled paths")
    ax_l.set(ylabel="lateral error l [m]", title="Lateral error")
    ax_v.set(ylabel="forward speed v [m/s]", title="Speed")
    ax_tau.set(xlabel="t [s]", ylabel="brake torque [N m]", title="Brake torques")
    ax_d.plot(a.series["t"][:n], 100 * dpos, color="k")
    ax_d.set(
        xlabel="t [s]",
        ylabel="position difference [cm]",
        title=f"Position difference {labels[0]} - {labels[1]}",
    )
    for ax in (ax_path, ax_l, ax_v, ax_tau, ax_d):
        ax.grid(alpha=0.3)
    for ax in (ax_path, ax_l, ax_v, ax_tau):
        ax.legend(fontsize="small")
    fig.suptitle(f"{scenario.name}: {labels[0]} against {labels[1]} (seed {scenario.seed})")
    fig.savefig(path, dpi=100)


def render_markdown(
    summary: dict[str, Any], a: RunResult, b: RunResult, recorded: bool = True
) -> str:
    """A readable comparison report of the runs ``a`` and ``b`` (``summary["labels"]``);
    ``recorded``: comparison.rrd was written."""
    la, lb = summary["labels"]

    def fmt(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, bool | int):
            return str(value)
        return f"{value:.3f}"

    rows = [f"| metric | {la} | {lb} | {la} - {lb} |", "| --- | --- | --- | --- |"]
    for key in COMPARED_METRICS:
        rows.append(
            f"| {key} | {fmt(_get(a, key))} | {fmt(_get(b, key))} | "
            f"{fmt(summary['metric_deltas'][key])} |"
        )
    title = (
        "MuJoCo versus the ideal unicycle"
        if (la, lb) == ("mujoco", "unicycle")
        else f"{la} versus {lb} ({', '.join(summary['against'])})"
    )
    return "\n".join(
        [
            f"# {summary['scenario']}: {title}",
            "",
            f"Position difference: max {summary['position_difference_max_m']:.3f} m, "
            f"RMS {summary['position_difference_rms_m']:.3f} m; heading difference: max "
            f"{summary['heading_difference_max_rad']:.3f} rad, RMS "
            f"{summary['heading_difference_rms_rad']:.3f} rad "
            f"(over {summary['common_ticks']} common ticks).",
            "",
            *rows,
            "",
            "## Where and why they differ",
            "",
            *[f"- {line}" for line in summary["account"]],
            "",
            "Figure: comparison.png; "
            + ("recording of both: comparison.rrd; " if recorded else "")
            + f"the runs: {la}/, {lb}/.",
            "",
        ]
    )
