"""The ``friwalk`` command line: ``friwalk list``, ``friwalk run NAME ...``.

User mistakes (unknown scenario, key or value) print one readable line and exit with status 2;
they never print a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

import scenarios
from scenarios.scenario import PLANTS, ScenarioError

EXIT_USAGE = 2


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="friwalk", description="Passive walker guided by its rear brakes, in MuJoCo."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="list the registered scenarios")
    run = commands.add_parser("run", help="run one scenario")
    run.add_argument("name", help="scenario name (see `friwalk list`)")
    run.add_argument("--plant", choices=PLANTS, help="override the scenario's plant")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. --set guidance.T_d=0.02 (repeatable)",
    )
    run.add_argument("--out", type=Path, help="run directory (default: runs/NAME)")
    run.add_argument("--no-guidance", action="store_true", help="brakes off: the unguided baseline")
    return parser


def _resolve(args: argparse.Namespace) -> scenarios.Scenario:
    scenario = scenarios.with_overrides(scenarios.get(args.name), args.overrides)
    if args.plant:
        scenario = dataclasses.replace(scenario, plant=args.plant)
    try:
        scenario.path.build()
    except ValueError as error:
        raise ScenarioError(f"path: {error}") from None
    return scenario


def _cmd_list() -> int:
    for name in scenarios.names():
        print(f"{name:28s} {scenarios.get(name).description}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from friwalk_mj.runner import run

    scenario = _resolve(args)
    out = args.out if args.out is not None else Path("runs") / scenario.name
    result = run(scenario, out, guidance=not args.no_guidance)
    m = result.metrics
    done = f"completed in {m['completion_time_s']:.1f} s" if m["completed"] else "not completed"
    print(
        f"{scenario.name} on {scenario.plant}{'' if result.guidance else ' (no guidance)'}: {done}; "
        f"mean |l| {m['mean_abs_lateral_error_m']:.3f} m, max |l| {m['max_abs_lateral_error_m']:.3f} m, "
        f"brake active {100 * m['brake_active_fraction']:.0f} %, "
        f"{m['sim_time_s']:.1f} s simulated at {m['realtime_factor']:.0f}x real time"
    )
    print(f"outputs in {out}/")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``friwalk`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            return _cmd_list()
        return _cmd_run(args)
    except ScenarioError as error:
        print(f"friwalk: error: {error}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
