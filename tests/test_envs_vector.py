"""The vector entry point: the episodes of ``make_vec(..., "sync")`` to the bit, on one batch."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
import pytest

import friwalk_mj.envs as envs
from friwalk_mj import scenarios
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.envs import BrakeGuidanceVectorEnv
from friwalk_mj.mujoco_plant import MujocoPlant

# Wall-clock metrics: the only entries of an episode's info that differ between two runs.
WALL = {"wall_time_s", "realtime_factor"}
MUJOCO = "paper-cooperative"
SPIKE = ["faults.push.kind=spike", "faults.push.start=0.5", "faults.push.force=400"]


def _pair(n: int, **kwargs: Any) -> tuple[gymnasium.vector.VectorEnv, gymnasium.vector.VectorEnv]:
    """The vector entry point and the sync vector of the same ``n`` environments."""
    return tuple(  # type: ignore[return-value]
        gymnasium.make_vec(envs.ENV_ID, num_envs=n, vectorization_mode=mode, **kwargs)
        for mode in ("vector_entry_point", "sync")
    )


def _same_infos(a: dict[str, Any], b: dict[str, Any], where: str) -> None:
    assert set(a) == set(b), where
    for key, value in a.items():
        if key in WALL or key.lstrip("_") in WALL:
            continue
        other = b[key]
        if isinstance(value, dict):
            _same_infos(value, other, f"{where}.{key}")
        else:
            assert value.dtype == other.dtype, f"{where}.{key}"
            nan = value.dtype.kind == "f"
            assert np.array_equal(value, other, equal_nan=nan), f"{where}.{key}: {value} {other}"


def _same_step(a: tuple, b: tuple, where: str) -> None:
    for name, x, y in zip(("obs", "reward", "terminated", "truncated"), a, b, strict=False):
        assert x.dtype == y.dtype and np.array_equal(x, y), f"{where} {name}: {x} != {y}"
    _same_infos(a[4], b[4], where)


def _lockstep(
    vec: gymnasium.vector.VectorEnv, sync: gymnasium.vector.VectorEnv, steps: int, seed: int
) -> np.ndarray:
    """Step both with the same random brake levels; assert every step equal; the number of
    episode ends per sub-environment (those with metrics)."""
    rng = np.random.default_rng(seed)
    ends = np.zeros(vec.num_envs, dtype=int)
    for k in range(steps):
        actions = rng.uniform(-0.2, 1.2, (vec.num_envs, 2)).astype(np.float32)
        a, b = vec.step(actions), sync.step(actions)
        _same_step(a, b, f"step {k}")
        ends += a[4].get("_metrics", np.zeros(vec.num_envs, dtype=bool))
    return ends


def test_make_vec_returns_the_vector_entry_point() -> None:
    vec = gymnasium.make_vec(
        envs.ENV_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        scenario="paper-uncooperative",
        overrides=["plant=unicycle"],
        nthread=2,
    )
    assert isinstance(vec, BrakeGuidanceVectorEnv)
    assert vec.num_envs == 3 and vec.nthread == 2
    assert vec.metadata["autoreset_mode"] is gymnasium.vector.AutoresetMode.NEXT_STEP
    assert all(env.base.person.kind == "uncooperative" for env in vec.envs)
    assert vec.action_space.shape == (3, 2) and vec.observation_space.shape[0] == 3
    assert vec.single_action_space == vec.envs[0].action_space
    # the default when the id has a vector entry point
    assert isinstance(gymnasium.make_vec(envs.ENV_ID, 2, overrides=["plant=unicycle"]), type(vec))
    vec.close()


def test_mujoco_episodes_equal_sync_to_the_bit_across_autoresets() -> None:
    """Two MuJoCo sub-environments drawing their own episodes (paths, start poses, people,
    seeds), 0.6 s long, under random levels, the batch on two threads: every observation, reward, flag and info equal to
    the sync vector's to the bit, over at least two episodes each (the NEXT_STEP resets reload
    the batch rows)."""
    kwargs: dict[str, Any] = {"scenario": MUJOCO, "overrides": ["duration=0.6"]}
    vec = BrakeGuidanceVectorEnv(2, nthread=2, **kwargs)  # the batch on two MuJoCo threads
    sync = gymnasium.make_vec(envs.ENV_ID, num_envs=2, vectorization_mode="sync", **kwargs)
    a, b = vec.reset(seed=5), sync.reset(seed=5)
    np.testing.assert_array_equal(a[0], b[0])
    _same_infos(a[1], b[1], "reset")
    assert vec._plants is not None and vec._plants.batched == [0, 1]
    ends = _lockstep(vec, sync, 135, seed=1)
    assert (ends >= 2).all(), ends
    vec.close()
    sync.close()


def test_a_reset_that_changes_the_walker_rebuilds_the_batch_to_the_bit() -> None:
    """Mid-episode, one sub-environment is reset onto a payload walker with the friction brake
    (another batch layout), another onto the unicycle: the batch is rebuilt around the new
    plants and the sub-environment that goes on carries its simulation over, still equal to
    the sync vector to the bit, on to its autoresets (whose episodes, drawn from the base
    scenario, bring its walker back: another rebuild)."""
    vec, sync = _pair(3, scenario=MUJOCO, overrides=["duration=0.5"])
    assert isinstance(vec, BrakeGuidanceVectorEnv)
    vec.reset(seed=2)
    sync.reset(seed=2)
    _lockstep(vec, sync, 20, seed=3)
    base = vec.envs[0].base
    payload = scenarios.with_overrides(base, ["walker.payload_mass=5", "brake.kind=friction"])
    ideal = scenarios.with_overrides(base, ["plant=unicycle"])
    for i, scenario in ((1, payload), (2, ideal)):
        mask = np.arange(3) == i
        a = vec.reset(options={"reset_mask": mask, "scenario": scenario})
        b = sync.reset(options={"reset_mask": mask, "scenario": scenario})
        np.testing.assert_array_equal(a[0], b[0])
    assert vec._plants.batched == [0, 1] and len(vec._plants.physics.groups) == 2
    assert not isinstance(vec.envs[2].plant, MujocoPlant)
    ends = _lockstep(vec, sync, 110, seed=4)
    assert ends.min() >= 2, ends
    # their next episodes were drawn from the base scenario again: its walker, another rebuild
    assert vec._plants.batched == [0, 1, 2] and len(vec._plants.physics.groups) == 1


def test_a_physics_error_ends_that_sub_environment_alone() -> None:
    """A 400 N push spike at 0.5 s tips one walker over: it terminates with the scalar
    environment's physics error, the others go on, all equal to the sync vector to the bit."""
    vec, sync = _pair(3, scenario=MUJOCO, overrides=["duration=1.0"], episodes=None)
    vec.reset(seed=0)
    sync.reset(seed=0)
    spike = scenarios.with_overrides(vec.envs[0].base, SPIKE)  # type: ignore[attr-defined]
    mask = np.array([False, True, False])
    vec.reset(options={"reset_mask": mask, "scenario": spike})
    sync.reset(options={"reset_mask": mask, "scenario": spike})
    zeros = np.zeros((3, 2), dtype=np.float32)
    for k in range(100):
        a, b = vec.step(zeros), sync.step(zeros)
        _same_step(a, b, f"step {k}")
        if a[2].any():
            break
    _, _, terminated, truncated, info = a
    assert terminated.tolist() == [False, True, False] and not truncated.any()
    assert "tipped over" in info["physics_error"][1]
    assert info["physics_error"][0] == info["physics_error"][2] == ""
    assert math.isclose(info["t"][1], 0.58, abs_tol=0.05)
    a, b = vec.step(zeros), sync.step(zeros)  # sub-environment 1 resets, the others step
    _same_step(a, b, "after")
    assert a[4]["_seed"].tolist() == [False, True, False]


def test_a_mujoco_warning_ends_that_episode_and_the_next_one_runs() -> None:
    """A NaN handle force in one sub-environment: MuJoCo's warning is its physics error, the
    same as the scalar plant's; the episode after it (a reset row, its warning counters zeroed
    with the state) runs on equal to the sync vector to the bit."""
    from friwalk_mj.plant import HandleForces

    vec, sync = _pair(2, scenario=MUJOCO, overrides=["duration=0.3"])
    vec.reset(seed=4)
    sync.reset(seed=4)
    _lockstep(vec, sync, 5, seed=6)
    for env in (vec.envs[1], sync.envs[1].unwrapped):  # type: ignore[attr-defined]
        env.loop.person.step = lambda truth: HandleForces((math.nan, 0.0), (0.0, 0.0))
    zeros = np.zeros((2, 2), dtype=np.float32)
    for k in range(2):  # the push is read at the end of a step, integrated in the next
        a, b = vec.step(zeros), sync.step(zeros)
        _same_step(a, b, f"NaN {k}")
    assert a[2].tolist() == [False, True]
    assert "MuJoCo warning" in a[4]["physics_error"][1]
    ends = _lockstep(vec, sync, 62, seed=7)
    assert (ends >= 2).all(), ends


def test_unicycle_vector_equals_sync_and_reset_seeds() -> None:
    """No MuJoCo plant, no batch: the sub-environments step on their own; seeds as a list."""
    vec, sync = _pair(3, scenario="s-curve", overrides=["plant=unicycle", "duration=0.4"])
    assert isinstance(vec, BrakeGuidanceVectorEnv)
    a, b = vec.reset(seed=[7, None, 9]), sync.reset(seed=[7, None, 9])
    np.testing.assert_array_equal(a[1]["seed"][[0, 2]], b[1]["seed"][[0, 2]])
    a, b = vec.reset(seed=11), sync.reset(seed=11)
    np.testing.assert_array_equal(a[0], b[0])
    assert vec._plants is not None and vec._plants.physics is None
    assert (_lockstep(vec, sync, 90, seed=8) >= 2).all()


def test_bad_arguments_are_refused_clearly() -> None:
    for bad in (0, -1, 2.0, "4", True, None):
        with pytest.raises(InvalidParameter, match="num_envs must be an integer >= 1"):
            BrakeGuidanceVectorEnv(bad, overrides=["plant=unicycle"])  # type: ignore[arg-type]
    with pytest.raises(InvalidParameter, match="nthread must be an integer >= 0"):
        BrakeGuidanceVectorEnv(2, overrides=["plant=unicycle"], nthread=-1)
    with pytest.raises(InvalidParameter, match="overrides must be a sequence"):
        BrakeGuidanceVectorEnv(2, overrides="plant=unicycle")
    with pytest.raises(InvalidParameter, match="tunnel"):
        BrakeGuidanceVectorEnv(2, overrides=["plant=unicycle"], tunnel=-1.0)
    with pytest.raises(InvalidParameter, match="render_mode is not offered"):
        gymnasium.make_vec(envs.ENV_ID, 2, overrides=["plant=unicycle"], render_mode="rgb_array")
    vec = BrakeGuidanceVectorEnv(2, overrides=["plant=unicycle"])
    with pytest.raises(gymnasium.error.ResetNeeded):
        vec.step(np.zeros((2, 2)))
    vec.reset(seed=0)
    with pytest.raises(InvalidParameter, match=r"actions must have shape \(2, 2\)"):
        vec.step(np.zeros(2))
    before = [env._obs for env in vec.envs]
    with pytest.raises(InvalidParameter, match="actions must be finite brake levels"):
        vec.step(np.array([[0.5, 0.5], [np.nan, 0.0]]))
    assert [env._obs for env in vec.envs] == before  # no sub-environment acted
    with pytest.raises(InvalidParameter, match="seed must be None, an int or 2 seeds"):
        vec.reset(seed=[1, 2, 3])
    with pytest.raises(InvalidParameter, match="reset_mask"):
        vec.reset(options={"reset_mask": [True, False]})
    with pytest.raises(InvalidParameter, match="at least one"):
        vec.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    with pytest.raises(InvalidParameter, match="reset options"):
        vec.reset(options={"fixd": True})


def test_a_reset_while_an_autoreset_is_pending_and_the_ignored_actions_equal_sync() -> None:
    """A vector reset between an episode's end and its NEXT_STEP autoreset cancels the pending
    autoreset (as sync's reset does); on an autoreset step the resetting sub-environments'
    action rows are not read, NaN included (as sync does not read them)."""
    kwargs: dict[str, Any] = {"scenario": MUJOCO, "overrides": ["duration=0.1", "plant=unicycle"]}
    vec, sync = _pair(2, **kwargs)
    vec.reset(seed=3), sync.reset(seed=3)
    half = np.full((2, 2), 0.5, dtype=np.float32)
    for _ in range(10):  # 0.1 s: both episodes end at the tenth step
        a, b = vec.step(half), sync.step(half)
    assert a[3].all() and b[3].all()
    (obs_a, info_a), (obs_b, info_b) = vec.reset(seed=9), sync.reset(seed=9)
    np.testing.assert_array_equal(obs_a, obs_b)
    _same_infos(info_a, info_b, "reset")
    a, b = vec.step(half), sync.step(half)  # steps, not autoresets
    _same_step(a, b, "after the reset")
    assert a[4]["_reward_terms"].all()  # a step's info, not a reset's
    for _ in range(9):
        a, b = vec.step(half), sync.step(half)
    assert a[3].all()
    ignored = np.array([[np.nan, np.nan], [np.inf, -1.0]], dtype=np.float32)
    _same_step(vec.step(ignored), sync.step(ignored), "autoreset with ignored actions")


def test_max_episode_steps_cuts_episodes_as_the_sync_vectors_time_limit() -> None:
    """``make_vec(..., max_episode_steps=k)``: the sync vector wraps each environment in
    Gymnasium's TimeLimit; the entry point cuts its episodes at the same steps, to the bit."""
    kwargs: dict[str, Any] = {
        "scenario": MUJOCO,
        "overrides": ["duration=0.4", "plant=unicycle"],
        "max_episode_steps": 7,
    }
    vec, sync = _pair(3, **kwargs)
    assert isinstance(vec, BrakeGuidanceVectorEnv) and vec.max_episode_steps == 7
    vec.reset(seed=2), sync.reset(seed=2)
    rng = np.random.default_rng(0)
    cuts = 0
    for k in range(40):
        actions = rng.uniform(0.0, 1.0, (3, 2)).astype(np.float32)
        a, b = vec.step(actions), sync.step(actions)
        _same_step(a, b, f"step {k}")
        cuts += int(a[3].sum())
    assert cuts >= 9  # every 8 steps (7 steps and the reset) each
    with pytest.raises(InvalidParameter, match="max_episode_steps must be None or an integer"):
        BrakeGuidanceVectorEnv(2, MUJOCO, max_episode_steps=0)
