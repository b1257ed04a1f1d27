"""Performance benchmarks of friwalk-mj: ``python -m friwalk_mj.benchmarks.run_all``.

The modules, each with ``run(quick: bool = False) -> list[Result]`` that prints its figures as it
goes and returns the figures it is judged by (and some reported without a target):

- ``bench_allocation``: closed-form OCB against ``scipy.optimize.linprog`` (HiGHS).
- ``bench_tick``: one 10 ms control tick (estimator + guidance) on inputs from a real run.
- ``bench_loop``: closed-loop runs against a bare ``mj_step`` loop of the same model.
- ``bench_memory``: peak resident memory of 60 s and 600 s recorded runs (fresh subprocesses).
- ``bench_growth``: cost per simulated second against path length and batch size.
- ``bench_estimation``: the estimators on a loaded walker, a slope and a slippery floor
  (accuracy, slip detection; no timing).
- ``bench_batch``: the batched engine against bare ``mujoco.batch`` physics and the per-run sweep.

Timing rules (the machine is small and noisy): warm up first, interleave the things compared in
one process so that a ratio is measured side by side, repeat, and report medians.
"""

from __future__ import annotations

import gc
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from friwalk_mj.scenarios import Scenario

__all__ = [
    "Result",
    "bench_main",
    "format_table",
    "gc_paused",
    "judged",
    "median",
    "on_path",
    "pyinstrument_profile",
    "report",
    "serpentine",
]


@dataclass(frozen=True)
class Result:
    """One benchmark figure.

    Attributes:
        name: what was measured, e.g. ``allocation.speedup``.
        value: the figure.
        unit: its unit (``us``, ``x``, ``MB``, ...).
        target: the target as text (``>= 500``), or ``"report"`` for a figure without one.
        passed: True/False for a judged figure, None for a reported one.
        note: one short line of context (optional).
    """

    name: str
    value: float
    unit: str
    target: str
    passed: bool | None
    note: str = ""


def judged(name: str, value: float, unit: str, op: str, bound: float, note: str = "") -> Result:
    """A figure judged against ``value <op> bound`` (op ``>=`` or ``<=``); NaN never passes."""
    if op == ">=":
        passed = value >= bound
    elif op == "<=":
        passed = value <= bound
    else:
        raise ValueError(f"op must be '>=' or '<=', got {op!r}")
    return Result(name, value, unit, f"{op} {bound:g}", bool(passed and math.isfinite(value)), note)


def report(name: str, value: float, unit: str, note: str = "") -> Result:
    """A figure reported without a target."""
    return Result(name, value, unit, "report", None, note)


def serpentine(length: float, lane: float = 20.0, spacing: float = 4.0) -> list[list[float]]:
    """Waypoints of a back-and-forth path of at least ``length`` metres: lanes of ``lane`` m
    along x, ``spacing`` m apart in y, starting at (0, 0) heading +x (corners need a radius
    of at most spacing / 2)."""
    points = [[0.0, 0.0]]
    x, y, total = 0.0, 0.0, 0.0
    while total < length:
        x = lane - x
        points.append([x, y])
        y += spacing
        points.append([x, y])
        total += lane + spacing
    return points


def on_path(base: Scenario, waypoints: Sequence[Sequence[float]], duration: float) -> Scenario:
    """``base`` (a Scenario) on the path through ``waypoints``, started at rest on its first
    point heading along its first segment, with ``duration`` [s]; via ``--set``-style overrides."""
    import json

    from friwalk_mj import scenarios

    (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
    heading = math.atan2(y1 - y0, x1 - x0)
    return scenarios.with_overrides(
        base,
        {
            "path.waypoints": json.dumps([list(map(float, p)) for p in waypoints]),
            "initial_pose": json.dumps([float(x0), float(y0), heading]),
            "duration": repr(float(duration)),
        },
    )


def median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


@contextmanager
def gc_paused() -> Iterator[None]:
    """Collect, then keep the cyclic garbage collector off inside the block (timing only)."""
    enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        return str(value)
    a = abs(value)
    if a == 0.0:
        return "0"
    if a >= 1e5 or a < 1e-3:
        return f"{value:.3g}"
    if a >= 100:
        return f"{value:.0f}"
    if a >= 10:
        return f"{value:.1f}"
    return f"{value:.3g}"


def format_table(results: Sequence[Result]) -> str:
    """The results as a fixed-width text table."""
    rows = [("figure", "value", "unit", "target", "status", "note")]
    for r in results:
        status = "report" if r.passed is None else ("PASS" if r.passed else "MISS")
        rows.append((r.name, _fmt(r.value), r.unit, r.target, status, r.note))
    widths = [max(len(row[i]) for row in rows) for i in range(5)]
    lines = []
    for k, row in enumerate(rows):
        cells = [row[i].ljust(widths[i]) if i != 1 else row[i].rjust(widths[i]) for i in range(5)]
        lines.append("  ".join(cells) + ("  " + row[5] if row[5] else ""))
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def pyinstrument_profile(work: Callable[[], object], out: str, interval: float) -> str:
    """Profile ``work()`` with pyinstrument (``pip install pyinstrument``); write the text tree
    to ``out`` and return it."""
    try:
        from pyinstrument import Profiler
    except ImportError as error:  # not a project dependency
        raise SystemExit("profiling needs pyinstrument: pip install pyinstrument") from error
    profiler = Profiler(interval=interval)
    profiler.start()
    work()
    profiler.stop()
    text = profiler.output_text(unicode=False, color=False)
    with open(out, "w") as handle:
        handle.write(text)
    return text


def status_mb(field: str = "VmRSS") -> float:
    """A memory figure of this process from /proc/self/status [MB] (``VmRSS`` resident now,
    ``VmHWM`` its peak; Linux only, NaN elsewhere)."""
    try:
        lines = Path("/proc/self/status").read_text().splitlines()
    except OSError:
        return float("nan")
    for line in lines:
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def bench_main(
    run: Callable[..., list[Result]],
    argv: Sequence[str] | None = None,
    profile: Callable[[], None] | None = None,
) -> int:
    """``python -m friwalk_mj.benchmarks.bench_x [--quick | --profile]``: run and print the table
    (exit code :func:`exit_code`), or profile the benchmark's workload (where it has one). An unknown
    option is refused (exit 2) before anything runs."""
    import argparse

    module = sys.modules[run.__module__]
    name = Path(module.__file__ or "bench").stem
    parser = argparse.ArgumentParser(
        prog=f"python -m friwalk_mj.benchmarks.{name}",
        description=(module.__doc__ or "").strip().split("\n", 1)[0],
    )
    parser.add_argument(
        "--quick", action="store_true", help="small sizes: checks that it runs, not targets"
    )
    if profile is not None:
        parser.add_argument(
            "--profile", action="store_true", help="cProfile the workload instead of timing it"
        )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if getattr(args, "profile", False):
        assert profile is not None
        profile()
        return 0
    start = time.perf_counter()
    results = run(quick=args.quick)
    print()
    print(format_table(results))
    print(f"({time.perf_counter() - start:.0f} s)")
    return exit_code(results, args.quick)


def exit_code(results: Sequence[Result], quick: bool) -> int:
    """1 when a target is missed; with ``quick`` (small sizes, which check that the benchmarks
    run) only when a benchmark broke (its ``.error`` figure); else 0."""
    if quick:
        return 1 if any(r.name.endswith(".error") for r in results) else 0
    return 1 if any(r.passed is False for r in results) else 0
