"""From a scenario to a running closed loop: the one place where a scenario is built.

:func:`make_loop` puts together the plant, the person, the sensors, the injected faults and the
on-board computer with its controller that a scenario describes; :func:`simulate` runs them. The
random sources are split from the scenario's seed in a fixed way (part of the seeded contract):
``default_rng(seed).spawn(3)`` gives the person's, the walker's and the controller's generators,
and the walker's is split again into the sensors' and the faults'.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from friwalk_mj.controllers.brakes import BrakeModel
from friwalk_mj.controllers.estimation import encoder_speed_resolution, make_estimator
from friwalk_mj.controllers.interface import (
    Controller,
    ControllerContext,
    ControllerError,
    batch_from,
)
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.faults import FaultInjector
from friwalk_mj.loop import BlockSink, ClosedLoop, RunResult
from friwalk_mj.model import ModelError, physics_step, standing_tip_angle, walker_params
from friwalk_mj.onboard import Onboard
from friwalk_mj.people import Person, SampledPerson, sample_person
from friwalk_mj.people.own import OwnPerson, PersonContext, PersonModel
from friwalk_mj.plant import Plant, Pose, substeps
from friwalk_mj.plugins import resolve
from friwalk_mj.scenarios.scenario import Scenario, ScenarioError
from friwalk_mj.sensors import Sensors
from friwalk_mj.walker_spec import WalkerSpec


def brake_model(scenario: Scenario) -> BrakeModel:
    """The scenario's brake on its walker (a viscous brake's b_max from the walker's MJCF)."""
    return scenario.brake.model(walker_params(scenario.walker.nominal).b_max)


def make_plant(scenario: Scenario) -> Plant:
    """A fresh plant for the scenario: its kind, brake and walker. Both kinds describe the
    walker of the scenario's MJCF (the ideal plant reads its parameters and step from it)."""
    brake = brake_model(scenario)
    if scenario.plant == "mujoco":
        from friwalk_mj.mujoco_plant import MujocoPlant

        return MujocoPlant(brake=brake, walker=scenario.walker)
    from friwalk_mj.unicycle import UnicyclePlant

    # A walker that cannot stand on its wheels (its centre of mass outside them) is refused on
    # both plants, though the ideal one would run it (it cannot tip).
    standing_tip_angle(scenario.walker)
    nominal = scenario.walker.nominal
    return UnicyclePlant(
        walker_params(nominal), physics_step(nominal.scene), brake=brake, walker=scenario.walker
    )


def controller_params(scenario: Scenario) -> object:
    """The parameters the scenario gives its controller: ``guidance`` for ``paper``,
    ``bangbang`` for ``bangbang``, the ``controller_params`` mapping for any other."""
    if scenario.controller == "paper":
        return scenario.guidance
    if scenario.controller == "bangbang":
        return scenario.bangbang
    return dict(scenario.controller_params)


def check_scenario(scenario: Scenario) -> None:
    """What can be checked against the walker's MJCF and the controller's code without building
    the run: ScenarioError if it does not fit.

    The controller must import; the walker's scene must compile (its physics step is read from
    it); the control period must be a whole multiple of that step (both plants integrate with
    it). What only building the run shows (the walker with its payload standing on its wheels,
    the controller's factory accepting its context) :func:`make_loop` checks.
    """
    try:
        resolve(scenario.controller)
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    try:
        step = physics_step(scenario.walker.scene)
    except ValueError as error:
        raise ScenarioError(f"walker.model: {error}") from None
    try:
        substeps(scenario.control_period, step)
    except ValueError as error:
        raise ScenarioError(f"control_period: {error}") from None


def _walker_keys(walker: WalkerSpec) -> str:
    """The ``walker.*`` keys ``walker`` sets away from the packaged walker's defaults, as
    ``KEY=VALUE`` (``walker.model`` when it sets none): what a model error comes from."""
    default = WalkerSpec()
    changed = [
        f"walker.{field.name}={getattr(walker, field.name)!r}"
        for field in dataclasses.fields(walker)
        if getattr(walker, field.name) != getattr(default, field.name)
    ]
    return ", ".join(changed) or f"walker.model={walker.model!r}"


def _make_controller(scenario: Scenario, context: ControllerContext) -> Controller:
    """The scenario's controller from its factory; ScenarioError naming the controller when the
    factory refuses ``context`` or raises (its exception is the ``__cause__``), returns what has
    no ``step`` method, or when the controller's class declares a ``batch_from`` that is neither
    None nor an integer."""
    name = scenario.controller
    factory = resolve(name)
    try:
        controller = factory(context)
    except InvalidParameter as error:
        raise ScenarioError(f"controller {name!r}: {error}") from error
    except Exception as error:
        given = (
            f" in controller_params {context.params!r}" if isinstance(context.params, dict) else ""
        )
        raise ScenarioError(
            f"controller {name!r}: its factory raised {type(error).__name__}: {error} (a bug in "
            f"the factory, or a value{given} that it does not accept)"
        ) from error
    if not callable(getattr(controller, "step", None)):
        raise ScenarioError(
            f"controller {name!r}: its factory returned {controller!r}, which has no step(obs) "
            "method; a factory returns the controller object (with step), not the levels"
        )
    try:
        batch_from(controller)  # its class's own declaration, checked before anything runs
    except ControllerError as error:
        raise ScenarioError(f"controller {name!r}: {error}") from error
    return controller


def run_generators(
    seed: int,
) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The person's, the walker's and the controller's generators of a run with ``seed``."""
    person_rng, onboard_rng, controller_rng = np.random.default_rng(seed).spawn(3)
    return person_rng, onboard_rng, controller_rng


def sampled_person(scenario: Scenario, seed: int | None = None) -> SampledPerson | None:
    """The person a run of ``scenario`` with ``seed`` (default: the scenario's) meets when its
    person is drawn from a population (``person.population``): age, sex and parameters, the
    same for every controller; None when the scenario's person is given as it is."""
    seed = scenario.seed if seed is None else seed
    return sample_person(scenario.person, run_generators(seed)[0])


def make_loop(scenario: Scenario, *, plant: Plant | None = None) -> ClosedLoop:
    """The scenario's closed loop, ready to run: everything a run can fail on before its first
    tick fails here (the checks of :func:`check_scenario`, the walker's model and plant, the
    controller from its factory, the estimator, the person).

    Raises:
        ScenarioError: what :func:`check_scenario` refuses; a walker that cannot be built (its
            model does not compile with the scenario's payload, floor and slope, or its centre
            of mass is outside its wheels), naming the ``walker.*`` keys set; a controller whose
            factory refuses its context or raises, or whose class declares a ``batch_from`` that
            is neither None nor an integer, naming the controller.
        InvalidParameter: the estimator or the person refuses its parameters.
        ControllerError: the estimator's, the monitor's, the person's or the sensors' class
            declares a ``batch_from`` that is neither None nor an integer.
    """
    check_scenario(scenario)
    try:
        plant = plant if plant is not None else make_plant(scenario)
        # The on-board computer knows its own frame, not what is in its basket or the floor.
        nominal = walker_params(scenario.walker.nominal)
        brake = brake_model(scenario)
    except ModelError as error:
        raise ScenarioError(f"{_walker_keys(scenario.walker)}: {error}") from error
    dt = scenario.control_period
    path = scenario.path.build()
    person_rng, onboard_rng, controller_rng = run_generators(scenario.seed)
    sensor_rng, fault_rng = onboard_rng.spawn(2)
    x0, y0, theta0 = scenario.initial_pose
    sensors = scenario.sensors
    context = ControllerContext(
        name=scenario.controller,
        path=path,
        walker=nominal,
        brake=brake,
        dt=dt,
        speed_resolution=encoder_speed_resolution(sensors.encoder_resolution, dt),
        rng=controller_rng,
        params=controller_params(scenario),
    )
    controller = _make_controller(scenario, context)
    estimator = make_estimator(scenario.estimator, nominal, dt, sensors.estimator_params(), brake)
    onboard = Onboard(context, estimator, scenario.monitor, controller)
    # The person feels the real walker (payload included), which the plant reports.
    person: PersonModel
    s0, slope = path.project_start(x0, y0), scenario.walker.slope
    if scenario.person.is_own:
        kind = scenario.person.kind
        person = OwnPerson(
            PersonContext(
                kind, path, plant.params, dt, person_rng, s0, slope, scenario.person,
                dict(scenario.person.params),
            )
        )  # fmt: skip
    else:
        person = Person(scenario.person, path, plant.params, dt, person_rng, s0=s0, slope=slope)
    return ClosedLoop(
        plant=plant,
        person=person,
        sensors=Sensors(sensors, sensor_rng, dt, scenario.walker.gravity),
        faults=FaultInjector(scenario.faults, fault_rng, sensors.encoder_resolution),
        onboard=onboard,
        path=path,
        initial_pose=Pose(x0, y0, theta0),
        control_period=dt,
        duration=scenario.duration,
        goal_tolerance=scenario.goal_tolerance,
        T_d=scenario.guidance.T_d,
        injected=scenario.faults.kinds(),
    )


def simulate(
    scenario: Scenario,
    *,
    plant: Plant | None = None,
    sinks: Sequence[BlockSink] = (),
    keep_series: bool = True,
    should_stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Run ``scenario`` to completion or its duration; return its metrics and series.

    Raises:
        InvalidParameter: the run cannot be set up (:func:`make_loop`); nothing was run.
        RunAborted: the run stopped early; its ``result`` has the partial metrics and series.
    """
    loop = make_loop(scenario, plant=plant)
    return loop.run(sinks, keep_series=keep_series, should_stop=should_stop)
