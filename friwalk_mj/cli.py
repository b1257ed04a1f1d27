"""The ``friwalk`` command line: ``friwalk list``, ``friwalk run NAME ...``.

User mistakes (unknown scenario, key or value) print one readable line and exit with status 2;
they never print a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from friwalk_mj import scenarios
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.options import (
    add_scenario_argument,
    add_scenarios_dir_option,
    add_set_option,
    scenario_dirs,
)
from friwalk_mj.scenarios.scenario import PLANTS

EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
# A run whose rear wheels slid in this share of its ticks or more says so (a wheel that skids
# for a moment when a brake bites is routine; a tenth of the walk is a different walk).
SLIDING_NOTE = 0.1


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="friwalk", description="Passive walker guided by its rear brakes, in MuJoCo."
    )
    add_scenarios_dir_option(parser, top=True)
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="list the registered scenarios")
    add_scenarios_dir_option(listing)
    show = commands.add_parser(
        "show",
        help="print a scenario with every key and value (a file to start from)",
        description="Print the resolved scenario (after --set) with every key, its value and "
        "its documentation: save it as FILE.toml, edit it and `friwalk run FILE.toml`.",
    )
    _scenario_arguments(show)
    show.add_argument("--format", choices=("toml", "json"), default="toml", help="output format")
    show.add_argument(
        "--sampled-person",
        action="store_true",
        help="with person.population: the person the scenario's seed draws, written out as "
        "the scenario's person (the same run, with the person for all to see)",
    )
    run = commands.add_parser("run", help="run one scenario")
    _scenario_arguments(run)
    run.add_argument("--plant", choices=PLANTS, help="override the scenario's plant")
    run.add_argument(
        "--out", type=Path, help="run folder (default: runs/NAME, or runs/NAME-2, ... if used)"
    )
    run.add_argument(
        "--overwrite", action="store_true", help="replace the run that --out holds already"
    )
    run.add_argument("--no-guidance", action="store_true", help="brakes off: --set controller=none")
    run.add_argument("--spawn", action="store_true", help="open the Rerun viewer live")
    run.add_argument("--no-record", action="store_true", help="write no recording.rrd")
    run.add_argument(
        "--quiet", action="store_true", help="no progress bar (none either when not a terminal)"
    )
    compare = commands.add_parser(
        "compare",
        help="two runs of one scenario side by side (MuJoCo against the unicycle by default), "
        "or a fidelity map over a grid",
        description="Run SCENARIO on MuJoCo and on the ideal unicycle (or, with --against, as "
        "given and with the changes of --against) and write both run folders, comparison.md, "
        "comparison.png and comparison.rrd (both walkers in one recording) into --out. With "
        "--grid: the fidelity map, both plants at every grid point (docs/fidelity.md).",
    )
    _scenario_arguments(compare)
    compare.add_argument("--out", type=Path, help="output directory (default: runs/NAME-compare)")
    compare.add_argument(
        "--no-guidance", action="store_true", help="brakes off on both runs: controller none"
    )
    compare.add_argument(
        "--against",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="the second run is the first with these changes (repeatable, as --set), e.g. "
        "--against controller=none; default: plant=unicycle against plant=mujoco",
    )
    compare.add_argument(
        "--overwrite", action="store_true", help="replace the runs --out holds already"
    )
    compare.add_argument("--no-record", action="store_true", help="write no recordings")
    from friwalk_mj.fidelity import add_fidelity_options

    add_fidelity_options(compare)
    reproduce = commands.add_parser(
        "reproduce", help="the paper's experiments: figures and results table (minutes)"
    )
    reproduce.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    reproduce.add_argument(
        "--quick",
        action="store_true",
        help="seconds-long horizons: checks the outputs, not the claims",
    )
    add_set_option(reproduce, "override a field of every scenario (e.g. --set estimator=oracle)")
    add_scenarios_dir_option(reproduce)
    from friwalk_mj.benchmarks.run_all import add_bench_parser
    from friwalk_mj.sweep.cli import add_sweep_parser

    add_sweep_parser(commands)
    _league_parser(commands)
    add_bench_parser(commands)
    return parser


def _league_parser(commands: argparse._SubParsersAction) -> None:
    from friwalk_mj.league import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS
    from friwalk_mj.sweep.cli import add_batch_option, add_overwrite_option

    league = commands.add_parser(
        "league",
        help="controllers side by side on the same scenarios and seeds (parallel, resumable)",
        description=(
            "Run every controller on every scenario with every seed (the same seeds for all) "
            "and write league.csv, league.md and league.png into --out; running the same "
            "command again skips the runs already done."
        ),
    )
    league.add_argument(
        "--controllers",
        default=",".join(DEFAULT_CONTROLLERS),
        metavar="A,B,...",
        help="paper, bangbang, none, module:factory or file.py:factory (default %(default)s)",
    )
    league.add_argument(
        "--scenarios",
        default=",".join(DEFAULT_SCENARIOS),
        metavar="A,B,...",
        help="scenario names (default: %(default)s)",
    )
    league.add_argument("--seeds", type=int, default=5, help="runs per scenario and controller")
    add_set_option(league, "override a field of every run (repeatable)")
    league.add_argument("--workers", type=int, help="local worker processes (default: the CPUs)")
    add_batch_option(league)
    league.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, tcp://HOST:PORT")
    league.add_argument("--out", type=Path, default=Path("runs/league"), help="league folder")
    add_overwrite_option(league, "league")
    league.add_argument("--record", action="store_true", help="keep each run's recording.rrd")
    league.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_scenarios_dir_option(league)


def _cmd_league(args: argparse.Namespace) -> int:
    from friwalk_mj.league import LeagueSpec, run_league, split_names

    spec = LeagueSpec(
        controllers=split_names(args.controllers, "--controllers"),
        scenarios=split_names(args.scenarios, "--scenarios"),
        seeds=args.seeds,
        overrides=tuple(args.overrides),
        record=args.record,
    )
    try:
        result = run_league(
            spec, args.out, workers=args.workers, scheduler=args.scheduler,
            progress=not args.no_progress, overwrite=args.overwrite, batch=args.batch,
        )  # fmt: skip
    except KeyboardInterrupt:
        print(f"friwalk: league interrupted; run the same command again to resume ({args.out}/)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    from friwalk_mj.cohort import write_cohort

    cohort = write_cohort(
        result.out_dir, result.runs, result.rows, spec.controllers, spec.scenarios
    )
    print(
        f"league: {len(result.runs)} runs ({result.skipped} already done, {result.ran} run in "
        f"{result.wall_time_s:.1f} s), {result.failed} failed; league.md, league.csv and "
        f"league.png{', cohort.md and cohort.png' if cohort else ''} in {result.out_dir}/"
    )
    return EXIT_FAILED if result.failed else 0


def _scenario_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    add_set_option(parser)
    add_scenarios_dir_option(parser)


def _changes(args: argparse.Namespace) -> list[str]:
    """The ``KEY=VALUE`` changes the command line makes to the scenario, in order."""
    changes = list(args.overrides)
    if getattr(args, "plant", None):
        changes.append(f"plant={args.plant}")
    if getattr(args, "no_guidance", False):
        changes.append("controller=none")
    return changes


def _resolve(args: argparse.Namespace) -> scenarios.Scenario:
    from friwalk_mj.assembly import check_scenario

    scenario = scenarios.with_overrides(scenarios.load(args.name), _changes(args))
    check_scenario(scenario)
    return scenario


def _origin(args: argparse.Namespace, scenario: scenarios.Scenario) -> dict[str, Any]:
    """Where a run's scenario came from (for scenario.json and the printed name): what was
    given, the command line's changes, and whether the result is the registered scenario of
    its name."""
    given = str(args.name)
    # A file registered under its file name may name its scenario otherwise.
    name = given if given in scenarios.names() else scenario.name
    registered = name in scenarios.names()
    return {
        "given": given,
        "changes": _changes(args),
        "registered_name": registered,
        "is_registered_scenario": registered and scenario == scenarios.get(name),
    }


def _label(scenario: scenarios.Scenario, origin: dict[str, Any]) -> str:
    """The scenario's name, with where it came from when that is not just its name, and whether
    it is the registered scenario of that name."""
    changes: list[str] = origin["changes"]
    notes = []
    if origin["given"] != scenario.name:
        notes.append(f"from {origin['given']}")
    if changes:
        notes.append("changed: " + ", ".join(changes))
    if not notes:
        return scenario.name
    if origin["is_registered_scenario"]:
        verdict = "the registered scenario"
    elif origin["registered_name"]:
        verdict = "not the registered scenario"
    else:
        verdict = "not a registered scenario"
    return f"{scenario.name} ({', '.join(notes)}; {verdict})"


def _cmd_list() -> int:
    """Every registered scenario; a file that does not load is named with its error on stderr
    (and the exit status is 2), the others are still listed."""
    broken = 0
    for entry in scenarios.entries():
        if entry.error is not None:
            print(f"friwalk: error: {entry.error}", file=sys.stderr)
            broken += 1
            continue
        suffix = f"  [{entry.source}]" if entry.source else ""
        print(f"{entry.name:28s} {entry.description}{suffix}")
    return EXIT_USAGE if broken else 0


def _cmd_show(args: argparse.Namespace) -> int:
    scenario = _resolve(args)
    header = ""
    if args.sampled_person:
        from friwalk_mj.assembly import sampled_person

        drawn = sampled_person(scenario)
        if drawn is None:
            raise scenarios.ScenarioError(
                "--sampled-person: this scenario's person is not drawn from a population "
                "(person.population = none); set person.population=older-adults or "
                "rollator-users"
            )
        who = "a woman" if drawn.woman else "a man"
        header = (
            f"# Seed {scenario.seed} draws {who} of {drawn.age:.0f} years from the population "
            f"{drawn.population}: [person] below is that person, population none.\n"
        )
        scenario = dataclasses.replace(scenario, person=drawn.params)
    if args.format == "json":
        import json

        from friwalk_mj.files import jsonable

        print(json.dumps(jsonable(scenarios.to_dict(scenario)), indent=2))
    else:
        print(header + scenarios.to_toml(scenario), end="")
    return 0


def _cmd_run(args: argparse.Namespace, stop: _StopRequest) -> int:
    from friwalk_mj.run_folder import free_folder
    from friwalk_mj.runner import run

    scenario = _resolve(args)
    origin = _origin(args, scenario)
    out = args.out if args.out is not None else free_folder(Path("runs"), scenario.name)
    stop.polled = True
    result = run(
        scenario,
        out,
        origin=origin,
        overwrite=args.overwrite,
        progress=not args.quiet and sys.stderr.isatty(),
        record=not args.no_record,
        spawn=args.spawn,
        keep_series=False,
        should_stop=stop.requested,
    )
    m = result.metrics
    done = f"completed in {m['completion_time_s']:.1f} s" if m["completed"] else "not completed"
    print(
        f"{_label(scenario, origin)} on {scenario.plant} with controller "
        f"{scenario.controller}: {done}; "
        f"mean |l| {m['mean_abs_lateral_error_m']:.3f} m, max |l| {m['max_abs_lateral_error_m']:.3f} m, "
        f"brake active {100 * m['brake_active_fraction']:.0f} %, "
        f"{m['sim_time_s']:.1f} s simulated at {m['realtime_factor']:.0f}x real time"
    )
    sliding = m["rear_wheel_sliding_fraction"]
    if sliding >= SLIDING_NOTE:
        print(
            f"note: a rear wheel slid over the floor in {100 * sliding:.0f} % of the ticks: the "
            "walk left the rolling-without-slip the ideal plant and the estimators assume "
            "(docs/fidelity.md, 5c)"
        )
    print(f"outputs in {out}/")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    if args.grid:
        from friwalk_mj.fidelity import cmd_fidelity

        return cmd_fidelity(args)
    from friwalk_mj.compare import compare
    from friwalk_mj.run_folder import free_folder

    scenario = _resolve(args)
    out = (
        args.out if args.out is not None else free_folder(Path("runs"), f"{scenario.name}-compare")
    )
    comparison = compare(
        scenario, out, args.against, overwrite=args.overwrite, record=not args.no_record
    )
    summary = comparison.summary
    la, lb = comparison.labels
    times = summary["completion_time_s"]
    print(
        f"{_label(scenario, _origin(args, scenario))}, {la} against {lb}: position difference "
        f"max {summary['position_difference_max_m']:.3f} m, "
        f"RMS {summary['position_difference_rms_m']:.3f} m; completion {la} "
        f"{_seconds(times[la])}, {lb} {_seconds(times[lb])}"
    )
    recording = "" if args.no_record else ", recording comparison.rrd"
    print(f"report in {out}/comparison.md, figure comparison.png{recording}; runs {la}/, {lb}/")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from friwalk_mj.reproduce import ReproduceConfig, reproduce

    for name in scenarios.names():  # validate the overrides before minutes of runs
        scenarios.with_overrides(scenarios.get(name), args.overrides)
    config = ReproduceConfig.quick() if args.quick else ReproduceConfig()
    reproduce(args.out, config, base_overrides=args.overrides)
    print(f"figures, results.md and results.json in {args.out}/")
    return 0


def _seconds(value: float | None) -> str:
    return "not completed" if value is None else f"{value:.2f} s"


class _StopRequest:
    """SIGTERM and Ctrl-C: a run stops at its next tick boundary (so that no recording block is
    half written); a second signal, or one during work that does not poll, stops at once."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.polled = False

    def __call__(self, signum: int, frame: object) -> None:
        if self.signum is not None or not self.polled:
            raise KeyboardInterrupt(f"signal {signum}")
        self.signum = signum

    def requested(self) -> bool:
        return self.signum is not None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``friwalk`` console script."""
    from friwalk_mj.loop import RunAborted

    args = _parser().parse_args(argv)
    # SIGTERM ends a run like Ctrl-C: partial metrics and a readable recording are kept.
    stop = _StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", scenarios.VersionMismatch)
            for folder in scenario_dirs(args):
                scenarios.add_folder(folder)
            status = _dispatch(args, stop)
        for warning in caught:
            if issubclass(warning.category, scenarios.VersionMismatch):
                print(f"friwalk: warning: {warning.message}", file=sys.stderr)
            else:
                warnings.showwarning(
                    warning.message, warning.category, warning.filename, warning.lineno
                )
        return status
    except InvalidParameter as error:
        print(f"friwalk: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `friwalk show NAME | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except RunAborted as aborted:
        print(f"friwalk: {aborted}; partial outputs kept", file=sys.stderr)
        return EXIT_INTERRUPTED if aborted.status == "interrupted" else EXIT_FAILED
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _dispatch(args: argparse.Namespace, stop: _StopRequest) -> int:
    if args.command == "list":
        return _cmd_list()
    if args.command == "show":
        return _cmd_show(args)
    if args.command == "compare":
        return _cmd_compare(args)
    if args.command == "reproduce":
        return _cmd_reproduce(args)
    if args.command == "league":
        return _cmd_league(args)
    if args.command == "sweep":
        from friwalk_mj.sweep.cli import cmd_sweep

        return cmd_sweep(args)
    if args.command == "bench":
        from friwalk_mj.benchmarks.run_all import cmd_bench

        return cmd_bench(args)
    return _cmd_run(args, stop)


if __name__ == "__main__":
    sys.exit(main())
