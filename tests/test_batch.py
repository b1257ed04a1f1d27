"""The batched engine agrees with the scalar closed loop: every metric to 1e-9 relative, every
per-tick series to 1e-9 absolute, on every registered scenario and on randomised ones."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from friwalk_mj import scenarios
from friwalk_mj.assembly import make_loop, simulate
from friwalk_mj.batch.loop import run_loops
from friwalk_mj.loop import RunAborted, RunResult
from friwalk_mj.scenarios.scenario import Scenario, ScenarioError

WALL_CLOCK = ("wall_time_s", "realtime_factor")
RTOL = ATOL = 1e-9


def _metric_differences(a: Any, b: Any, name: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{name}: keys {sorted(a)} != {sorted(b)}"]
        return [d for k in a if k not in WALL_CLOCK for d in _metric_differences(a[k], b[k], k)]
    if isinstance(a, bool) or a is None or isinstance(a, str) or isinstance(b, bool):
        return [] if a == b else [f"{name}: {a!r} != {b!r}"]
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if math.isnan(a) and math.isnan(b):
            return []
        return [] if math.isclose(a, b, rel_tol=RTOL, abs_tol=0.0) else [f"{name}: {a} != {b}"]
    return [] if a == b else [f"{name}: {a!r} != {b!r}"]


def differences(scalar: RunResult, batched: RunResult) -> list[str]:
    """What differs beyond the tolerances (empty when they agree)."""
    out = _metric_differences(dict(scalar.metrics), dict(batched.metrics))
    if scalar.series.keys() != batched.series.keys():
        return [*out, f"series keys {sorted(scalar.series)} != {sorted(batched.series)}"]
    for key, values in scalar.series.items():
        other = batched.series[key]
        if values.shape != other.shape:
            out.append(f"{key}: {values.shape} ticks != {other.shape}")
        elif not np.allclose(values, other, rtol=0.0, atol=ATOL, equal_nan=True):
            out.append(f"{key}: max |difference| {np.nanmax(np.abs(values - other))}")
    return out


def scalar_outcome(scenario: Scenario) -> tuple[str, RunResult]:
    try:
        return "finished", simulate(scenario)
    except RunAborted as aborted:
        return aborted.status, aborted.result


def batched_outcomes(runs: list[Scenario], nthread: int = 1) -> list[tuple[str, RunResult]]:
    out: list[tuple[str, RunResult]] = []
    for outcome in run_loops([make_loop(s) for s in runs], nthread=nthread):
        if isinstance(outcome, RunAborted):
            out.append((outcome.status, outcome.result))
        else:
            assert isinstance(outcome, RunResult), outcome
            out.append(("finished", outcome))
    return out


def assert_agree(runs: list[Scenario], nthread: int = 1) -> None:
    batched = batched_outcomes(runs, nthread)
    assert len(batched) == len(runs)
    for scenario, (status, result) in zip(runs, batched, strict=True):
        scalar_status, scalar = scalar_outcome(scenario)
        assert status == scalar_status, scenario.name
        assert not differences(scalar, result), (scenario.name, differences(scalar, result))


def _short(scenario: Scenario, duration: float) -> Scenario:
    return dataclasses.replace(scenario, duration=min(scenario.duration, duration))


def test_every_registered_scenario_batched_agrees_with_its_scalar_run() -> None:
    runs = [_short(scenarios.get(name), 3.0) for name in scenarios.names()]
    assert_agree(runs)


RANDOM_CHOICES = {
    "walker.payload_mass": ["0", "4.5", "12"],
    "walker.floor_friction": ["1.0", "0.5"],
    "walker.slope": ["0", "0.04", "-0.03"],
    "brake.kind": ["viscous", "friction"],
    "brake.time_constant": ["0", "0.03"],
    "estimator": ["coupled", "paper", "oracle", "adaptive"],
    "controller": ["paper", "bangbang"],
    "control_period": ["0.01", "0.02"],
    "faults.encoder.kind": ["none", "burst"],
    "faults.brake.kind": ["none", "stuck"],
}


def random_runs(seed: int, n: int, duration: float) -> list[Scenario]:
    """``n`` scenarios drawn from every registered one with random walkers, brakes,
    estimators, controllers, periods, faults and seeds: walkers no scenario contains."""
    rng = np.random.default_rng(seed)
    names = scenarios.names()
    runs = []
    for k in range(n):
        base = scenarios.get(names[int(rng.integers(len(names)))])
        chosen = [f"{key}={rng.choice(values)}" for key, values in RANDOM_CHOICES.items()]
        scenario = scenarios.with_overrides(base, [*chosen, f"seed={int(rng.integers(10**6))}"])
        runs.append(
            dataclasses.replace(scenario, duration=duration * (0.5 + rng.random()), name=f"r{k}")
        )
    return runs


@pytest.mark.parametrize("nthread", [1, 2])
def test_randomised_walkers_batched_agree_with_their_scalar_runs(nthread: int) -> None:
    assert_agree(random_runs(nthread, 10, 3.0), nthread=nthread)


def test_unicycle_and_mujoco_walkers_mix_in_one_batch() -> None:
    base = _short(scenarios.get("s-curve"), 2.0)
    runs = [base, dataclasses.replace(base, plant="unicycle"), dataclasses.replace(base, seed=3)]
    assert_agree(runs)


def test_a_walker_that_tips_over_fails_alone_with_the_scalar_error() -> None:
    """A 400 N push spike at 0.5 s tips the walker over (the scalar run fails at 0.58 s); the
    walkers beside it run on, and all three agree with their scalar runs."""
    base = _short(scenarios.get("paper-cooperative"), 2.0)
    spike = scenarios.with_overrides(
        base, ["faults.push.kind=spike", "faults.push.start=0.5", "faults.push.force=400"]
    )
    runs = [base, spike, dataclasses.replace(base, seed=11)]
    outcomes = run_loops([make_loop(s) for s in runs])
    assert isinstance(outcomes[1], RunAborted) and outcomes[1].status == "failed"
    assert "tipped over" in str(outcomes[1].cause)
    with pytest.raises(RunAborted) as scalar:
        simulate(spike)
    assert str(outcomes[1].cause) == str(scalar.value.cause)
    assert isinstance(outcomes[0], RunResult) and isinstance(outcomes[2], RunResult)
    assert_agree(runs)


def test_a_mujoco_warning_in_one_simulation_is_that_walkers_physics_error() -> None:
    """A NaN handle force: the batch gives the scalar plant's PhysicsError (the warning
    counters come back with the state); the other walker steps on, bit-identical."""
    from friwalk_mj.batch.physics import BatchPhysics
    from friwalk_mj.mujoco_plant import MujocoPlant
    from friwalk_mj.plant import HandleForces, PhysicsError, Pose

    def pair() -> list[MujocoPlant]:
        plants = [MujocoPlant(), MujocoPlant()]
        for plant in plants:
            plant.reset(Pose(0.0, 0.0, 0.0))
        return plants

    scalar, batched = pair(), pair()
    physics = BatchPhysics(batched)
    for plants in (scalar, batched):
        plants[0].apply_handle_forces(HandleForces((math.nan, 0.0), (0.0, 0.0)))
        plants[1].apply_handle_forces(HandleForces((20.0, 0.0), (20.0, 0.0)))
    with pytest.raises(PhysicsError) as alone:
        scalar[0].advance(5)
    scalar[1].advance(5)
    errors = physics.advance([0, 1], [5, 5])
    assert list(errors) == [0] and str(errors[0]) == str(alone.value)
    np.testing.assert_array_equal(scalar[1].data.qpos, batched[1].data.qpos)
    # Reset and reloaded (its warning counters zeroed with it), the walker steps again.
    for plants in (scalar, batched):
        plants[0].reset(Pose(0.0, 0.0, 0.0))
        plants[0].apply_handle_forces(HandleForces((20.0, 0.0), (20.0, 0.0)))
    physics.load(0)
    scalar[0].advance(5)
    assert physics.advance([0], [5]) == {}
    np.testing.assert_array_equal(scalar[0].data.qpos, batched[0].data.qpos)


def test_batched_physics_is_bit_identical_to_mj_step() -> None:
    """Walkers with every brake kind, lag, payload, floor and slope, under random pushes,
    brake levels and holds, on 2 threads: the state after every tick equals the scalar
    plant's to the bit (Batch.step is mj_step per simulation)."""
    from friwalk_mj.batch.physics import BatchPhysics
    from friwalk_mj.controllers.brakes import FrictionBrake, ViscousBrake
    from friwalk_mj.mujoco_plant import MujocoPlant
    from friwalk_mj.plant import BrakeCommand, HandleForces, Pose
    from friwalk_mj.walker_spec import WalkerSpec

    kinds = [
        (WalkerSpec(), None),
        (WalkerSpec(floor_friction=0.6), FrictionBrake(torque_max=0.5)),
        (WalkerSpec(slope=0.05), ViscousBrake(b_max=2.0, time_constant=0.03)),
        (WalkerSpec(payload_mass=5.0), None),
        (WalkerSpec(payload_mass=9.0, payload_x=0.1), FrictionBrake(0.8, time_constant=0.02)),
    ]

    def plants() -> list[MujocoPlant]:
        out = [MujocoPlant(walker=w, brake=b) for w, b in kinds]
        for plant in out:
            plant.reset(Pose(0.1, 0.2, 0.3))
        return out

    scalar, batched = plants(), plants()
    physics = BatchPhysics(batched, nthread=2)
    assert len(physics.groups) == 2  # with and without a payload body
    rng = np.random.default_rng(0)
    for tick in range(300):
        for a, b in zip(scalar, batched, strict=True):
            forces = HandleForces((rng.normal(15, 5), rng.normal(0, 2)), (rng.normal(15, 5), 0), 5)
            command = BrakeCommand(rng.uniform(), rng.uniform(), tick % 100 > 80)
            for plant in (a, b):
                plant.apply_handle_forces(forces)
                plant.set_brakes(command)
        for plant in scalar:
            plant.advance(5)
        assert not physics.advance(list(range(len(batched))), [5] * len(batched))
        for a, b in zip(scalar, batched, strict=True):
            assert a.truth() == b.truth()
            np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
            np.testing.assert_array_equal(a.data.qvel, b.data.qvel)


def test_a_user_controller_runs_per_walker_and_its_error_fails_only_its_run(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A controller written against the scalar interface, from a file, runs inside the batch;
    one that raises at t = 0.5 s fails its own run (as alone), the others finish unchanged."""
    import sys

    # The files' modules go into a copy of sys.modules, so that no other test finds them.
    monkeypatch.setattr(sys, "modules", dict(sys.modules))
    good = tmp_path / "good.py"
    good.write_text(
        "def make(context):\n"
        "    class Half:\n"
        "        def step(self, obs):\n"
        "            return (0.5, 0.0) if obs.l > 0 else (0.0, 0.5)\n"
        "    return Half()\n"
    )
    bad = tmp_path / "bad.py"
    bad.write_text(
        "def make(context):\n"
        "    class Bad:\n"
        "        def step(self, obs):\n"
        "            if obs.t > 0.5:\n"
        "                raise ValueError('broken')\n"
        "            return (0.0, 0.0)\n"
        "    return Bad()\n"
    )
    base = _short(scenarios.get("s-curve"), 1.5)
    runs = [
        dataclasses.replace(base, controller=f"{good}:make"),
        dataclasses.replace(base, controller=f"{bad}:make"),
        base,
    ]
    outcomes = run_loops([make_loop(s) for s in runs])
    assert isinstance(outcomes[1], RunAborted) and outcomes[1].status == "failed"
    assert "broken" in str(outcomes[1].cause)
    assert_agree(runs)


def test_should_stop_interrupts_every_walker_as_it_would_each_run_alone() -> None:
    """Asked once per tick: after 57 ticks every walker is interrupted with the partial run
    that a scalar run stopped after 57 ticks has."""
    base = _short(scenarios.get("paper-cooperative"), 2.0)
    runs = [base, dataclasses.replace(base, seed=5, control_period=0.02)]

    def stopper() -> Any:
        asked = [0]

        def should_stop() -> bool:
            asked[0] += 1
            return asked[0] > 57

        return should_stop

    outcomes = run_loops([make_loop(s) for s in runs], should_stop=stopper())
    for scenario, outcome in zip(runs, outcomes, strict=True):
        assert isinstance(outcome, RunAborted) and outcome.status == "interrupted"
        with pytest.raises(RunAborted) as alone:
            simulate(scenario, should_stop=stopper())
        assert alone.value.status == "interrupted"
        assert len(outcome.result.series["t"]) == 57
        assert not differences(alone.value.result, outcome.result)


def _contexts(n: int, params: list[Any]) -> list[Any]:
    from friwalk_mj.controllers.brakes import ViscousBrake
    from friwalk_mj.controllers.interface import ControllerContext
    from friwalk_mj.controllers.path import Path
    from friwalk_mj.controllers.walker import WalkerParams

    return [
        ControllerContext(
            "x",
            Path.from_waypoints([(0.0, 0.0), (5.0, 0.0)], 0.5),
            WalkerParams(r=0.1, d=0.5, b_w=0.1, b_max=0.1, m_body=8.0, J_body=0.9, J_w=0.005),
            ViscousBrake(),
            0.01,
            0.05,
            np.random.default_rng(k),
            params[k],
        )
        for k in range(n)
    ]


def _observations(rng: np.random.Generator, n: int, t: float) -> list[Any]:
    from friwalk_mj.controllers.interface import Observation

    out = []
    for _ in range(n):
        values = rng.normal(0.0, [1.0, 1.0, 2.0, 3.0, 3.0, 5.0, 5.0, 0.4, 0.5, 2.0, 0.6, 2.5])
        obs = Observation(
            t, *values[:9].tolist(), float(values[9]), float(values[10]), float(values[11]),
            0.1, 10.0, 0.2, -0.2, bool(rng.random() < 0.1),
        )  # fmt: skip
        if rng.random() < 0.03:
            obs = obs._replace(l=math.nan)
        if rng.random() < 0.2:
            obs = obs._replace(v=abs(obs.v))  # moving on: the automaton switches
        out.append(obs)
    return out


def test_vectorised_controllers_agree_with_their_scalar_steps() -> None:
    """step_batch of bangbang (each walker its own thresholds) and of none gives, walker by
    walker and tick by tick, the BrakeAction of the scalar step, with the same states after."""
    from friwalk_mj.controllers.bangbang import BangBangController, BangBangParams
    from friwalk_mj.controllers.interface import BatchObservation, Released

    rng = np.random.default_rng(3)
    n = 24
    params = [
        BangBangParams(
            approach_distance=float(rng.uniform(0.3, 1.5)),
            follow_distance=float(rng.uniform(0.05, 0.25)),
            heading_on=float(rng.uniform(0.1, 0.4)),
            heading_off=float(rng.uniform(0.0, 0.09)),
            dwell_time=float(rng.choice([0.01, 0.05, 0.3])),
            brake_level=float(rng.uniform(0.2, 1.0)),
        )
        for _ in range(n)
    ]
    for cls, ps in ((BangBangController, params), (Released, [None] * n)):
        scalar = [cls(c) for c in _contexts(n, ps)]
        vector = [cls(c) for c in _contexts(n, ps)]
        switched = 0
        for tick in range(300):
            observations = _observations(rng, n, 0.01 * tick)
            expected = [c.step(o) for c, o in zip(scalar, observations, strict=True)]
            got = cls.step_batch(vector, BatchObservation.stack(observations)).actions()
            for e, g in zip(expected, got, strict=True):
                assert (e.level_left, e.level_right, e.hold) == (
                    g.level_left,
                    g.level_right,
                    g.hold,
                )
                assert (e.diagnostics or {}).keys() == (g.diagnostics or {}).keys()
                for key, value in (e.diagnostics or {}).items():
                    assert value == g.diagnostics[key] or (
                        math.isnan(value) and math.isnan(g.diagnostics[key])
                    )
            state = [{k: v for k, v in vars(c).items() if k != "context"} for c in scalar]
            assert state == [{k: v for k, v in vars(c).items() if k != "context"} for c in vector]
            switched += sum(e.level_left != 0.0 or e.level_right != 0.0 for e in expected)
        assert cls is Released or switched > 100


def test_a_vectorised_controller_that_raises_falls_back_to_per_walker_steps(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """When a class's step_batch raises, its walkers run their scalar steps one by one: the
    runs are their scalar runs."""
    from friwalk_mj.controllers.bangbang import BangBangController

    calls = [0]

    def broken(cls: Any, controllers: Any, obs: Any) -> Any:
        calls[0] += 1
        raise RuntimeError("vectorised form broken")

    monkeypatch.setattr(BangBangController, "step_batch", classmethod(broken))
    monkeypatch.setattr(BangBangController, "batch_from", 1)
    base = _short(scenarios.get("s-curve"), 1.0)
    runs = [dataclasses.replace(base, controller="bangbang", seed=k) for k in range(3)]
    assert_agree(runs)
    assert calls[0] > 50


def _counting_step_batch(
    monkeypatch: pytest.MonkeyPatch, cls: Any, method: str = "step_batch"
) -> list[int]:
    """Count the walkers of each call of ``cls.step_batch`` (or ``method``) that ran through
    (the form itself unchanged; a call that raised, and fell back to the scalar steps, is not
    counted)."""
    sizes: list[int] = []
    original = getattr(cls, method).__func__

    def counted(klass: Any, objects: Any, inputs: Any) -> Any:
        out = original(klass, objects, inputs)
        sizes.append(len(objects))
        return out

    monkeypatch.setattr(cls, method, classmethod(counted))
    return sizes


def test_the_vectorised_paper_controller_in_the_loop_gives_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold lowered to 1, every registered scenario and randomised walkers on the
    paper controller go through PaperController.step_batch in the loop: the runs are the scalar
    runs to the bit."""
    from friwalk_mj.controllers.guidance import PaperController

    monkeypatch.setattr(PaperController, "batch_from", 1)
    sizes = _counting_step_batch(monkeypatch, PaperController)
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    runs += [dataclasses.replace(r, controller="paper") for r in random_runs(5, 6, 2.0)]
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 15


@pytest.mark.parametrize(("walkers", "vectorised"), [(3, False), (4, True)])
def test_a_class_vectorised_form_runs_from_its_batch_from_walkers(
    monkeypatch: pytest.MonkeyPatch, walkers: int, vectorised: bool
) -> None:
    """Fewer walkers of a class than its batch_from run their scalar steps; as many go in one
    step_batch call; the runs are the scalar runs either way."""
    from friwalk_mj.controllers.guidance import PaperController

    monkeypatch.setattr(PaperController, "batch_from", 4)
    sizes = _counting_step_batch(monkeypatch, PaperController)
    base = dataclasses.replace(_short(scenarios.get("s-curve"), 1.0), plant="unicycle")
    assert_agree([dataclasses.replace(base, seed=k) for k in range(walkers)])
    assert (set(sizes) == {walkers}) if vectorised else sizes == []


@pytest.mark.parametrize("owner", ["controller", "estimator", "person", "sensors", "monitor"])
def test_a_bad_batch_from_fails_the_run_at_its_start(
    monkeypatch: pytest.MonkeyPatch, owner: str
) -> None:
    """The paper controller's, the coupled estimator's, the person's, the sensors' and the
    monitor's classes: a bad batch_from fails the assembly with the class named, not a batched tick
    (the controller's as a scenario error naming the controller too, as its factory's errors)."""
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator
    from friwalk_mj.controllers.guidance import PaperController
    from friwalk_mj.controllers.interface import ControllerError
    from friwalk_mj.onboard import Monitor
    from friwalk_mj.people.person import Person
    from friwalk_mj.sensors import Sensors

    cls: Any = {
        "controller": PaperController,
        "estimator": CoupledEstimator,
        "person": Person,
        "sensors": Sensors,
        "monitor": Monitor,
    }
    cls = cls[owner]
    error = ScenarioError if owner == "controller" else ControllerError
    for bad in (0, 2.5, True, "64"):
        monkeypatch.setattr(cls, "batch_from", bad)
        with pytest.raises(error, match=f"{cls.__name__}.batch_from must be None or"):
            make_loop(scenarios.get("paper-cooperative"))
    monkeypatch.setattr(cls, "batch_from", np.int64(2))  # any integer type
    make_loop(scenarios.get("paper-cooperative"))


def test_a_class_whose_vectorised_form_never_pays_runs_its_scalar_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """bangbang and none state batch_from None: the engine never calls their step_batch."""
    from friwalk_mj.controllers.bangbang import BangBangController
    from friwalk_mj.controllers.interface import Released

    base = dataclasses.replace(_short(scenarios.get("s-curve"), 0.5), plant="unicycle")
    for cls, name in ((BangBangController, "bangbang"), (Released, "none")):
        sizes = _counting_step_batch(monkeypatch, cls)
        assert_agree([dataclasses.replace(base, controller=name, seed=k) for k in range(8)])
        assert sizes == [], name


def test_the_vectorised_coupled_estimator_in_the_loop_gives_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold lowered to 1, every registered scenario and randomised walkers on the
    coupled estimator go through CoupledEstimator.step_batch in the loop (encoder faults, whose
    walkers leave the estimator stage, and holds included): the runs are the scalar runs."""
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator

    monkeypatch.setattr(CoupledEstimator, "batch_from", 1)
    sizes = _counting_step_batch(monkeypatch, CoupledEstimator)
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    runs += [dataclasses.replace(r, estimator="coupled") for r in random_runs(6, 6, 2.0)]
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 15


def test_a_failing_vectorised_estimator_falls_back_to_per_walker_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """When step_batch raises, each walker takes its scalar step: a walker whose estimator
    fails (the second one's, from its 51st step) fails alone, the others run as alone."""
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator

    def broken_batch(cls: Any, estimators: Any, inputs: Any) -> Any:
        raise RuntimeError("vectorised form broken")

    monkeypatch.setattr(CoupledEstimator, "batch_from", 1)
    monkeypatch.setattr(CoupledEstimator, "step_batch", classmethod(broken_batch))
    base = dataclasses.replace(_short(scenarios.get("s-curve"), 1.0), plant="unicycle")
    runs = [dataclasses.replace(base, seed=k) for k in range(3)]
    loops = [make_loop(s) for s in runs]
    estimator = loops[1].onboard.estimator
    scalar_step, calls = estimator.step, [0]

    def failing(inp: Any) -> Any:
        calls[0] += 1
        if calls[0] > 50:
            raise ValueError("estimator broken")
        return scalar_step(inp)

    monkeypatch.setattr(estimator, "step", failing)
    outcomes = run_loops(loops)
    assert isinstance(outcomes[1], RunAborted) and outcomes[1].status == "failed"
    assert "estimator broken" in str(outcomes[1].cause)
    assert len(outcomes[1].result.series["t"]) == 50
    for k in (0, 2):
        outcome = outcomes[k]
        assert isinstance(outcome, RunResult)
        assert not differences(simulate(runs[k]), outcome)


def test_the_vectorised_person_in_the_loop_gives_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold lowered to 1, the batchable people of every registered scenario and
    of randomised walkers go through Person.step_batch in the loop (the engine steps the others
    by their own step): the runs are the scalar runs."""
    from friwalk_mj.people.person import Person

    monkeypatch.setattr(Person, "batch_from", 1)
    sizes = _counting_step_batch(monkeypatch, Person)
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    runs += random_runs(7, 6, 2.0)
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 8


def test_the_vectorised_sensors_in_the_loop_give_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold set to 1, every registered scenario's and randomised walkers'
    sensors are read by Sensors.read_batch in the loop (pose noise, tilted floors and sensor
    faults included): the runs are the scalar runs. With the threshold it states (None), the
    engine never calls it."""
    from friwalk_mj.sensors import Sensors

    base = dataclasses.replace(_short(scenarios.get("s-curve"), 0.5), plant="unicycle")
    sizes = _counting_step_batch(monkeypatch, Sensors, "read_batch")
    assert_agree([dataclasses.replace(base, seed=k) for k in range(4)])
    assert sizes == []
    monkeypatch.setattr(Sensors, "batch_from", 1)
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    noisy = [
        "sensors.pose_noise_xy=0.01", "sensors.pose_noise_theta=0.05",
        "sensors.imu_accel_bias=0.02", "sensors.imu_gyro_bias=0.01",
        "sensors.encoder_noise_deg=0", "sensors.imu_gyro_noise=0",
    ]  # fmt: skip
    runs += [
        scenarios.with_overrides(run, noisy[k % 3 :: 3])
        for k, run in enumerate(random_runs(8, 6, 2.0))
    ]
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 15


def test_the_vectorised_monitor_in_the_loop_gives_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold lowered to 1, every registered scenario's and randomised walkers'
    monitors (encoder bursts, stuck brakes, localisation faults and pose noise among them) go
    through Monitor.step_batch in the loop: the runs are the scalar runs."""
    from friwalk_mj.onboard import Monitor

    monkeypatch.setattr(Monitor, "batch_from", 1)
    sizes = _counting_step_batch(monkeypatch, Monitor)
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    located = [
        [],
        ["faults.localisation.kind=dropout", "faults.localisation.start=0.3",
         "monitor.max_dead_reckoning=0.4", "sensors.pose_noise_xy=0.01"],
        ["faults.localisation.kind=jump", "faults.localisation.start=0.3",
         "faults.localisation.jump_theta=0.3"],
    ]  # fmt: skip
    runs += [
        scenarios.with_overrides(run, located[k % 3])
        for k, run in enumerate(random_runs(9, 6, 2.0))
    ]
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 15


def test_the_vectorised_truths_in_the_loop_give_the_scalar_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With its threshold lowered to 1, every registered scenario's and randomised MuJoCo
    walkers' truths come from the batch's arrays by MujocoPlant.truth_batch (walkers with the
    friction brake or held locks, which read constraint forces, by their own truth): the runs
    are the scalar runs."""
    from friwalk_mj.mujoco_plant import MujocoPlant

    monkeypatch.setattr(MujocoPlant, "batch_from", 1)
    sizes: list[int] = []
    original = MujocoPlant.truth_batch.__func__  # type: ignore[attr-defined]

    def counted(cls: Any, plants: Any, *arrays: Any) -> Any:
        sizes.append(len(plants))
        return original(cls, plants, *arrays)

    monkeypatch.setattr(MujocoPlant, "truth_batch", classmethod(counted))
    runs = [_short(scenarios.get(name), 2.0) for name in scenarios.names()]
    runs += [dataclasses.replace(r, plant="mujoco") for r in random_runs(10, 6, 2.0)]
    assert_agree(runs)
    assert len(sizes) > 100 and max(sizes) >= 15


def test_a_failing_vectorised_truth_falls_back_to_each_plants_own(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Should MujocoPlant.truth_batch raise, each plant's own truth is read: the runs are the
    scalar runs, none fails."""
    from friwalk_mj.mujoco_plant import MujocoPlant

    calls = [0]

    def broken(cls: Any, plants: Any, *arrays: Any) -> Any:
        calls[0] += 1
        raise RuntimeError("vectorised truth broken")

    monkeypatch.setattr(MujocoPlant, "batch_from", 1)
    monkeypatch.setattr(MujocoPlant, "truth_batch", classmethod(broken))
    base = _short(scenarios.get("s-curve"), 1.0)
    assert_agree([dataclasses.replace(base, seed=k) for k in range(3)])
    assert calls[0] > 50


def test_a_vectorised_form_that_returns_too_few_results_fails_its_walkers_only(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A step_batch that drops a result (its states already moved) fails the runs of its
    call with a clear error; the others run on, and every outcome comes back."""
    from friwalk_mj.controllers.guidance import PaperController

    original = PaperController.step_batch.__func__  # type: ignore[attr-defined]

    def one_short(klass: Any, controllers: Any, obs: Any) -> Any:
        action = original(klass, controllers, obs)
        return type(action)(
            action.level_left[:-1],
            action.level_right[:-1],
            action.hold[:-1],
            {k: v[:-1] for k, v in action.diagnostics.items()},
        )

    monkeypatch.setattr(PaperController, "batch_from", 2)
    monkeypatch.setattr(PaperController, "step_batch", classmethod(one_short))
    base = dataclasses.replace(_short(scenarios.get("s-curve"), 0.5), plant="unicycle")
    runs = [dataclasses.replace(base, seed=k) for k in range(2)]
    runs.append(dataclasses.replace(base, controller="bangbang"))
    outcomes = run_loops([make_loop(s) for s in runs])
    for outcome in outcomes[:2]:
        assert isinstance(outcome, RunAborted) and outcome.status == "failed"
        assert "PaperController.step_batch gave 1 results for 2 walkers" in str(outcome.cause)
    assert isinstance(outcomes[2], RunResult)
    assert not differences(simulate(runs[2]), outcomes[2])


def test_an_estimator_that_gives_no_estimate_for_a_reading_fails_its_run(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A valid encoder reading with no estimate is an error (not taken for a dropout), in the
    scalar loop and in the batch alike."""
    base = dataclasses.replace(_short(scenarios.get("s-curve"), 0.5), plant="unicycle")
    for run in (lambda loop: loop.run(), lambda loop: run_loops([loop])[0]):
        loop = make_loop(base)
        monkeypatch.setattr(loop.onboard.estimator, "step", lambda inp: None)
        try:
            outcome = run(loop)
        except RunAborted as aborted:
            outcome = aborted
        assert isinstance(outcome, RunAborted) and outcome.status == "failed"
        assert "the estimator gave no estimate" in str(outcome.cause)
