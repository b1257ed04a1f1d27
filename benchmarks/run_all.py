"""Run all the benchmarks, print one table, exit 1 when any target is missed (with ``--quick``:
only when a benchmark breaks; its small sizes check that they run, not targets).

    python -m friwalk_mj.benchmarks.run_all [--quick] [--only allocation,tick] [--json results.json]

``add_bench_parser(subparsers)`` and ``cmd_bench(args)`` make the same thing a ``friwalk bench``
subcommand (``friwalk_mj.cli``); ``benchmarks`` must then be an installed package.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import platform
import sys
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from friwalk_mj.benchmarks import Result, exit_code, format_table

BENCHES: tuple[str, ...] = (
    "allocation",
    "tick",
    "loop",
    "memory",
    "growth",
    "estimation",
    "env",
    "batch",
)
EXIT_MISSED = 1
EXIT_USAGE = 2


def machine() -> dict[str, Any]:
    """nproc, CPU model, Python and the date, for the record."""
    import os

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "python": platform.python_version(),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def run_benches(names: Sequence[str], quick: bool = False) -> list[Result]:
    """Run the named benchmarks in order; a benchmark that raises counts as one missed figure."""
    results: list[Result] = []
    for name in names:
        module = importlib.import_module(f"friwalk_mj.benchmarks.bench_{name}")
        start = time.perf_counter()
        try:
            results += module.run(quick=quick)
        except Exception as error:  # a broken benchmark is a failed benchmark, not a crash
            print(f"[{name}] FAILED: {type(error).__name__}: {error}", file=sys.stderr)
            results.append(Result(f"{name}.error", float("nan"), "", "runs", False, str(error)))
        print(f"[{name}] done in {time.perf_counter() - start:.0f} s\n", flush=True)
    return results


def _names(text: str | None) -> list[str]:
    if not text:
        return list(BENCHES)
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        raise ValueError(f"unknown benchmark(s) {unknown}; choose from {', '.join(BENCHES)}")
    return names


def add_bench_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``bench`` to an argparse subparsers object (``friwalk bench``)."""
    parser = subparsers.add_parser(
        "bench", help="performance benchmarks: figures against their targets (minutes)"
    )
    _arguments(parser)
    return parser


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--quick", action="store_true", help="small sizes: checks the benchmarks run, not targets"
    )
    parser.add_argument(
        "--only",
        metavar="NAMES",
        help=f"comma-separated subset of {','.join(BENCHES)} (default: all)",
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmarks of ``args``; 0 when every target is met, 1 when one is missed, 2 on a
    bad ``--only``."""
    try:
        names = _names(args.only)
    except ValueError as error:
        print(f"friwalk bench: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    info = machine()
    print(
        f"friwalk bench{' --quick' if args.quick else ''}: {', '.join(names)}; {info['nproc']} "
        f"CPUs, {info['cpu']}, Python {info['python']}, {info['date']}\n",
        flush=True,
    )
    start = time.perf_counter()
    results = run_benches(names, quick=args.quick)
    missed = [r for r in results if r.passed is False]
    print(format_table(results))
    print(
        f"\n{len(results)} figures, {sum(r.passed is True for r in results)} targets met, "
        f"{len(missed)} missed ({time.perf_counter() - start:.0f} s)"
        + (f": {', '.join(r.name for r in missed)}" if missed else "")
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "machine": info,
            "quick": bool(args.quick),
            "results": [dataclasses.asdict(r) for r in results],
        }
        args.json.write_text(json.dumps(payload, indent=2, allow_nan=True) + "\n")
    return exit_code(results, args.quick)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m friwalk_mj.benchmarks.run_all", description=__doc__
    )
    _arguments(parser)
    return cmd_bench(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
