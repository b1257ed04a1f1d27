"""``BrakeGuidanceEnv``: the closed loop of ``friwalk run`` as a Gymnasium environment.

One step is one control period of the scenario's closed loop, built by
``friwalk_mj.assembly.make_loop`` like every run (the same plant, person, sensors, faults,
estimator and safety monitor) and made tick by tick (``friwalk_mj.loop.LoopRun``): the agent's
action takes the place of the scenario's controller, between the on-board estimate and the
safety monitor, which still releases or equalises the brakes on a detected fault.

- action: ``Box(0, 1, (2,))``, the left and right brake levels (clipped into the box);
- observation: ``friwalk_mj.envs.observation`` (the on-board computer's view, float64);
- reward: ``friwalk_mj.envs.reward`` (its terms in ``info["reward_terms"]``);
- terminated: the path is completed, the walker is more than ``tunnel`` off the path (its
  true lateral error at the tick), or the physics broke down (a tipped walker, a non-finite
  state: ``info["physics_error"]``);
- truncated: the scenario's duration is reached;
- episodes: ``friwalk_mj.envs.episodes`` drawn with ``self.np_random``, or the scenario exactly
  (``episodes=None``, or ``reset(options={"fixed": True})``); at an episode's end
  ``info["metrics"]`` holds the run's metrics, those of ``friwalk run`` (docs/metrics.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from friwalk_mj import scenarios
from friwalk_mj.assembly import check_scenario, make_loop, make_plant
from friwalk_mj.controllers.interface import Observation
from friwalk_mj.controllers.path import Path as GuidePath
from friwalk_mj.controllers.validation import InvalidParameter, in_range
from friwalk_mj.envs.episodes import EpisodeFamily
from friwalk_mj.envs.observation import HIGH, LOW, features
from friwalk_mj.envs.reward import RewardWeights, reward_terms
from friwalk_mj.loop import BlockSink, ClosedLoop, LoopRun
from friwalk_mj.plant import PhysicsError, Plant
from friwalk_mj.scenarios.scenario import Scenario

DEFAULT_TUNNEL = 2.0
"""[m] A walker this far off its path has left a hallway; the paper's comfort tunnel at
T_d = 0.5 is 1 m wide each side (|l| <= sqrt(2 T_d)), and its start 1 m off the path."""
MAX_TUNNEL = 10.0  # [m] the observation's lateral bound
RENDER_SIZE = (480, 640)  # (height, width) [px]
_OPTIONS = frozenset({"fixed", "scenario"})


class BrakeGuidanceEnv(gym.Env[np.ndarray, np.ndarray]):
    """Brake guidance of the scenario's walker, one control period per step (module docstring).

    Args:
        scenario: a registered name, a scenario file or run folder, or a ``Scenario``.
        overrides: ``KEY=VALUE`` changes applied to it (as ``friwalk run --set``).
        episodes: the family episodes are drawn from, None for the scenario exactly.
        reward: the reward's weights.
        tunnel: the distance from the path beyond which the episode ends [m], in (0, 10]
            (the metrics' distance: abs(l) along the path, to the end point beyond an end).
        render_mode: None or ``"rgb_array"`` (the MuJoCo plant only).
        recording_dir: a folder where each episode writes its Rerun recording
            (``episode-NNNNN.rrd``, ``friwalk_mj.recording``), or None.
    """

    # Gymnasium declares metadata an instance attribute with a class-level default.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | os.PathLike[str] | Scenario = scenarios.DEFAULT,
        *,
        overrides: Sequence[str] = (),
        episodes: EpisodeFamily | None = EpisodeFamily(),  # noqa: B008 (frozen)
        reward: RewardWeights = RewardWeights(),  # noqa: B008 (frozen)
        tunnel: float = DEFAULT_TUNNEL,
        render_mode: str | None = None,
        recording_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        if isinstance(overrides, str):  # its letters would be taken for overrides
            raise InvalidParameter(
                f"overrides must be a sequence of KEY=VALUE strings, got the string {overrides!r}"
            )
        base = scenario if isinstance(scenario, Scenario) else scenarios.load(scenario)
        base = scenarios.with_overrides(base, list(overrides))
        check_scenario(base)
        if episodes is not None and not isinstance(episodes, EpisodeFamily):
            raise InvalidParameter(f"episodes must be an EpisodeFamily or None, got {episodes!r}")
        if not isinstance(reward, RewardWeights):
            raise InvalidParameter(f"reward must be RewardWeights, got {reward!r}")
        in_range("", "tunnel", tunnel, 0.0, MAX_TUNNEL, "m")
        if not tunnel > 0.0:
            raise InvalidParameter(f"tunnel must be > 0 m, got {tunnel!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidParameter(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if render_mode is not None and base.plant != "mujoco":
            raise InvalidParameter(
                f"render_mode {render_mode!r} draws the MuJoCo walker; the scenario's plant is "
                f"{base.plant!r} (set plant=mujoco)"
            )
        self._args: dict[str, Any] = {
            "scenario": base,
            "episodes": episodes,
            "reward": reward,
            "tunnel": tunnel,
            "render_mode": render_mode,
            "recording_dir": recording_dir,
        }
        self.base, self.episodes, self.weights, self.tunnel = base, episodes, reward, tunnel
        self.render_mode = render_mode
        self.recording_dir = Path(recording_dir) if recording_dir is not None else None
        self.action_space = spaces.Box(0.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(LOW, HIGH, dtype=np.float64)
        self._plant: Plant = make_plant(base)
        self._plant_for = _plant_key(base)
        self.scenario: Scenario = base
        self.loop: ClosedLoop | None = None
        self._run: LoopRun | None = None
        self._obs: Observation | None = None
        self._path: GuidePath = base.path.build()
        self._previous = (0.0, 0.0)
        self._commanded = (0.0, 0.0)
        self._levels = (0.0, 0.0)
        self._failure: Exception | None = None
        self._sinks: list[BlockSink] = []
        self._episode = 0
        self._renderer: Any = None
        self._camera: Any = None

    # Gymnasium API ------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: drawn from the family with ``np_random``, or with ``options``
        ``{"fixed": True}`` the scenario exactly, ``{"scenario": Scenario}`` that one."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:
            raise InvalidParameter(
                f"reset options {unknown} do not exist; options are {', '.join(sorted(_OPTIONS))}"
            )
        self._end_episode()
        if "scenario" in options:
            scenario = options["scenario"]
            if not isinstance(scenario, Scenario):
                raise InvalidParameter(f"options['scenario'] must be a Scenario, got {scenario!r}")
            check_scenario(scenario)
        elif options.get("fixed", False) or self.episodes is None:
            scenario = self.base
        else:
            scenario = self.episodes.draw(self.base, self.np_random)
        if _plant_key(scenario) != self._plant_for:
            self._close_renderer()
            self._plant, self._plant_for = make_plant(scenario), _plant_key(scenario)
        self.scenario = scenario
        self.loop = make_loop(scenario, plant=self._plant)
        self._path = self.loop.path
        self._sinks = self._recorders(scenario)
        self._run = self.loop.start(self._sinks, keep_series=False)
        self._previous = self._commanded = (0.0, 0.0)
        self._obs = self._run.observe()
        self._episode += 1
        return self._vector(), {"t": self._obs.t, "seed": scenario.seed}

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One control period with the brake levels ``action`` (clipped into [0, 1])."""
        self.begin_step(action)
        return self.end_step()

    def begin_step(self, action: np.ndarray, *, integrate: bool = True) -> bool:
        """The first half of :meth:`step`: the brake levels ``action`` through the tick, the
        control period integrated. ``integrate=False`` leaves the period to the caller (a
        batched engine, ``friwalk_mj.envs.vector``); returns whether it must then advance
        ``self.plant`` ``loop.substeps`` physics steps (the run did not complete) before
        :meth:`end_step`."""
        run, obs, loop = self._run, self._obs, self.loop
        if run is None or obs is None or loop is None:
            raise gym.error.ResetNeeded("call reset() before step() (and after an episode ends)")
        a = np.asarray(action)
        left, right = (float(a[0]), float(a[1])) if a.shape == (2,) else (math.nan, math.nan)
        if not (math.isfinite(left) and math.isfinite(right)):
            raise InvalidParameter(f"action must be 2 finite brake levels, got {action!r}")
        self._levels = (min(max(left, 0.0), 1.0), min(max(right, 0.0), 1.0))
        self._failure = None
        try:
            run.act(obs, self._levels, integrate=integrate)
        except PhysicsError as error:
            self._failure = error
        return not integrate and self._failure is None and run.completion_time is None

    def end_step(
        self, failure: Exception | None = None
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """The second half of :meth:`step`, after the physics: the observation, reward,
        termination and info. ``failure``: the caller's integration raised this PhysicsError."""
        run, loop = self._run, self.loop
        assert run is not None and loop is not None  # begin_step checked
        failure = self._failure if failure is None else failure
        self._failure = None
        record = run.record
        assert record is not None  # act() made it before anything could fail
        commanded = (record.commanded_left, record.commanded_right)
        completed = run.completion_time is not None
        left_tunnel = math.hypot(record.p, record.l) > self.tunnel  # the metrics' distance
        terminated = completed or left_tunnel or failure is not None
        if failure is None:
            try:
                self._obs = run.observe()
            except PhysicsError as error:
                failure, terminated = error, True
        truncated = run.done and not terminated
        exit_time = (
            max(loop.duration - record.t, 0.0) if (left_tunnel or failure is not None) else 0.0
        )
        terms = reward_terms(
            self.weights,
            V=record.V,
            T_d=loop.T_d,
            dt=loop.dt,
            levels=commanded,
            previous=self._commanded,
            exit_time=exit_time,
            tunnel=self.tunnel,
        )
        self._previous, self._commanded = self._levels, commanded
        info: dict[str, Any] = {
            "t": record.t,
            "reward_terms": terms._asdict(),
            "completed": completed,
            "left_tunnel": left_tunnel,
            "physics_error": "" if failure is None else str(failure),
        }
        if terminated or truncated:
            info["metrics"] = self._end_episode()
        return self._vector(), terms.total, terminated, truncated, info

    @property
    def plant(self) -> Plant:
        """The plant of the current episode (kept from one episode to the next while the
        scenario's plant, brake and walker stay equal)."""
        return self._plant

    def render(self) -> np.ndarray | None:
        """The walker seen by a camera that follows it, an (H, W, 3) uint8 image."""
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode: make the environment with one")
            return None
        import mujoco

        plant: Any = self._plant
        if self._renderer is None:
            height, width = RENDER_SIZE
            self._renderer = mujoco.Renderer(plant.model, height, width)
            camera = mujoco.MjvCamera()
            camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            camera.trackbodyid = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
            camera.distance, camera.elevation, camera.azimuth = 3.0, -30.0, 180.0
            self._camera = camera
        self._renderer.update_scene(plant.data, camera=self._camera)
        image: np.ndarray = self._renderer.render()
        return image

    def close(self) -> None:
        self._end_episode()
        self._close_renderer()
        super().close()

    # pickling: the configuration and the random generator --------------------------------------

    def __getstate__(self) -> dict[str, Any]:
        """The constructor's arguments, ``np_random`` and the episode count, not the episode in
        progress: the MuJoCo plant acts through numpy views of its ``MjData`` buffers, which a
        pickle cannot keep as views. An unpickled environment draws the episodes the original
        would draw next; call ``reset()`` before stepping it."""
        return {
            "args": self._args,
            "np_random": self._np_random,
            "np_random_seed": self._np_random_seed,
            "episode": self._episode,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["args"])  # type: ignore[misc]
        self._np_random, self._np_random_seed = state["np_random"], state["np_random_seed"]
        self._episode = state["episode"]

    # helpers -----------------------------------------------------------------------------------

    def _vector(self) -> np.ndarray:
        assert self._obs is not None
        return features(self._obs, self._path, self._previous)

    def _recorders(self, scenario: Scenario) -> list[BlockSink]:
        if self.recording_dir is None:
            return []
        from friwalk_mj.model import reference_model
        from friwalk_mj.recording import Recorder
        from friwalk_mj.runner import path_polyline

        self.recording_dir.mkdir(parents=True, exist_ok=True)
        return [
            Recorder(
                self.recording_dir / f"episode-{self._episode:05d}.rrd",
                recording_id=f"{scenario.name}-episode{self._episode}-seed{scenario.seed}",
                path_xy=path_polyline(self._path),
                T_d=scenario.guidance.T_d,
                model=reference_model(scenario.walker.scene),
                controller="agent",
            )
        ]

    def _end_episode(self) -> dict[str, Any] | None:
        """Close the episode's run and recording; its metrics (None if there was none)."""
        run, self._run = self._run, None
        metrics = None
        if run is not None:
            run.close()
            metrics = dict(run.result().metrics)
        for sink in self._sinks:
            close = getattr(sink, "close", None)
            if close is not None:
                close()
        self._sinks = []
        return metrics

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = self._camera = None


def _plant_key(scenario: Scenario) -> tuple[object, ...]:
    """What a plant is made from (``assembly.make_plant``): a plant is reused while it is equal."""
    return (scenario.plant, scenario.brake, scenario.walker)
