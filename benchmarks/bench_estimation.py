"""Estimation on the real walker: unknown payload, slope and slippery floor (docs/estimation.md).

    python -m friwalk_mj.benchmarks.bench_estimation [--quick]

``paper-cooperative`` on MuJoCo, guided, under four conditions: nominal, 10 kg on the seat
(``walker.payload_mass=10``), a 0.03 rad slope (``walker.slope=0.03``) and floor friction 0.3
(``walker.floor_friction=0.3``), each with the estimators ``paper``, ``coupled``, ``adaptive``
and ``oracle``, over ``SEEDS`` seeds (the scenario's seed 0, 1, 2, 3: the person's disturbance
phase and the sensor noise); figures are means over the seeds. Slip flagged on a dry floor is
counted over the dry conditions' ``adaptive`` runs and every registered scenario on its own dry
floor (with ``adaptive``).

A tick slips when a rear wheel's contact moves over the floor faster than ``SLIP_SPEED``
(``GroundTruth.slip_left/right``): 1 cm/s, twice the most MuJoCo's soft contacts creep on a dry
floor (5.3 mm/s, in the sharpest turn of ``paper-cooperative``) and under 2 % of walking speed.

Judged (the targets):
- ``adaptive`` human-torque RMSE with 10 kg and on the slope, each <= 1.3x its own nominal;
- ``adaptive`` nominal RMSE <= ``coupled``'s;
- slip recall on floor friction 0.3 >= 0.9 (flagged slipping ticks / slipping ticks);
- no false slip flag on the dry floors: 0 flagged ticks farther than ``SLIP_WINDOW`` from any
  slipping tick. Dry floors slip too: the population scenarios' people walk up to 1.9 m/s, where
  the paper's viscous rolling resistance (0.1 N m s/rad, 1.9 N m per wheel) asks more of the floor
  than a rear wheel unloaded by a push at handle height holds; those ticks are real slip, and
  recall on them is reported;
- guidance on the ``adaptive`` estimate keeps V below T_d after the transient as on the
  ``oracle``: the smallest difference of ``fraction_V_below_Td`` (adaptive - oracle) over the
  conditions >= 0.

Reported: every RMSE, slip precision, the RMSE from 2 s on (after the start, where no
estimator sees the push that starts at t = 0 and the payload is not yet observable), and a
reference for the payload ratio: the coupled filter built on the true, loaded walker (an
estimator told the payload), the most a payload estimate can bring.
``--quick``: one seed, 6 s runs, every figure reported (checks it runs, judges nothing).

The sweeps' figure and table (docs/estimation.md) come from ``friwalk sweep`` runs over the
estimators and one walker variable each, read back from their ``results.csv``:

    friwalk sweep paper-cooperative --grid estimator=paper,coupled,adaptive \
        --grid walker.payload_mass=0,5,10,15,20 --seeds 3 --out OUT/payload
    (likewise walker.slope=-0.05,-0.025,0,0.025,0.05 and walker.floor_friction=0.2,...,1.0)
    python -m friwalk_mj.benchmarks.bench_estimation --figure FIGURE.png OUT/payload ...
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from friwalk_mj.benchmarks import Result, bench_main, judged, report

SCENARIO = "paper-cooperative"
CONDITIONS: dict[str, tuple[str, ...]] = {
    "nominal": (),
    "payload": ("walker.payload_mass=10",),
    "slope": ("walker.slope=0.03",),
    "slippery": ("walker.floor_friction=0.3",),
}
ESTIMATORS = ("paper", "coupled", "adaptive", "oracle")
SEEDS = (0, 1, 2, 3)
SLIP_SPEED = 0.01  # [m/s]
# A flag this close to a slipping tick belongs to that slip [s]: the estimator holds a flag
# 0.1 s (``slip_hold``) after its last failed test, and its kinematic test sees a skid as it
# builds, up to as long before the contact speed reaches ``SLIP_SPEED``.
SLIP_WINDOW = 0.2
START = 2.0  # [s]
TARGET_RATIO = 1.3
TARGET_RECALL = 0.9
QUICK_DURATION = 6.0  # [s]


def slip_counts(series: Mapping[str, np.ndarray]) -> tuple[int, int, int, int]:
    """(slipping ticks, flagged ticks, flagged slipping ticks, false flags) of a run's series.

    A false flag is a flagged tick with no slipping tick within ``SLIP_WINDOW`` either side.
    """
    truth = np.maximum(series["slip_left"], series["slip_right"]) > SLIP_SPEED
    flagged = series["est_slip"] > 0.5
    dt = float(series["t"][1] - series["t"][0]) if len(series["t"]) > 1 else 1.0
    reach = round(SLIP_WINDOW / dt)
    near = np.convolve(truth.astype(int), np.ones(2 * reach + 1, int), mode="same") > 0
    false_flags = int(np.count_nonzero(flagged & ~near))
    return int(truth.sum()), int(flagged.sum()), int(np.count_nonzero(truth & flagged)), false_flags


def torque_rmse(series: Mapping[str, np.ndarray], start: float = 0.0) -> float:
    """Human-torque RMSE over both wheels from ``start`` [s] on (the metric's, from 0)."""
    keep = series["t"] >= start
    errors = [
        series[f"est_tau_h_{side}"][keep] - series[f"tau_h_{side}"][keep]
        for side in ("left", "right")
    ]
    return float(np.sqrt(np.mean(np.square(errors))))


def _run(overrides: Sequence[str], duration: float | None) -> tuple[dict[str, Any], Any]:
    from friwalk_mj import scenarios
    from friwalk_mj.assembly import simulate

    scenario = scenarios.with_overrides(scenarios.get(SCENARIO), tuple(overrides))
    if duration is not None:
        scenario = scenarios.with_overrides(scenario, (f"duration={duration}",))
    result = simulate(scenario)
    return dict(result.metrics), result.series


def known_payload_rmse(overrides: Sequence[str], duration: float | None) -> tuple[float, float]:
    """(RMSE, RMSE from ``START``) of the coupled filter built on the scenario's true walker,
    payload included: the run of ``make_loop`` with its on-board estimator replaced (the
    assembly builds it on the nominal walker, as a walker knows itself)."""
    from friwalk_mj import scenarios
    from friwalk_mj.assembly import brake_model, make_loop
    from friwalk_mj.controllers.estimation import make_estimator
    from friwalk_mj.model import walker_params

    scenario = scenarios.with_overrides(scenarios.get(SCENARIO), tuple(overrides))
    if duration is not None:
        scenario = scenarios.with_overrides(scenario, (f"duration={duration}",))
    loop = make_loop(scenario)
    loop.onboard._estimator = make_estimator(
        "coupled",
        walker_params(scenario.walker),
        scenario.control_period,
        scenario.sensors.estimator_params(),
        brake_model(scenario),
    )
    result = loop.run()
    return result.metrics["human_torque_rmse_Nm"], torque_rmse(result.series, START)


def run(quick: bool = False) -> list[Result]:
    from friwalk_mj import scenarios
    from friwalk_mj.assembly import simulate

    seeds = SEEDS[:1] if quick else SEEDS
    duration = QUICK_DURATION if quick else None
    figures: dict[tuple[str, str], dict[str, float]] = {}
    slips = [0, 0, 0, 0]
    dry = [0, 0, 0, 0]  # slip_counts summed over the dry-floor runs
    dry_runs = 0
    start_time = time.perf_counter()
    for condition, overrides in CONDITIONS.items():
        for estimator in ESTIMATORS:
            acc: dict[str, list[float]] = {}
            for seed in seeds:
                metrics, series = _run(
                    (*overrides, f"estimator={estimator}", f"seed={seed}"), duration
                )
                acc.setdefault("rmse", []).append(metrics["human_torque_rmse_Nm"])
                acc.setdefault("rmse_after_start", []).append(torque_rmse(series, START))
                acc.setdefault("V_below", []).append(metrics["fraction_V_below_Td"] or 0.0)
                acc.setdefault("completed", []).append(float(metrics["completed"]))
                if estimator == "adaptive":
                    counts = slip_counts(series)
                    if condition == "slippery":
                        slips = [a + b for a, b in zip(slips, counts, strict=True)]
                    else:
                        dry = [a + b for a, b in zip(dry, counts, strict=True)]
                        dry_runs += 1
            figures[condition, estimator] = {k: float(np.mean(v)) for k, v in acc.items()}
            f = figures[condition, estimator]
            print(
                f"[estimation] {condition:9s} {estimator:8s} RMSE {f['rmse']:.4f} N m "
                f"(from {START:g} s: {f['rmse_after_start']:.4f}), V <= T_d after the "
                f"transient {100 * f['V_below']:.1f} %, completed {f['completed']:.2f}",
                flush=True,
            )
    for name in scenarios.names():
        scenario = scenarios.with_overrides(scenarios.get(name), ("estimator=adaptive",))
        if duration is not None:
            scenario = scenarios.with_overrides(scenario, (f"duration={duration}",))
        if scenario.walker.floor_friction < 1.0:
            continue
        counts = slip_counts(simulate(scenario).series)
        dry = [a + b for a, b in zip(dry, counts, strict=True)]
        dry_runs += 1
    # (RMSE, RMSE from START) of the coupled filter that knows the walker, by condition: on the
    # nominal walker that is the on-board coupled filter, whose runs were made above.
    on_board = figures["nominal", "coupled"]
    known = {
        "nominal": (on_board["rmse"], on_board["rmse_after_start"]),
        "payload": np.mean(
            [known_payload_rmse((*CONDITIONS["payload"], f"seed={k}"), duration) for k in seeds],
            0,
        ),
    }
    print(
        f"[estimation] coupled filter on the true walker: RMSE {known['nominal'][0]:.4f} N m "
        f"nominal, {known['payload'][0]:.4f} N m with 10 kg "
        f"({known['payload'][0] / known['nominal'][0]:.2f}x; from {START:g} s "
        f"{known['payload'][1] / known['nominal'][1]:.2f}x)"
    )
    truth, flagged, hits, _ = slips
    dry_truth, dry_flagged, dry_hits, dry_false = dry
    dry_recall = dry_hits / dry_truth if dry_truth else math.nan
    recall = hits / truth if truth else math.nan
    precision = hits / flagged if flagged else math.nan
    print(
        f"[estimation] slip on floor friction 0.3 ({len(seeds)} runs): {truth} slipping ticks, "
        f"{flagged} flagged, {hits} both: recall {recall:.3f}, precision {precision:.3f}; "
        f"dry floors ({dry_runs} runs): {dry_truth} slipping ticks, {dry_flagged} flagged, "
        f"{dry_hits} both (recall {dry_recall:.3f}), {dry_false} flagged farther than "
        f"{SLIP_WINDOW:g} s from any slip ({time.perf_counter() - start_time:.0f} s)"
    )
    a = {c: figures[c, "adaptive"] for c in CONDITIONS}
    nominal = a["nominal"]["rmse"]
    v_margin = min(a[c]["V_below"] - figures[c, "oracle"]["V_below"] for c in CONDITIONS)
    check = report if quick else judged
    results = [
        _judge(check, "estimation.payload_ratio", a["payload"]["rmse"] / nominal, "x", "<=",
               TARGET_RATIO, "adaptive, 10 kg / nominal"),
        _judge(check, "estimation.slope_ratio", a["slope"]["rmse"] / nominal, "x", "<=",
               TARGET_RATIO, "adaptive, 0.03 rad / nominal"),
        _judge(check, "estimation.nominal_vs_coupled",
               nominal / figures["nominal", "coupled"]["rmse"], "x", "<=", 1.0,
               "adaptive / coupled, nominal"),
        _judge(check, "estimation.slip_recall", recall, "", ">=", TARGET_RECALL,
               "floor friction 0.3"),
        _judge(check, "estimation.dry_false_slip_ticks", float(dry_false), "ticks", "<=", 0.0,
               f"{dry_runs} dry runs"),
        report("estimation.dry_slip_ticks", float(dry_truth), "ticks",
               "true slip on the dry floors"),
        report("estimation.dry_slip_recall", dry_recall, "", "on the dry floors"),
        _judge(check, "estimation.V_below_Td_vs_oracle", v_margin, "", ">=", 0.0,
               "min over conditions, adaptive - oracle"),
        report("estimation.slip_precision", precision, "", "floor friction 0.3"),
    ]  # fmt: skip
    results += [
        report(f"estimation.rmse.{condition}.{estimator}", f["rmse"], "N m")
        for (condition, estimator), f in figures.items()
        if estimator != "oracle"
    ]
    results += [
        report(f"estimation.rmse_after_start.{c}.adaptive", a[c]["rmse_after_start"], "N m",
               f"from {START:g} s")
        for c in CONDITIONS
    ]  # fmt: skip
    results += [
        report(
            "estimation.payload_ratio_after_start",
            a["payload"]["rmse_after_start"] / a["nominal"]["rmse_after_start"],
            "x",
            f"adaptive, from {START:g} s",
        ),
        report(
            "estimation.payload_ratio_known",
            known["payload"][0] / known["nominal"][0],
            "x",
            "coupled filter told the payload, 10 kg / nominal",
        ),
        report(
            "estimation.payload_ratio_known_after_start",
            known["payload"][1] / known["nominal"][1],
            "x",
            f"the same from {START:g} s",
        ),
    ]
    return results


def _judge(
    check: Any, name: str, value: float, unit: str, op: str, bound: float, note: str
) -> Result:
    if check is report:
        return report(name, value, unit, f"{note} (target {op} {bound:g}; quick: not judged)")
    return judged(name, value, unit, op, bound, note)


SWEEP_LABELS = {
    "walker.payload_mass": ("payload on the seat", "kg"),
    "walker.slope": ("slope, > 0 downhill along x", "rad"),
    "walker.floor_friction": ("floor friction", "-"),
}
METRIC = "human_torque_rmse_Nm"


def sweep_table(folder: str) -> tuple[str, dict[str, dict[float, list[float]]]]:
    """The grid variable of a sweep folder and, per estimator and value, the finished runs'
    human-torque RMSEs (from its ``results.csv``)."""
    import csv
    from pathlib import Path

    with (Path(folder) / "results.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    variable = next(key for key in rows[0] if key in SWEEP_LABELS)
    table: dict[str, dict[float, list[float]]] = {}
    for row in rows:
        if row["status"] != "finished":
            continue
        by_value = table.setdefault(row["estimator"], {})
        by_value.setdefault(float(row[variable]), []).append(float(row[METRIC]))
    return variable, table


def sweep_figure(out: str, folders: Sequence[str]) -> str:
    """Plot the sweeps' median RMSE (with the quartiles) against each variable, one panel per
    sweep, into ``out``; return the markdown table of the medians."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(folders), figsize=(4.2 * len(folders), 3.4), squeeze=False)
    lines = []
    for ax, folder in zip(axes[0], folders, strict=True):
        variable, table = sweep_table(folder)
        label, unit = SWEEP_LABELS[variable]
        values = sorted({v for by_value in table.values() for v in by_value})
        lines += [f"| {label} [{unit}] | " + " | ".join(f"{v:g}" for v in values) + " |"]
        lines += ["| --- |" + " --- |" * len(values)]
        for estimator in ("paper", "coupled", "adaptive"):
            by_value = table.get(estimator, {})
            xs = [v for v in values if v in by_value]
            q = np.array([np.quantile(by_value[v], (0.25, 0.5, 0.75)) for v in xs])
            ax.plot(xs, q[:, 1], marker="o", label=estimator)
            ax.fill_between(xs, q[:, 0], q[:, 2], alpha=0.2)
            cells = [f"{np.median(by_value[v]):.3f}" if v in by_value else "-" for v in values]
            lines.append(f"| {estimator} | " + " | ".join(cells) + " |")
        lines.append("")
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("human-torque RMSE [N m]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend()
    fig.suptitle("paper-cooperative, MuJoCo: median and quartiles over seeds")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--figure":
        print(sweep_figure(sys.argv[2], sys.argv[3:]))
        sys.exit(0)
    sys.exit(bench_main(run))
