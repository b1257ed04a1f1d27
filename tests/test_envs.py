"""The Gymnasium environment: Gymnasium's conventions, and that it is the loop of ``friwalk run``."""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import friwalk_mj.envs as envs
from friwalk_mj import scenarios
from friwalk_mj.assembly import simulate
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.envs import BrakeGuidanceEnv, EpisodeFamily, reference_policy
from friwalk_mj.envs.observation import INDEX, NAMES, SIZE, features
from friwalk_mj.envs.policy import SIZE as POLICY_SIZE
from friwalk_mj.envs.policy import LinearPolicy
from friwalk_mj.plant import PhysicsError

REPO = Path(__file__).resolve().parents[1]
IDEAL = ["plant=unicycle"]
# Metrics an episode does not share with a run: the wall clock, and the share of ticks the
# paper controller's own diagnostics call infeasible (an agent has no diagnostics).
NOT_SHARED = {"wall_time_s", "realtime_factor", "infeasible_fraction"}


def _episode(env: gymnasium.Env, policy, **reset) -> tuple[list[np.ndarray], list[float], dict]:
    obs, _ = env.reset(**reset)
    if policy == "reference":
        policy = reference_policy(env)
    observations, rewards = [obs], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(float(reward))
        if terminated or truncated:
            return observations, rewards, info


def _same_metrics(a: dict, b: dict) -> None:
    for key, value in a.items():
        if key not in NOT_SHARED:
            assert b[key] == value, key


def test_both_ids_make_the_environment() -> None:
    for env_id in (envs.ENV_ID, "friwalk_mj.envs:BrakeGuidance-v0"):
        env = gymnasium.make(env_id, scenario="paper-uncooperative", overrides=IDEAL)
        assert isinstance(env.unwrapped, BrakeGuidanceEnv)
        assert env.unwrapped.base.person.kind == "uncooperative"
        assert env.action_space == gymnasium.spaces.Box(0.0, 1.0, (2,), np.float32)
        assert env.observation_space.shape == (SIZE,)
        assert np.all(np.isfinite(env.observation_space.low))
        assert np.all(np.isfinite(env.observation_space.high))
        env.close()


def test_check_env_passes_with_no_unexplained_warning() -> None:
    env = BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # Made without gymnasium.make the environment has no spec, so check_env cannot make it again
    # in another render mode; rendering has its own test below.
    messages = [str(w.message) for w in caught]
    assert all("not having a spec" in m for m in messages), messages


def test_the_same_seed_gives_the_same_rollout_and_another_seed_another() -> None:
    def rollout(seed: int) -> np.ndarray:
        env = BrakeGuidanceEnv("paper-cooperative", overrides=[*IDEAL, "duration=3"])
        actions = np.random.default_rng(7)
        obs, rewards, _ = _episode(env, lambda _: actions.uniform(0, 1, 2), seed=seed)
        return np.concatenate([*obs, rewards])

    first = rollout(11)
    assert np.array_equal(first, rollout(11))
    assert not np.array_equal(first, rollout(12))


@pytest.mark.parametrize(
    ("name", "plant", "duration"),
    [("paper-cooperative", "unicycle", None), ("paper-uncooperative", "mujoco", 12.0)],
)
def test_the_reference_policy_makes_the_run_of_friwalk_run(
    name: str, plant: str, duration: float | None
) -> None:
    """The paper's law over the observation vectors gives the metrics of ``friwalk run`` on the
    same scenario and seed: the environment is that loop, not a copy (twice, so a reused plant
    is as good as a new one)."""
    scenario = dataclasses.replace(scenarios.get(name), plant=plant, seed=3)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration)
    run = simulate(scenario, keep_series=False).metrics
    env = BrakeGuidanceEnv(scenario, episodes=None)
    for _ in range(2):
        observations, _, info = _episode(env, "reference")
        _same_metrics(run, info["metrics"])
        assert info["metrics"]["completion_time_s"] == run["completion_time_s"]
        assert info["metrics"]["mean_abs_lateral_error_m"] == run["mean_abs_lateral_error_m"]
    assert len(observations) - 1 == round(run["sim_time_s"] / scenario.control_period)


def test_a_learned_policy_runs_as_a_controller_as_it_ran_in_the_environment(
    tmp_path: Path,
) -> None:
    weights = tmp_path / "policy.npz"
    policy = LinearPolicy(np.linspace(-0.5, 0.5, POLICY_SIZE))
    policy.save(weights)
    scenario = scenarios.with_overrides(
        scenarios.get("paper-uncooperative"),
        [*IDEAL, "duration=20", "controller=friwalk_mj.envs.policy:controller",
         f"controller_params.weights={weights}"],
    )  # fmt: skip
    run = simulate(scenario, keep_series=False).metrics
    env = BrakeGuidanceEnv(scenario, episodes=None, tunnel=10.0)
    _, _, info = _episode(env, LinearPolicy.load(weights))
    _same_metrics(run, info["metrics"])
    with pytest.raises(InvalidParameter, match=r"controller_params\.weights"):
        simulate(dataclasses.replace(scenario, controller_params={}))


def test_an_episode_family_draws_a_person_of_ones_own_too() -> None:
    mine = f"{Path(__file__).resolve().parents[1] / 'examples' / 'my_person.py'}:make"
    family = EpisodeFamily(kinds=(mine, "cooperative"))
    base = scenarios.with_overrides(
        scenarios.get("paper-cooperative"), [*IDEAL, "person.params.lookahead=1.5"]
    )  # one --set for both: the cooperative person leaves person.params
    env = BrakeGuidanceEnv(base, episodes=family)
    kinds = set()
    for seed in range(6):
        env.reset(seed=seed)
        env.step(np.zeros(2))
        kinds.add(env.loop.person.__class__.__name__)
    assert kinds == {"OwnPerson", "Person"}


def test_episodes_vary_with_the_seed_and_stay_valid() -> None:
    family = EpisodeFamily(kinds=("cooperative", "drifting"))
    base = scenarios.get("paper-cooperative")
    drawn = [family.draw(base, np.random.default_rng(seed)) for seed in range(40)]
    assert len({s.path for s in drawn}) == 40 and len({s.seed for s in drawn}) == 40
    assert {s.person.kind for s in drawn} == {"cooperative", "drifting"}
    for s in drawn:
        assert 0.4 <= s.person.gains.v_d <= 0.9
        assert abs(s.initial_pose[1]) <= 1.0 and abs(s.initial_pose[2]) <= math.pi / 2
        length = s.path.build().length
        assert 2 * 4.0 - 2 * 2.0 <= length <= 3 * 7.0
    again = family.draw(base, np.random.default_rng(5))
    assert again == drawn[5]
    with pytest.raises(InvalidParameter, match=r"episodes\.speed"):
        EpisodeFamily(speed=(0.9, 0.4))
    with pytest.raises(InvalidParameter, match=r"episodes\.kinds"):
        EpisodeFamily(kinds=("sprinting",))
    with pytest.raises(InvalidParameter, match="corner_radius"):
        EpisodeFamily(leg_length=(1.0, 2.0))


def test_observation_is_the_onboard_view_not_the_truth() -> None:
    """Wheel speeds in the observation are the estimator's; with the oracle they are the truth."""
    for estimator, equal in (("coupled", False), ("oracle", True)):
        env = BrakeGuidanceEnv(
            "paper-cooperative", overrides=[*IDEAL, f"estimator={estimator}"], episodes=None
        )
        env.reset()
        for _ in range(100):
            obs, *_ = env.step(np.zeros(2))
        truth = env.loop.plant.truth()
        seen = obs[[INDEX["wheel_speed_left"], INDEX["wheel_speed_right"]]]
        actual = np.array([truth.wheel_speed_left, truth.wheel_speed_right])
        assert np.array_equal(seen, actual) == equal, estimator


def test_observation_entries_are_clipped_into_their_bounds_and_nan_is_zero() -> None:
    env = BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL, episodes=None)
    env.reset()
    broken = env._obs._replace(l=math.nan, x=1e9, wheel_speed_left=-1e6)
    vector = features(broken, env._path, (0.0, 1.0))
    assert vector[INDEX["l"]] == 0.0 and vector[INDEX["x"]] == 1e5
    assert vector[INDEX["wheel_speed_left"]] == -100.0 and vector[INDEX["previous_right"]] == 1.0
    assert env.observation_space.contains(vector)


def test_a_walker_beyond_the_paths_start_is_out_of_the_tunnel_by_its_distance() -> None:
    """4 m before a straight path's start the walker is 4 m off it (the metrics' distance),
    beyond a 2 m tunnel at once; it had read abs(l) = 0 and walked the 4 m inside it."""
    before = [*IDEAL, "path.waypoints=[[0,0],[10,0]]", "initial_pose=[-4,0,0]", "duration=6"]
    env = BrakeGuidanceEnv("paper-cooperative", overrides=before, episodes=None)
    env.reset()
    _, _, terminated, _, info = env.step(np.zeros(2))
    assert terminated and info["left_tunnel"]


def test_termination_truncation_and_reward_terms(monkeypatch: pytest.MonkeyPatch) -> None:
    # The paper's start is 1 m off the path: outside a tunnel of 0.5 m at once.
    env = BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL, episodes=None, tunnel=0.5)
    env.reset()
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and info["left_tunnel"] and not info["completed"]
    T_d, duration = env.loop.T_d, env.loop.duration
    assert info["reward_terms"]["exit"] == pytest.approx(-0.5 * 0.25 / T_d * duration)
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert "metrics" in info
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(2))

    env = BrakeGuidanceEnv("paper-cooperative", overrides=[*IDEAL, "duration=0.5"], episodes=None)
    observations, rewards, info = _episode(env, lambda _: np.array([0.4, 0.0]))
    assert len(rewards) == 50 and not info["completed"]
    terms = info["reward_terms"]
    assert terms["brake"] == pytest.approx(-0.1 * 0.5 * 0.16 * 0.01) and terms["change"] == 0.0
    assert observations[-1][INDEX["previous_left"]] == pytest.approx(0.4)

    def tipped(n_steps: int) -> None:
        raise PhysicsError("the walker tipped over")

    env.reset()
    monkeypatch.setattr(env.loop.plant, "advance", tipped)
    _, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and "tipped" in info["physics_error"]
    assert info["reward_terms"]["exit"] < 0.0


def test_bad_input_is_refused_clearly() -> None:
    env = BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL)
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(InvalidParameter, match="2 finite brake levels"):
        env.step(np.array([0.1, math.nan]))
    with pytest.raises(InvalidParameter, match="2 finite brake levels"):
        env.step(np.zeros(3))
    with pytest.raises(InvalidParameter, match="options"):
        env.reset(options={"fix": True})
    with pytest.raises(InvalidParameter, match="tunnel"):
        BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL, tunnel=0.0)
    with pytest.raises(InvalidParameter, match="plant=mujoco"):
        BrakeGuidanceEnv("paper-cooperative", overrides=IDEAL, render_mode="rgb_array")
    with pytest.raises(scenarios.ScenarioError):
        BrakeGuidanceEnv("no-such-scenario")


def test_the_environment_pickles_and_runs_in_async_vectors() -> None:
    env = BrakeGuidanceEnv("paper-cooperative", overrides=[*IDEAL, "duration=2"])
    env.reset(seed=4)
    env.step(np.zeros(2))
    copy = pickle.loads(pickle.dumps(env))
    with pytest.raises(gymnasium.error.ResetNeeded):
        copy.step(np.zeros(2))  # the episode in progress is not part of the pickle
    half = lambda _: np.array([0.5, 0.0])  # noqa: E731
    assert np.array_equal(np.concatenate(_episode(env, half)[0]),
                          np.concatenate(_episode(copy, half)[0]))  # fmt: skip

    def make() -> gymnasium.Env:
        return gymnasium.make(
            envs.ENV_ID, scenario="paper-cooperative", overrides=[*IDEAL, "duration=1"]
        )

    seeds = [1, 2, 3]
    results = []
    for vector in (gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv):
        vec = vector([make] * 3)
        obs, _ = vec.reset(seed=seeds)
        trace = [obs]
        for _ in range(20):
            obs, reward, *_ = vec.step(np.full((3, 2), 0.3, dtype=np.float32))
            trace += [obs, reward[:, None]]
        vec.close()
        results.append(np.concatenate(trace, axis=1))
    assert np.array_equal(results[0], results[1])
    assert not np.array_equal(results[0][0], results[0][1])  # three different episodes


def test_recording_dir_writes_each_episode(tmp_path: Path) -> None:
    from friwalk_mj.recording import read_recording

    env = BrakeGuidanceEnv(
        "paper-cooperative", overrides=[*IDEAL, "duration=1"], recording_dir=tmp_path
    )
    for seed in (0, 1):
        _episode(env, lambda _: np.array([0.0, 0.2]), seed=seed)
    env.close()
    files = sorted(tmp_path.glob("*.rrd"))
    assert [f.name for f in files] == ["episode-00000.rrd", "episode-00001.rrd"]
    series = read_recording(files[1])
    assert len(series["t"]) == 100
    assert np.allclose(series["level_right"], 0.2)


_RENDER = """
import numpy as np
from friwalk_mj.envs import BrakeGuidanceEnv
env = BrakeGuidanceEnv("paper-cooperative", render_mode="rgb_array", episodes=None)
env.reset()
first = env.render()
for _ in range(100):
    env.step(np.zeros(2))
later = env.render()
assert first.shape == (480, 640, 3) and first.dtype == np.uint8, first.shape
assert first.std() > 5.0 and np.abs(first.astype(int) - later.astype(int)).mean() > 0.5
# check_env on the MuJoCo plant, made through gymnasium.make so that it also renders
import warnings, gymnasium
from gymnasium.utils.env_checker import check_env
import friwalk_mj.envs
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(gymnasium.make(friwalk_mj.envs.ENV_ID, render_mode="rgb_array").unwrapped)
assert not caught, [str(w.message) for w in caught]
print("rendered")
"""


def _gl_backend() -> str | None:
    for backend in ("egl", "osmesa"):
        probe = subprocess.run(
            [sys.executable, "-c", "import mujoco; m = mujoco.MjModel.from_xml_string("
             "'<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>'); "
             "mujoco.Renderer(m, 8, 8)"],
            env={**os.environ, "MUJOCO_GL": backend}, capture_output=True, timeout=60,
        )  # fmt: skip
        if probe.returncode == 0:
            return backend
    return None


def test_rgb_array_rendering() -> None:
    backend = _gl_backend()
    if backend is None:
        pytest.skip("no offscreen OpenGL: neither MUJOCO_GL=egl nor osmesa works (docs/gym.md)")
    done = subprocess.run(
        [sys.executable, "-c", _RENDER],
        env={**os.environ, "MUJOCO_GL": backend},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and "rendered" in done.stdout, done.stderr


def test_the_training_example_trains_a_policy_the_league_can_load(tmp_path: Path) -> None:
    out = tmp_path / "policy.npz"
    done = subprocess.run(
        [sys.executable, str(REPO / "examples" / "train_brake_policy.py"), "--out", str(out),
         "--iterations", "2", "--directions", "2", "--top", "1", "--episodes", "1",
         "--duration", "1", "--workers", "1"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("iteration") == 2
    policy = LinearPolicy.load(out)
    assert np.any(policy.weights != 0.0)  # the search moved off the released brakes
    shipped = LinearPolicy.load(REPO / "examples" / "brake_policy.npz")  # the README's league row
    assert shipped.weights.shape == policy.weights.shape


def test_observation_names_are_documented() -> None:
    text = (REPO / "docs" / "gym.md").read_text()
    for name in NAMES:
        assert f"`{name}`" in text, name


def test_a_string_where_a_sequence_belongs_is_refused_not_split_into_letters() -> None:
    with pytest.raises(InvalidParameter, match="got the string 'plant=unicycle'"):
        BrakeGuidanceEnv(overrides="plant=unicycle")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameter, match=r"got the string 'cooperative': give \('coop"):
        EpisodeFamily(kinds="cooperative")  # type: ignore[arg-type]
