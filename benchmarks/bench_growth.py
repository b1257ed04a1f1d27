"""Cost growth: wall time per simulated second against path length and against batch size.

Path length: paper-cooperative (MuJoCo, guidance, estimation) on straight paths of 10, 40 and
160 m, started at rest on the path's start heading along it, run by ``runner.run`` into a
temporary run directory with ``record=True`` until completed (duration L / 0.3 m/s + 30 s as a
cap; the person walks at ~0.6 m/s). Rounds interleave the lengths. The fixed cost of a run
(compiling the model, the Recorder, files) makes the wall time per simulated second of short runs
larger, so linearity is judged on the marginal cost: the slope (wall time per simulated second)
between 40 and 160 m over the slope between 10 and 40 m must be <= 1.25. The same without
recording is reported.

Batch size: 1, 2 and 4 sequential recorded runs of paper-cooperative in one fresh process each
(after one short warm-up run in that process), timed run by run; linear when the mean time per
run of the batch of 4 is <= 1.25x that of the batch of 1 and the 4th run of the batch of 4 is no
slower than 1.25x its 1st. The resident memory after each run is printed (a leak would grow it).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.benchmarks import Result, bench_main, judged, median, on_path, report, status_mb

LENGTHS = (10.0, 40.0, 160.0)
QUICK_LENGTHS = (5.0, 10.0, 20.0)
BATCHES = (1, 2, 4)
ROUNDS = 3
QUICK_ROUNDS = 1
LINEAR_TOLERANCE = 1.25


def straight(length: float, record: bool) -> tuple[float, float]:
    """(wall [s], simulated [s]) of one run on a straight path of ``length`` m."""
    from friwalk_mj import scenarios
    from friwalk_mj.runner import run

    scenario = on_path(
        dataclasses.replace(scenarios.get("paper-cooperative"), plant="mujoco"),
        [[0.0, 0.0], [length, 0.0]],
        length / 0.3 + 30.0,
    )
    with tempfile.TemporaryDirectory(prefix="friwalk-bench-growth-") as out:
        start = time.perf_counter()
        result = run(scenario, out if record else None, record=record)
        wall = time.perf_counter() - start
    if not result.metrics["completed"]:
        print(f"[growth] warning: the {length:.0f} m path was not completed")
    return wall, len(result.series["t"]) * scenario.control_period


def batch_child(n: int, quick: bool) -> dict[str, Any]:
    """In a fresh process: a warm-up run, then ``n`` timed recorded runs."""
    from friwalk_mj import scenarios
    from friwalk_mj.runner import run

    base = dataclasses.replace(scenarios.get("paper-cooperative"), plant="mujoco")
    scenario = dataclasses.replace(base, duration=5.0) if quick else base
    with tempfile.TemporaryDirectory(prefix="friwalk-bench-batch-") as out:
        run(dataclasses.replace(base, duration=2.0), Path(out) / "warm-up", record=True)
        walls, sims, rss = [], [], []
        for k in range(n):
            start = time.perf_counter()
            result = run(scenario, Path(out) / f"run{k}", record=True)
            walls.append(time.perf_counter() - start)
            sims.append(len(result.series["t"]) * scenario.control_period)
            rss.append(status_mb())
    return {"walls": walls, "sims": sims, "rss": rss}


def batch(n: int, quick: bool) -> dict[str, Any]:
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "friwalk_mj.benchmarks.bench_growth", "--batch-child", str(n)]
    proc = subprocess.run(
        cmd + (["--quick"] if quick else []), capture_output=True, text=True, env=env, check=False
    )
    if proc.returncode != 0:
        raise RuntimeError(f"batch child ({n}) failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _slopes(walls: dict[float, float], sims: dict[float, float]) -> list[float]:
    keys = sorted(walls)
    return [(walls[b] - walls[a]) / (sims[b] - sims[a]) for a, b in itertools.pairwise(keys)]


def run(quick: bool = False) -> list[Result]:
    lengths = QUICK_LENGTHS if quick else LENGTHS
    rounds = QUICK_ROUNDS if quick else ROUNDS
    print(f"[growth] straight paths {', '.join(f'{x:.0f}' for x in lengths)} m, {rounds} rounds")
    straight(min(lengths), True)  # warm-up
    walls: dict[bool, dict[float, list[float]]] = {True: {}, False: {}}
    sims: dict[bool, dict[float, list[float]]] = {True: {}, False: {}}
    for _ in range(rounds):
        for record in (True, False):
            for length in lengths:
                w, s = straight(length, record)
                walls[record].setdefault(length, []).append(w)
                sims[record].setdefault(length, []).append(s)
    results: list[Result] = []
    slope_ratio: dict[bool, float] = {}
    for record in (True, False):
        wall = {k: median(v) for k, v in walls[record].items()}
        sim = {k: median(v) for k, v in sims[record].items()}
        slopes = _slopes(wall, sim)
        slope_ratio[record] = slopes[-1] / slopes[0]
        label = "recorded" if record else "no recording"
        for length in lengths:
            print(
                f"[growth] {label}, {length:.0f} m: {sim[length]:.1f} s simulated in "
                f"{wall[length]:.2f} s = {1e3 * wall[length] / sim[length]:.1f} ms per simulated s, "
                f"{1e3 * wall[length] / length:.0f} ms per metre"
            )
        fit = np.polyfit([sim[k] for k in lengths], [wall[k] for k in lengths], 1)
        print(
            f"[growth] {label}: marginal {', '.join(f'{1e3 * x:.1f}' for x in slopes)} ms per "
            f"simulated s (ratio {slope_ratio[record]:.2f}); fit wall = {fit[1]:.2f} s + "
            f"{1e3 * fit[0]:.1f} ms x simulated s; "
            + ("linear" if slope_ratio[record] <= LINEAR_TOLERANCE else "NOT linear")
        )
        if record:
            results.append(report("growth.length_fixed_cost", float(fit[1]), "s", "per run, fit"))
            results.append(
                report("growth.length_marginal", 1e3 * slopes[-1], "ms/sim-s", "longest pair")
            )
    results.append(
        judged(
            "growth.length_slope_ratio",
            slope_ratio[True],
            "x",
            "<=",
            LINEAR_TOLERANCE,
            "marginal cost, long / short pair, recorded",
        )
    )
    results.append(
        report("growth.length_slope_ratio_no_record", slope_ratio[False], "x", "record=False")
    )

    print(f"[growth] batches of {', '.join(map(str, BATCHES))} sequential recorded runs")
    per_run: dict[int, list[float]] = {}
    last_first: list[float] = []
    for _ in range(rounds):
        for n in BATCHES:
            b = batch(n, quick)
            per_run.setdefault(n, []).append(float(np.mean(b["walls"])))
            if n == max(BATCHES):
                last_first.append(b["walls"][-1] / b["walls"][0])
            print(
                f"[growth] batch of {n}: runs {', '.join(f'{x:.2f}' for x in b['walls'])} s "
                f"({b['sims'][0]:.1f} s simulated each), total {sum(b['walls']):.2f} s; RSS after "
                f"each {', '.join(f'{x:.0f}' for x in b['rss'])} MB"
            )
    m = {n: median(v) for n, v in per_run.items()}
    big, small = max(BATCHES), min(BATCHES)
    ratio = m[big] / m[small]
    print(
        "[growth] time per run: "
        + ", ".join(f"batch {n}: {m[n]:.2f} s" for n in BATCHES)
        + f"; batch {big} / batch {small} = {ratio:.2f}, last / first run in batch {big} = "
        f"{median(last_first):.2f}; "
        + ("linear" if max(ratio, median(last_first)) <= LINEAR_TOLERANCE else "NOT linear")
    )
    results += [
        report("growth.batch_per_run_1", m[small], "s", "paper-cooperative, recorded"),
        judged(
            "growth.batch_ratio", ratio, "x", "<=", LINEAR_TOLERANCE, f"per run, {big} / {small}"
        ),
        judged(
            "growth.batch_last_first",
            median(last_first),
            "x",
            "<=",
            LINEAR_TOLERANCE,
            f"run {big} / run 1 of a batch",
        ),
    ]
    return results


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--batch-child":
        print(json.dumps(batch_child(int(sys.argv[2]), "--quick" in sys.argv)))
        raise SystemExit(0)
    raise SystemExit(bench_main(run))
