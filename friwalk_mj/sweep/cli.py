"""``friwalk sweep``: the command line of the sweep (wired into ``friwalk_mj.cli``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from friwalk_mj import scenarios
from friwalk_mj.options import add_scenario_argument, add_scenarios_dir_option, add_set_option
from friwalk_mj.sweep import run_sweep
from friwalk_mj.sweep.engine import DEFAULT_BATCH
from friwalk_mj.sweep.spec import SweepSpec, parse_grid, parse_jitter

# --------------------------------------------------------------------------------------------
# Command line (wired into friwalk_mj.cli)


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``friwalk sweep`` to the ``friwalk`` sub-commands."""
    parser = subparsers.add_parser(
        "sweep",
        help="run a scenario over a parameter grid times seeds (parallel, resumable)",
        description=(
            "Run NAME over the cartesian product of the --grid values, --seeds runs per grid "
            "point. Writes runs/<id>/, results.csv, summary.md/.csv/.png into --out; running "
            "the same command again skips the runs already done."
        ),
    )
    add_scenario_argument(parser)
    add_scenarios_dir_option(parser)
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis, e.g. --grid guidance.T_d=0.02,0.1,0.5 (repeatable)",
    )
    parser.add_argument("--seeds", type=int, default=1, help="runs per grid point (default 1)")
    add_set_option(parser, "override a field of every run, e.g. --set duration=60 (repeatable)")
    parser.add_argument(
        "--jitter",
        action="append",
        default=[],
        metavar="KEY=REL",
        help="per run, scale KEY by (1 + REL u), u ~ U(-1, 1) seeded by the run (repeatable)",
    )
    parser.add_argument(
        "--workers", type=int, help="local worker processes (default: the CPUs available)"
    )
    add_batch_option(parser)
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask scheduler, e.g. tcp://HOST:8786 (needs `distributed`)",
    )
    parser.add_argument("--out", type=Path, help="sweep folder (default: runs/sweep-NAME)")
    add_overwrite_option(parser, "sweep")
    parser.add_argument(
        "--record", action="store_true", help="keep each run's recording.rrd (large)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def add_batch_option(parser: argparse.ArgumentParser) -> None:
    """``--batch N``: runs stepped in lockstep per worker (``friwalk_mj.batch``)."""
    parser.add_argument(
        "--batch",
        type=int,
        metavar="N",
        help=f"runs stepped together per worker, one batched physics step per tick (default "
        f"{DEFAULT_BATCH}; 1 is one run at a time on the scalar loop); the results do not depend "
        "on it",
    )


def add_overwrite_option(parser: argparse.ArgumentParser, kind: str) -> None:
    """``--overwrite``: replace a --out folder that holds another sweep (or league)."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help=f"empty --out first if it holds another {kind} (otherwise refused; the same "
        f"{kind} resumes)",
    )


def spec_from_args(args: argparse.Namespace) -> SweepSpec:
    """The ``SweepSpec`` of parsed ``friwalk sweep`` arguments."""
    return SweepSpec(
        scenario=args.name,
        grid=tuple(parse_grid(text) for text in args.grid),
        seeds=args.seeds,
        overrides=tuple(args.overrides),
        record=args.record,
        jitter=tuple(parse_jitter(text) for text in args.jitter),
    )


def cmd_sweep(args: argparse.Namespace) -> int:
    """``friwalk sweep``: 0 if every run finished, 1 if some failed, 130 if interrupted.

    Raises ScenarioError (printed by ``friwalk``'s main as a usage error) on bad arguments.
    """
    spec = spec_from_args(args)
    name = scenarios.load(spec.scenario).name
    out = args.out if args.out is not None else Path("runs") / f"sweep-{name}"
    try:
        result = run_sweep(
            spec,
            out,
            workers=args.workers,
            batch=args.batch,
            scheduler=args.scheduler,
            progress=not args.no_progress,
            overwrite=args.overwrite,
        )
    except KeyboardInterrupt:
        print(
            f"friwalk: sweep interrupted; files written for the runs done. Run the same "
            f"command again to resume ({out}/).",
            file=sys.stderr,
        )
        return 130
    total = len(result.runs)
    print(
        f"sweep {name}: {total} runs, {result.finished} finished, {result.failed} failed"
        f" ({result.skipped} already done, {result.ran} run in {result.wall_time_s:.1f} s)"
    )
    print(f"results.csv, summary.md, summary.png in {result.out_dir}/")
    if result.failed:
        print(f"failed runs: see the error column of {result.files['results.csv']}")
    return 1 if result.failed else 0
