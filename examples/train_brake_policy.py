"""Train a linear brake policy through the Gymnasium environment by random search, numpy only.

    python examples/train_brake_policy.py --out policy.npz            # a few minutes on 2 cores
    friwalk league --controllers paper,bangbang,friwalk_mj.envs.policy:controller \\
        --set controller_params.weights=policy.npz --seeds 3

The policy is ``friwalk_mj.envs.policy.LinearPolicy`` (12 weights: one brake's level linear in
mirrored features of the observation, the other brake's the mirror image). The search is basic
random search as in Mania, Guy and Recht, "Simple random search of static linear policies is
competitive for reinforcement learning", NeurIPS 2018 (their ARS V1-t): each iteration tries
``--directions`` random directions delta in weight space at +-nu delta, keeps the best
``--top`` by max(R+, R-), and steps alpha / (top sigma_R) sum (R+ - R-) delta. Every candidate
meets the same episodes in one iteration (common random numbers: ``reset(seed=...)``), so
the differences are the weights'. Episodes come from the environment's episode family
(random paths, start poses, person speeds) with cooperative and uncooperative people, on the
ideal plant (the paper's unicycle model of the same walker, faster than MuJoCo) and cut to
``--duration`` seconds; candidates are evaluated in ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from friwalk_mj.envs import BrakeGuidanceEnv, EpisodeFamily, reference_policy
from friwalk_mj.envs.policy import SIZE, LinearPolicy

_ENV: BrakeGuidanceEnv | None = None


def _make_env(scenario: str, duration: float, plant: str) -> BrakeGuidanceEnv:
    return BrakeGuidanceEnv(
        scenario,
        overrides=[f"plant={plant}", f"duration={duration}"],
        episodes=EpisodeFamily(kinds=("cooperative", "uncooperative")),
    )


def _init(scenario: str, duration: float, plant: str) -> None:
    global _ENV
    _ENV = _make_env(scenario, duration, plant)


def episode_return(weights: np.ndarray | None, seed: int) -> float:
    """The return of one episode (the environment's episode ``seed``) under ``weights``, or
    under the paper's law for None."""
    assert _ENV is not None
    obs, _ = _ENV.reset(seed=seed)
    policy = LinearPolicy(weights) if weights is not None else reference_policy(_ENV)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, _ = _ENV.step(policy(obs))
        total += float(reward)
        if terminated or truncated:
            return total


def evaluate(
    pool: ProcessPoolExecutor, candidates: list[np.ndarray | None], seeds: list[int]
) -> np.ndarray:
    """Mean return of each candidate over the same episodes."""
    jobs = [(w, s) for w in candidates for s in seeds]
    returns = list(pool.map(episode_return, *zip(*jobs, strict=True)))
    return np.array(returns).reshape(len(candidates), len(seeds)).mean(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="policy.npz", help="the weights file to write")
    parser.add_argument("--scenario", default="paper-cooperative", help="the base scenario")
    parser.add_argument("--plant", default="unicycle", choices=("unicycle", "mujoco"))
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--directions", type=int, default=6)
    parser.add_argument("--top", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=2, help="episodes per candidate")
    parser.add_argument("--duration", type=float, default=40.0, help="episode cut-off [s]")
    parser.add_argument("--step-size", type=float, default=0.3, help="alpha")
    parser.add_argument("--noise", type=float, default=0.3, help="nu")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--eval-episodes", type=int, default=8, help="held-out episodes of the final comparison"
    )
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    weights = np.zeros(SIZE)  # brakes released: the unguided walker
    start = time.perf_counter()
    with ProcessPoolExecutor(
        args.workers, initializer=_init, initargs=(args.scenario, args.duration, args.plant)
    ) as pool:
        for iteration in range(args.iterations):
            seeds = [int(s) for s in rng.integers(0, 2**31, size=args.episodes)]
            deltas = rng.standard_normal((args.directions, SIZE))
            candidates: list[np.ndarray | None] = [weights + args.noise * d for d in deltas]
            candidates += [weights - args.noise * d for d in deltas]
            candidates.append(weights)
            returns = evaluate(pool, candidates, seeds)
            plus, minus = returns[: args.directions], returns[args.directions : -1]
            best = np.argsort(-np.maximum(plus, minus))[: args.top]
            sigma = float(np.std(np.concatenate([plus[best], minus[best]]))) or 1.0
            step = (plus[best] - minus[best]) @ deltas[best]
            weights = weights + args.step_size / (args.top * sigma) * step
            print(
                f"iteration {iteration + 1:3d}: return of the current weights {returns[-1]:9.2f}, "
                f"best candidate {returns[:-1].max():9.2f}  ({time.perf_counter() - start:5.0f} s)",
                flush=True,
            )
        # The same held-out episodes (seeds no iteration drew) for the released brakes, the
        # trained weights and the paper's law: the one comparison the noisy returns above are not.
        held_out = [int(s) + 2**31 for s in rng.integers(0, 2**31, size=args.eval_episodes)]
        if held_out:
            released, trained, paper = evaluate(pool, [np.zeros(SIZE), weights, None], held_out)
            print(
                f"mean return over {len(held_out)} held-out episodes: brakes released "
                f"{released:.2f}, trained {trained:.2f}, paper's law {paper:.2f}"
            )
    LinearPolicy(weights).save(args.out)
    print(f"weights {np.round(weights, 3).tolist()} written to {args.out}")


if __name__ == "__main__":
    main()
