"""The paper's experiments and the studies beyond them, as runs (``friwalk reproduce``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from friwalk_mj import scenarios
from friwalk_mj.assembly import simulate
from friwalk_mj.loop import RunResult
from friwalk_mj.scenarios import Scenario


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``reproduce`` runs.

    Attributes:
        tunnel: a held walker stays within this lateral distance of the path [m].
        holding_speeds: person's desired walking speeds for the holding limit [m/s].
        push_high: upper end of the bisection on the push A [N m].
        bisection_steps: halvings of the push interval (resolution push_high / 2^steps).
        speed_gains: person's speed gains k5 for the time-ratio study [1/s].
        friction_capacity: capacity per wheel of the friction brake compared [N m].
        pushes: uncooperative pushes A for the walk-time study [N m].
        long_duration: time allowed to the walk-time runs [s].
        holding_duration: how long a push must be held in the holding-limit runs [s].
        horizon: if set, every run is cut to this many seconds (a quick check, not results).
    """

    tunnel: float = 2.0
    holding_speeds: tuple[float, ...] = (0.3, 0.45, 0.6, 0.75)
    push_high: float = 1.2
    bisection_steps: int = 6
    speed_gains: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)
    friction_capacity: float = 1.0
    pushes: tuple[float, ...] = (0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.1)
    long_duration: float = 900.0
    holding_duration: float = 300.0
    horizon: float | None = None

    @classmethod
    def quick(cls) -> ReproduceConfig:
        """A few-second version for tests: every figure and table, none of the numbers."""
        return cls(
            holding_speeds=(0.6,),
            bisection_steps=1,
            speed_gains=(1.0,),
            pushes=(0.3,),
            horizon=6.0,
        )


def _cut(scenario: Scenario, config: ReproduceConfig) -> Scenario:
    if config.horizon is None:
        return scenario
    return dataclasses.replace(scenario, duration=min(scenario.duration, config.horizon))


def _with_brake(scenario: Scenario, brake: str, config: ReproduceConfig) -> Scenario:
    spec = dataclasses.replace(scenario.brake, kind=brake, torque_max=config.friction_capacity)
    return dataclasses.replace(scenario, brake=spec)


def _with_push(scenario: Scenario, push: float) -> Scenario:
    return dataclasses.replace(
        scenario, person=dataclasses.replace(scenario.person, push_amplitude=push)
    )


def held(result: RunResult, tunnel: float) -> bool:
    """Held: the walker stayed within the tunnel for the whole run (completed or not: a walker
    held but slowed to a crawl is the paper's "over 500 s")."""
    return result.metrics["max_abs_lateral_error_m"] <= tunnel


def walk(result: RunResult, tunnel: float) -> dict[str, Any]:
    m = result.metrics
    return {
        "completion_time_s": m["completion_time_s"],
        "held": held(result, tunnel),
        "sim_time_s": m["sim_time_s"],
        "max_abs_lateral_error_m": m["max_abs_lateral_error_m"],
    }


def holding_limit(
    base: Scenario, speed: float, config: ReproduceConfig, run: Callable[[Scenario], RunResult]
) -> dict[str, Any]:
    """Largest push A held at the person's desired ``speed``, by bisection on
    [0, ``push_high``] (held is taken to be monotone in A). Held means within the tunnel for the
    whole run of ``min(duration, holding_duration)`` seconds (``held_for_s``): a push held that
    long may still be lost later. ``first_push_lost_Nm`` is None when every push tried was held:
    the limit is then at least ``largest_push_held_Nm``, beyond the search's upper end."""
    person = base.person
    base = dataclasses.replace(base, duration=min(base.duration, config.holding_duration))
    lo, hi = 0.0, config.push_high
    tried = []
    lost: list[float] = []  # the pushes tried that were lost [N m]
    for _ in range(config.bisection_steps):
        mid = 0.5 * (lo + hi)
        scenario = dataclasses.replace(
            base,
            person=dataclasses.replace(
                person, push_amplitude=mid, gains=dataclasses.replace(person.gains, v_d=speed)
            ),
        )
        result = run(scenario)
        is_held = held(result, config.tunnel)
        tried.append(
            {
                "push_Nm": mid,
                "held": is_held,
                "completion_time_s": result.metrics["completion_time_s"],
                "max_abs_lateral_error_m": result.metrics["max_abs_lateral_error_m"],
                "mean_speed_m_s": float(np.mean(result.series["v"])),
            }
        )
        if not is_held:
            lost.append(mid)
        lo, hi = (mid, hi) if is_held else (lo, mid)
    return {
        "speed_m_s": speed,
        "largest_push_held_Nm": lo,
        "first_push_lost_Nm": min(lost) if lost else None,
        "search_upper_end_Nm": config.push_high,
        "held_for_s": base.duration,
        "tried": tried,
    }


class Experiments(NamedTuple):
    """The results (JSON-ready) and the runs the figures are drawn from."""

    results: dict[str, Any]
    base: dict[str, Scenario]
    guided: dict[str, RunResult]
    unguided: dict[str, RunResult]


def run_experiments(
    config: ReproduceConfig, base_overrides: Sequence[str] = (), progress: bool = True
) -> Experiments:
    """Every run of ``friwalk reproduce`` (see ``friwalk_mj.reproduce``)."""
    from tqdm import tqdm

    names = ("paper-cooperative", "paper-cooperative-tight", "paper-uncooperative")
    base = {
        n: _cut(scenarios.with_overrides(scenarios.get(n), base_overrides), config) for n in names
    }
    n_holding = len(config.holding_speeds) * config.bisection_steps
    total = 4 * 3 + 2 * n_holding + 2 * len(config.speed_gains) + 2 * len(config.pushes)
    bar = tqdm(total=total, desc="reproduce", unit="run", disable=not progress)

    def run(scenario: Scenario) -> RunResult:
        bar.set_postfix_str(f"{scenario.name} on {scenario.plant}")
        result = simulate(scenario)
        bar.update()
        return result

    guided = {n: run(base[n]) for n in names}
    unguided = {n: run(dataclasses.replace(base[n], controller="none")) for n in names}
    ideal = {n: run(dataclasses.replace(base[n], plant="unicycle")) for n in names}
    friction = {n: run(_with_brake(base[n], "friction", config)) for n in names}
    limits = [
        holding_limit(base["paper-uncooperative"], v, config, run) for v in config.holding_speeds
    ]
    friction_base = _with_brake(base["paper-uncooperative"], "friction", config)
    friction_limits = [
        holding_limit(
            friction_base, v, dataclasses.replace(config, push_high=2.0 * config.push_high), run
        )
        for v in config.holding_speeds
    ]
    long_base = _cut(
        dataclasses.replace(base["paper-uncooperative"], duration=config.long_duration), config
    )
    walk_times = {
        brake: [
            walk(run(_with_push(_with_brake(long_base, brake, config), push)), config.tunnel)
            for push in config.pushes
        ]
        for brake in ("viscous", "friction")
    }
    ratios = []
    for k5 in config.speed_gains:
        times = {}
        for n in ("paper-cooperative", "paper-cooperative-tight"):
            s = base[n]
            person = dataclasses.replace(s.person, gains=dataclasses.replace(s.person.gains, k5=k5))
            times[n] = run(dataclasses.replace(s, person=person)).metrics["completion_time_s"]
        t_loose, t_tight = times["paper-cooperative"], times["paper-cooperative-tight"]
        ratios.append(
            {
                "k5": k5,
                "time_T_d_0.5_s": t_loose,
                "time_T_d_0.02_s": t_tight,
                "ratio": t_tight / t_loose if t_loose and t_tight else None,
            }
        )
    bar.close()

    results = {
        "config": dataclasses.asdict(config),
        "guided": {n: guided[n].metrics for n in names},
        "unguided": {n: unguided[n].metrics for n in names},
        "ideal_guided": {n: ideal[n].metrics for n in names},
        "holding_limit": limits,
        "time_ratio": ratios,
        "friction_guided": {n: friction[n].metrics for n in names},
        "friction_capacity_Nm": config.friction_capacity,
        "friction_holding_limit": friction_limits,
        "walk_time_vs_push": {"pushes_Nm": list(config.pushes), **walk_times},
    }
    return Experiments(results, base, guided, unguided)
