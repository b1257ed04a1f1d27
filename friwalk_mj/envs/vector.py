"""``BrakeGuidanceVectorEnv``: N brake-guidance episodes stepped together on the batched engine.

The vector entry point of ``friwalk/BrakeGuidance-v0``
(``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``). Its sub-environments
are :class:`~friwalk_mj.envs.env.BrakeGuidanceEnv` objects, so an episode is drawn, observed,
rewarded, ended and summed up by the scalar environment's own code; only the physics moves. A
step is each sub-environment's :meth:`~BrakeGuidanceEnv.begin_step` without the integration
(the tick up to the brakes, as ``LoopRun.act(..., integrate=False)``), one
:meth:`friwalk_mj.batch.physics.BatchPhysics.advance` for all the MuJoCo walkers that go on
(other plants advance on their own, as in ``friwalk_mj.batch.loop.run_loops``), then each
one's :meth:`~BrakeGuidanceEnv.end_step`. The batch is ``mj_step`` per simulation to the bit,
so the vector's observations, rewards, flags and infos are those of
``gymnasium.make_vec(id, n, vectorization_mode="sync")`` with the same seeds, to the bit.

Gymnasium 1.x conventions, as ``SyncVectorEnv``: ``metadata["autoreset_mode"]`` is
``AutoresetMode.NEXT_STEP`` (the step after a sub-environment's episode ended resets it: its
first observation, reward 0, neither flag, the reset's info); infos are dicts of arrays with
``_key`` masks; ``reset(seed=s)`` seeds the sub-environments ``s, s+1, ...``, a list one each;
``options["reset_mask"]`` resets only the masked ones.

A sub-environment's reset resets its plant (``LoopRun``) and reloads its row of the batch
(``BatchPhysics.load``); when a reset gives a sub-environment another plant (its episode's
walker, brake or plant differs) the batch is rebuilt around the new set of MuJoCo plants, the
others' simulations handed over whole (``BatchPhysics.store``, warm start included). A
sub-environment whose physics breaks down (a tipped walker, a non-finite state) terminates
alone with ``info["physics_error"]``, as the scalar environment does. Any other exception out
of :meth:`step` (a sink's or Python's own error) leaves the sub-environments before the one
that raised acted but not integrated, as a sync vector leaves them stepped: reset the vector
before stepping it again.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from friwalk_mj import scenarios
from friwalk_mj.batch.physics import PlantSet
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.envs.env import DEFAULT_TUNNEL, BrakeGuidanceEnv
from friwalk_mj.envs.episodes import EpisodeFamily
from friwalk_mj.envs.observation import SIZE
from friwalk_mj.envs.reward import RewardWeights
from friwalk_mj.plant import PhysicsError
from friwalk_mj.scenarios.scenario import Scenario

Step = tuple[np.ndarray, float, bool, bool, dict[str, Any]]


class BrakeGuidanceVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` brake-guidance environments with one batched physics step (module docstring).

    Args:
        num_envs: the number of sub-environments, >= 1.
        scenario, overrides, episodes, reward, tunnel: as :class:`BrakeGuidanceEnv`, the same
            for every sub-environment (each draws its own episodes from its own ``np_random``).
        nthread: MuJoCo threads that step the batch (0: all CPUs).
        max_episode_steps: cut each episode after this many steps (``truncated``), as
            Gymnasium's ``TimeLimit`` does for ``make_vec(..., max_episode_steps=k)`` in sync
            mode (and for an id registered with it); None: the scenario's duration only.
        render_mode, recording_dir: None only (refused clearly otherwise: render and record
            with a sync vector of ``BrakeGuidanceEnv``).
    """

    # Gymnasium declares metadata an instance attribute with a class-level default.
    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | os.PathLike[str] | Scenario = scenarios.DEFAULT,
        *,
        overrides: Sequence[str] = (),
        episodes: EpisodeFamily | None = EpisodeFamily(),  # noqa: B008 (frozen)
        reward: RewardWeights = RewardWeights(),  # noqa: B008 (frozen)
        tunnel: float = DEFAULT_TUNNEL,
        nthread: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        recording_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise InvalidParameter(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0:
            raise InvalidParameter(
                f"nthread must be an integer >= 0 (0: all CPUs), got {nthread!r}"
            )
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int)
            or max_episode_steps < 1
        ):
            raise InvalidParameter(
                f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}"
            )
        for name, value in (("render_mode", render_mode), ("recording_dir", recording_dir)):
            if value is not None:
                raise InvalidParameter(
                    f"{name} is not offered by the vector entry point, got {value!r}: use "
                    f'make_vec(..., vectorization_mode="sync") to render or record'
                )
        first = BrakeGuidanceEnv(
            scenario, overrides=overrides, episodes=episodes, reward=reward, tunnel=tunnel
        )
        self.envs = [first] + [
            BrakeGuidanceEnv(first.base, episodes=episodes, reward=reward, tunnel=tunnel)
            for _ in range(num_envs - 1)
        ]
        self.num_envs, self.nthread = num_envs, nthread
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, num_envs)
        self.action_space = batch_space(first.action_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=np.bool_)
        self.max_episode_steps = max_episode_steps
        self._elapsed = np.zeros(num_envs, dtype=np.int64)  # steps of each episode so far
        self._observations = np.zeros((num_envs, SIZE), dtype=np.float64)
        self._plants: PlantSet | None = None  # the sub-environments' plants, by index

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the sub-environments (those of ``options["reset_mask"]``, a (num_envs,) bool
        array, or all) with ``seed`` (None, an int s for s, s+1, ..., or one per
        sub-environment) and the other ``options`` (``BrakeGuidanceEnv.reset``'s)."""
        n = self.num_envs
        if seed is None or isinstance(seed, int | np.integer):
            seeds: list[int | None] = (
                [None] * n if seed is None else [int(seed) + i for i in range(n)]
            )
        elif isinstance(seed, list | tuple) and len(seed) == n:
            seeds = list(seed)
        else:
            raise InvalidParameter(f"seed must be None, an int or {n} seeds, got {seed!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,)):
            raise InvalidParameter(
                f"options['reset_mask'] must be a numpy bool array of shape ({n},), got {mask!r}"
            )
        elif not mask.any():
            raise InvalidParameter("options['reset_mask'] must reset at least one environment")
        infos: dict[str, Any] = {}
        reset = [i for i in range(n) if mask[i]]
        for i in reset:
            self._observations[i], info = self.envs[i].reset(seed=seeds[i], options=options)
            infos = self._add_info(infos, info, i)
        self._autoreset[reset] = False
        self._elapsed[reset] = 0
        self._reload(reset)
        return self._observations.copy(), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control period of every sub-environment with its row of ``actions`` (num_envs,
        2) (sub-environments whose episode ended last step reset instead)."""
        n = self.num_envs
        actions = np.asarray(actions)
        if actions.shape != (n, 2):
            raise InvalidParameter(
                f"actions must have shape ({n}, 2) (one pair of brake levels per environment), "
                f"got {actions.shape}"
            )
        # Refused before any sub-environment acts; the rows of the sub-environments that reset
        # this step are not read (as the sync vector does not read them).
        if not np.isfinite(actions[~self._autoreset]).all():
            raise InvalidParameter(f"actions must be finite brake levels, got {actions!r}")
        results: list[Step | None] = [None] * n
        reset, going = [], []
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                obs, info = env.reset()
                results[i] = (obs, 0.0, False, False, info)
                reset.append(i)
            elif env.begin_step(actions[i], integrate=False):
                going.append(i)
        errors = self._advance(going)
        self._reload(reset)
        rewards = np.zeros(n, dtype=np.float64)
        terminated, truncated = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            result = results[i] if results[i] is not None else env.end_step(errors.get(i))
            assert result is not None
            obs, reward, terminated[i], truncated[i], info = result
            self._observations[i], rewards[i] = obs, float(reward)
            infos = self._add_info(infos, info, i)
        self._elapsed[reset] = 0
        stepped = np.ones(n, dtype=np.bool_)
        stepped[reset] = False
        self._elapsed[stepped] += 1
        if self.max_episode_steps is not None:  # TimeLimit's rule, after the step
            truncated |= stepped & (self._elapsed >= self.max_episode_steps)
        self._autoreset = terminated | truncated
        return self._observations.copy(), rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
        self._plants = None

    # the physics --------------------------------------------------------------------------------

    def _advance(self, going: Sequence[int]) -> dict[int, PhysicsError]:
        """One control period of the sub-environments ``going``: the MuJoCo walkers in one
        batched call, the others by their plant's own ``advance``. Their physics errors."""
        assert self._plants is not None  # built by the first reset
        substeps = [self.envs[i].loop.substeps for i in going]  # type: ignore[union-attr]
        physical: dict[int, PhysicsError] = {}
        for i, failure in self._plants.advance(going, substeps).items():
            if not isinstance(failure, PhysicsError):
                raise failure  # what the scalar environment's step would raise
            physical[i] = failure
        return physical

    def _reload(self, reset: Sequence[int]) -> None:
        """After the sub-environments ``reset`` reset their plants: their batch rows reloaded,
        or, if a reset gave one another plant, a new set (the others' simulations carried over
        whole: ``PlantSet.store``)."""
        if not reset:  # plants change only when their sub-environments reset
            return
        plants = [env.plant for env in self.envs]
        kept = self._plants
        if kept is not None and all(p is q for p, q in zip(plants, kept.plants, strict=True)):
            for i in reset:
                kept.load(i)
            return
        if kept is not None:
            for i, plant in enumerate(kept.plants):
                if i not in reset and plants[i] is plant:
                    kept.store(i)
        self._plants = PlantSet(plants, self.nthread)
