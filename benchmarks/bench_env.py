"""The Gymnasium environment's steps per second against the bare closed loop of ``friwalk run``.

All on paper-cooperative (MuJoCo, the scenario's estimator), in one process, each round running
every variant one after the other; figures are medians over rounds after a warm-up round.

- loop: ``assembly.make_loop(scenario).run(keep_series=False)``, the closed loop of ``friwalk
  run`` with its paper controller and no files, in ticks per second (the run's build excluded);
- env + paper law: ``BrakeGuidanceEnv`` stepped by ``reference_policy`` (the same work as the
  loop: the same controller, on the observation vector), in steps per second; the ratio
  loop / env is the overhead of the Gymnasium layer. Judged: <= 1.3x;
- env, fixed action: the environment alone (brakes released), steps per second (report);
- vectors: ``SyncVectorEnv`` and ``AsyncVectorEnv`` of 2 and 8 environments, fixed actions, in
  environment steps per second summed over the vector, the median of the rounds' stretches
  (report: on a machine of N cores an async vector of more than N environments cannot go faster
  than N; on a machine shared with other work these figures move with its load);
- the vector entry point (``make_vec(..., vectorization_mode="vector_entry_point")``, one batched
  MuJoCo step per vector step, ``friwalk_mj.envs.vector``) against the sync vector of the same
  8 and 32 environments, the same seeds and actions, side by side in each round (report: the
  batched engine moves only the physics, the per-walker Python of the tick stays scalar).

``python -m friwalk_mj.benchmarks.bench_env [--quick]``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from friwalk_mj.benchmarks import Result, bench_main, judged, median, report

SCENARIO = "paper-cooperative"
ROUNDS, QUICK_ROUNDS = 3, 2
TARGET_OVERHEAD = 1.3
VECTOR_SIZES = (2, 8)
ENTRY_SIZES = (8, 32)
VECTOR_STEPS, QUICK_VECTOR_STEPS = 1000, 300


def _scenario(quick: bool) -> Any:
    from friwalk_mj import scenarios

    scenario = scenarios.get(SCENARIO)
    return dataclasses.replace(scenario, duration=8.0) if quick else scenario


def loop_rate(scenario: Any) -> float:
    """Ticks per second of the bare closed loop (its build excluded)."""
    from friwalk_mj.assembly import make_loop

    loop = make_loop(scenario)
    start = time.perf_counter()
    result = loop.run(keep_series=False)
    return round(result.metrics["sim_time_s"] / scenario.control_period) / (
        time.perf_counter() - start
    )


def env_rate(env: Any, reference: bool) -> float:
    """Steps per second of one fixed episode of ``env`` (its reset excluded), driven by the
    paper's law or with the brakes released."""
    from friwalk_mj.envs import reference_policy

    obs, _ = env.reset(options={"fixed": True})
    policy = reference_policy(env) if reference else None
    released = np.zeros(2, dtype=np.float32)
    steps = 0
    start = time.perf_counter()
    while True:
        obs, _, terminated, truncated, _ = env.step(policy(obs) if policy else released)
        steps += 1
        if terminated or truncated:
            return steps / (time.perf_counter() - start)


def vector_rate(kind: str, n: int, scenario: Any, steps: int, rounds: int) -> float:
    """Environment steps per second of a vector of ``n`` (``sync`` or ``async``), fixed actions,
    episodes restarting as they end: the median of ``rounds`` stretches of ``steps`` steps
    (set-up excluded)."""
    import gymnasium

    import friwalk_mj.envs as envs

    def make() -> Any:
        return gymnasium.make(envs.ENV_ID, scenario=scenario)

    vector_class = (
        gymnasium.vector.SyncVectorEnv if kind == "sync" else gymnasium.vector.AsyncVectorEnv
    )
    vec = vector_class([make] * n)
    try:
        vec.reset(seed=list(range(n)))
        actions = np.zeros((n, 2), dtype=np.float32)
        rates = []
        for _ in range(rounds):
            start = time.perf_counter()
            for _ in range(steps):
                vec.step(actions)
            rates.append(n * steps / (time.perf_counter() - start))
        return median(rates)
    finally:
        vec.close()


def entry_rates(n: int, scenario: Any, steps: int, rounds: int) -> tuple[float, float, float]:
    """Environment steps per second of the sync vector and of the vector entry point of ``n``
    environments (fixed actions, the same seeds, episodes restarting as they end), one stretch of
    ``steps`` steps of each per round: their medians and the median of the rounds' ratios."""
    import gymnasium

    import friwalk_mj.envs as envs

    vecs = {
        mode: gymnasium.make_vec(envs.ENV_ID, n, vectorization_mode=mode, scenario=scenario)
        for mode in ("sync", "vector_entry_point")
    }
    try:
        actions = np.zeros((n, 2), dtype=np.float32)
        rates: dict[str, list[float]] = {mode: [] for mode in vecs}
        for vec in vecs.values():
            vec.reset(seed=0)  # 0, 1, ..., n - 1
        for _ in range(rounds):
            for mode, vec in vecs.items():
                start = time.perf_counter()
                for _ in range(steps):
                    vec.step(actions)
                rates[mode].append(n * steps / (time.perf_counter() - start))
        sync, entry = rates["sync"], rates["vector_entry_point"]
        ratio = median([b / a for a, b in zip(sync, entry, strict=True)])
        return median(sync), median(entry), ratio
    finally:
        for vec in vecs.values():
            vec.close()


def run(quick: bool = False) -> list[Result]:
    from friwalk_mj.envs import BrakeGuidanceEnv

    scenario = _scenario(quick)
    env = BrakeGuidanceEnv(scenario, episodes=None)
    rounds = QUICK_ROUNDS if quick else ROUNDS
    loops, laws, released = [], [], []
    for i in range(rounds + 1):
        loop, law, free = loop_rate(scenario), env_rate(env, True), env_rate(env, False)
        if i:  # the first round warms up
            loops.append(loop)
            laws.append(law)
            released.append(free)
    loop, law = median(loops), median(laws)
    overhead = median([a / b for a, b in zip(loops, laws, strict=True)])
    print(f"loop {loop:.0f} ticks/s, env + paper law {law:.0f} steps/s: {overhead:.2f}x")
    results = [
        report("env.loop", loop, "ticks/s", "bare closed loop of friwalk run (paper law)"),
        report("env.single", law, "steps/s", "one environment stepped by the paper's law"),
        judged("env.overhead", overhead, "x", "<=", TARGET_OVERHEAD, "loop / env, same work"),
        report("env.single_released", median(released), "steps/s", "fixed action, no law"),
    ]
    steps = QUICK_VECTOR_STEPS if quick else VECTOR_STEPS
    for kind in ("sync", "async"):
        for n in VECTOR_SIZES:
            rate = vector_rate(kind, n, scenario, steps, rounds)
            print(f"{kind} vector of {n}: {rate:.0f} env steps/s")
            results.append(report(f"env.{kind}{n}", rate, "steps/s", f"{kind} vector of {n}"))
    for n in ENTRY_SIZES:
        sync, entry, ratio = entry_rates(n, scenario, steps, rounds)
        print(
            f"vector entry point of {n}: {entry:.0f} env steps/s against sync {sync:.0f}: "
            f"{ratio:.2f}x"
        )
        results += [
            report(f"env.entry{n}", entry, "steps/s", f"vector entry point of {n} (batched)"),
            report(f"env.entry{n}_sync", sync, "steps/s", f"sync vector of {n}, same run"),
            report(f"env.entry{n}_ratio", ratio, "x", "entry point / sync, per round"),
        ]
    return results


if __name__ == "__main__":
    import sys

    sys.exit(bench_main(run))
