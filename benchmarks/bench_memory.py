"""Long runs: peak resident memory of a 600 s and a 3600 s recorded run, each in a fresh process.

Each run is what ``friwalk run`` does (``runner.run`` with the series not kept in memory: the
files get every tick) of paper-uncooperative on MuJoCo (the person keeps pushing away from the path) on a
back-and-forth path of 2400 m (lanes of 20 m, 4 m apart: ``friwalk_mj.benchmarks.serpentine``) so that it
lasts its whole ``duration`` (the paper's 15.8 m path is completed in ~46 s even by this
person), written by ``runner.run`` with ``record=True`` into a temporary run directory. The
child process reads its own ``VmHWM`` (peak resident set) and ``VmRSS`` from
``/proc/self/status`` twice: after imports and model compilation (baseline) and after the run; it also reports the recording's size. The parent prints the
figures; ``getrusage(RUSAGE_CHILDREN).ru_maxrss`` is printed as a cross-check (it is the largest
child so far, so it only confirms the larger run).

Judged: peak of the 3600 s run <= 1.2x the peak of the 600 s run. Reported: recording and
timeseries.parquet size per
simulated second of both runs (a constant rate means the recording grows linearly), and the same
pair of runs without recording (``record=False``), which separates the loop's memory from the
recorder's, and the long run with its series kept in memory (the Python API's default,
``keep_series=True``: 50 float columns per tick, 0.4 kB per tick, linear in the run by nature).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from friwalk_mj.benchmarks import Result, bench_main, judged, on_path, report, serpentine, status_mb

SCENARIO = "paper-uncooperative"
DURATIONS = (600.0, 3600.0)
QUICK_DURATIONS = (10.0, 60.0)
TARGET_RATIO = 1.2
PATH_LENGTH = 2400.0  # [m] of waypoints; 3600 s at 0.6 m/s is 2160 m


def child(
    duration: float, out_dir: str, record: bool = True, keep: bool = False
) -> dict[str, float]:
    """Run in the fresh process: one run; returns the figures (memory in MB)."""
    import dataclasses

    from friwalk_mj import scenarios
    from friwalk_mj.model import load_model
    from friwalk_mj.mujoco_plant import MujocoPlant
    from friwalk_mj.recording import Recorder  # noqa: F401 - import cost belongs to the baseline
    from friwalk_mj.runner import run

    base = dataclasses.replace(scenarios.get(SCENARIO), plant="mujoco")
    scenario = on_path(base, serpentine(PATH_LENGTH), duration)
    load_model()
    MujocoPlant()
    base_hwm, base_rss = status_mb("VmHWM"), status_mb("VmRSS")
    start = time.perf_counter()
    result = run(scenario, out_dir, record=record, keep_series=keep)
    wall = time.perf_counter() - start
    rrd, parquet = Path(out_dir) / "recording.rrd", Path(out_dir) / "timeseries.parquet"
    size = rrd.stat().st_size / 1e6 if rrd.exists() else 0.0
    return {
        "duration": duration,
        "sim_time": result.metrics["sim_time_s"],
        "completed": bool(result.metrics["completed"]),
        "wall": wall,
        "baseline_hwm_mb": base_hwm,
        "baseline_rss_mb": base_rss,
        "peak_hwm_mb": status_mb("VmHWM"),
        "end_rss_mb": status_mb("VmRSS"),
        "recording_mb": size,
        "parquet_mb": parquet.stat().st_size / 1e6 if parquet.exists() else 0.0,
    }


def measure(duration: float, record: bool = True, keep: bool = False) -> dict[str, float]:
    """One fresh subprocess running :func:`child`; its figures."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="friwalk-bench-mem-") as out:
        flags = ["1" if record else "0", "1" if keep else "0"]
        module = "friwalk_mj.benchmarks.bench_memory"
        proc = subprocess.run(
            [sys.executable, "-m", module, "--child", str(duration), out, *flags],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
    if proc.returncode != 0:
        raise RuntimeError(f"memory child ({duration} s) failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> list[Result]:
    short_d, long_d = QUICK_DURATIONS if quick else DURATIONS
    print(
        f"[memory] {SCENARIO} on mujoco on a {PATH_LENGTH:.0f} m serpentine, recorded, "
        f"{short_d:.0f} s and {long_d:.0f} s runs, each in a fresh process"
    )
    figures = {}
    for d in (short_d, long_d):
        f = measure(d)
        figures[d] = f
        print(
            f"[memory] {d:.0f} s run: {f['sim_time']:.1f} s simulated in {f['wall']:.1f} s "
            f"(completed {f['completed']}); VmHWM baseline {f['baseline_hwm_mb']:.0f} MB -> peak "
            f"{f['peak_hwm_mb']:.0f} MB (+{f['peak_hwm_mb'] - f['baseline_hwm_mb']:.0f} MB), "
            f"RSS at end {f['end_rss_mb']:.0f} MB; recording {f['recording_mb']:.1f} MB "
            f"= {1e3 * f['recording_mb'] / f['sim_time']:.0f} kB per simulated s; "
            f"timeseries.parquet {f['parquet_mb']:.1f} MB"
        )
    bare = {d: measure(d, record=False) for d in (short_d, long_d)}
    for d, f in bare.items():
        print(
            f"[memory] {d:.0f} s run without recording (out dir, record=False): VmHWM baseline "
            f"{f['baseline_hwm_mb']:.0f} MB -> peak {f['peak_hwm_mb']:.0f} MB, RSS at end "
            f"{f['end_rss_mb']:.0f} MB"
        )
    bare_ratio = bare[long_d]["peak_hwm_mb"] / bare[short_d]["peak_hwm_mb"]
    kept = measure(long_d, keep=True)
    kept_ratio = kept["peak_hwm_mb"] / figures[short_d]["peak_hwm_mb"]
    print(
        f"[memory] {long_d:.0f} s run with its series kept in memory: peak {kept['peak_hwm_mb']:.0f}"
        f" MB, {kept_ratio:.2f}x the short run without"
    )
    print(f"[memory] without recording: peak ratio {bare_ratio:.2f}")
    maxrss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"[memory] getrusage(RUSAGE_CHILDREN).ru_maxrss: {maxrss:.0f} MB (largest child)")
    short, long_ = figures[short_d], figures[long_d]
    ratio = long_["peak_hwm_mb"] / short["peak_hwm_mb"]
    growth_short = short["peak_hwm_mb"] - short["baseline_hwm_mb"]
    growth_long = long_["peak_hwm_mb"] - long_["baseline_hwm_mb"]
    per_s = {d: 1e3 * f["recording_mb"] / f["sim_time"] for d, f in figures.items()}
    print(
        f"[memory] peak ratio {long_d:.0f} s / {short_d:.0f} s = {ratio:.2f} (target <= "
        f"{TARGET_RATIO}); growth over baseline {growth_short:.0f} MB -> {growth_long:.0f} MB; "
        f"recording rate {per_s[short_d]:.0f} -> {per_s[long_d]:.0f} kB/s "
        f"({per_s[long_d] / per_s[short_d]:.2f}x)"
    )
    ls, ll = f"{short_d:.0f}s", f"{long_d:.0f}s"
    return [
        report(f"memory.peak_{ls}", short["peak_hwm_mb"], "MB", "VmHWM"),
        report(f"memory.peak_{ll}", long_["peak_hwm_mb"], "MB", "VmHWM"),
        judged("memory.peak_ratio", ratio, "x", "<=", TARGET_RATIO, f"{ll} / {ls}"),
        report(f"memory.run_growth_{ll}", growth_long, "MB", "peak - baseline (imports, model)"),
        report(f"memory.peak_{ll}_no_record", bare[long_d]["peak_hwm_mb"], "MB", "record=False"),
        report(f"memory.peak_{ll}_series_kept", kept["peak_hwm_mb"], "MB", "keep_series=True"),
        report("memory.peak_ratio_series_kept", kept_ratio, "x", f"{ll} kept / {ls}"),
        report("memory.peak_ratio_no_record", bare_ratio, "x", f"{ll} / {ls}, record=False"),
        report(f"memory.recording_rate_{ls}", per_s[short_d], "kB/sim-s", "recording.rrd"),
        report(f"memory.recording_rate_{ll}", per_s[long_d], "kB/sim-s", "recording.rrd"),
        report(f"memory.recording_size_{ll}", long_["recording_mb"], "MB", "recording.rrd"),
    ]


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "--child":
        record, keep = sys.argv[4:5] != ["0"], sys.argv[5:6] == ["1"]
        print(json.dumps(child(float(sys.argv[2]), sys.argv[3], record, keep)))
        raise SystemExit(0)
    raise SystemExit(bench_main(run))
