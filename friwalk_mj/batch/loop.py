"""Many closed loops in lockstep: one batched physics step per control tick for all walkers.

Each walker is a :class:`~friwalk_mj.loop.ClosedLoop` as ``assembly.make_loop`` builds it, and
runs the tick of ``ClosedLoop.run`` on its own pieces (person, sensors, faults, on-board
computer, metrics, sinks: the scalar objects, unchanged); the MuJoCo walkers' physics of the
tick is one call of :class:`~friwalk_mj.batch.physics.BatchPhysics` for all of them (other
plants advance on their own). Walkers may differ in everything a scenario sets, control period
and duration included: each advances its own substeps per tick and stops at its own end.

A walker that completes its path, reaches its duration or fails stops costing time; its outcome
is handed to ``on_done`` at once (the sweep writes its files then). One walker's error (physics,
controller, a sink) is that run's failure only, as ``ClosedLoop.run`` would report it alone:
``RunAborted("failed", ...)`` with the partial result. ``should_stop`` and Ctrl-C interrupt
every walker still running (``RunAborted("interrupted", ...)``).

The tick is the scalar loop's own code in stages, each over all walkers still running
(:func:`_observe`, :func:`_decide`, the command, the physics): the plants' truths
(``PlantSet.truths``: the MuJoCo walkers' from the batch's arrays by
``MujocoPlant.truth_batch``), handed to ``LoopRun.read_truth``; the people (:func:`_push`); the push through the faults
onto the handles (``LoopRun.apply_push``), per walker; the sensors (:func:`_read`); the
reading through the faults (``LoopRun.sensed``) and the estimator's input, per walker; the
estimators (:func:`_estimate`); the monitor's evidence (``Onboard.monitor_inputs``), per
walker; the monitors (:func:`_monitor`); the controller's view (``Onboard.observe_health``),
per walker; the controllers
(:func:`_decide`); the command, record and completion (``LoopRun.act(..., integrate=False)``,
per walker); the physics (one batched call). The people, the sensors, the estimators, the
monitors and the controllers go by class (:func:`_grouped`): a class with the vectorised form ``step_batch``
(``controllers.interface.BatchController``, ``CoupledEstimator.step_batch``,
``Person.step_batch``, ``Monitor.step_batch``; the sensors' is ``Sensors.read_batch``) in one call for its walkers
when they are at least its ``batch_from``; every other one, a user's scalar controller say, by
its own ``step`` (``read``) per walker. The integration is all that is taken out of the scalar tick, so the batched run is the
scalar run: ``tests/test_batch.py`` checks every metric to 1e-9 relative and every per-tick
series to 1e-9 absolute on every registered
scenario and on randomised ones (measured: identical to the bit).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from friwalk_mj.batch.physics import PlantSet
from friwalk_mj.controllers.estimation import EstimatorInput
from friwalk_mj.controllers.interface import (
    BatchAction,
    BatchObservation,
    Observation,
    batch_from,
    batch_step,
)
from friwalk_mj.controllers.monitor import MonitorInputs
from friwalk_mj.loop import (
    BlockSink,
    ClosedLoop,
    RunResult,
    Sensed,
)
from friwalk_mj.plant import GroundTruth

BatchStep = Callable[[Sequence[Any], BatchObservation], BatchAction]
Outcome = RunResult | BaseException
"""A walker's outcome: its result, or the ``RunAborted`` (or a sink's own error) that a scalar
``ClosedLoop.run`` would have raised."""


class _Walker:
    """One closed loop's run (:class:`~friwalk_mj.loop.LoopRun`) and its bookkeeping in the
    batch: its own wall time and how it ended."""

    def __init__(self, loop: ClosedLoop, sinks: Sequence[BlockSink], keep_series: bool) -> None:
        self.loop = loop
        self.run = loop.start(sinks, keep_series=keep_series)
        self.aborted: tuple[str, BaseException] | None = None
        self.wall = 0.0

    def finish(self) -> Outcome:
        """The run's outcome, after the last flush (as at the end of ``ClosedLoop.run``)."""
        return self.run.finish(self.aborted, self.wall)


def _grouped(
    walkers: Sequence[_Walker],
    members: Sequence[tuple[int, Any]],
    owner: Callable[[_Walker], object],
    scalar: Callable[[_Walker, Any], object],
    vectorised: Callable[[Callable[..., Any], list[Any], list[Any]], Sequence[object]],
    method: str = "step_batch",
) -> dict[int, object]:
    """A stage of the tick over ``members`` (walker index, input): each walker's output, or
    the exception its ``scalar`` step raised. The objects (``owner`` of each walker: its
    person, its estimator, its controller) of a class with the vectorised form ``step_batch`` go in one
    ``vectorised(step_batch, objects, inputs)`` call per class when they are at least the
    class's ``batch_from``; should that call raise (leaving every state as it was), those
    walkers take their ``scalar`` steps one by one, so that the walker whose step fails fails
    alone; should it return a result too few or too many (its states moved, whose result is
    lost), each of its walkers fails with that error. ``method``: the vectorised form's name
    (the sensors': ``read_batch``). Each walker's wall time gets its share
    of the calls it was in."""
    outs: dict[int, object] = {}
    groups: dict[Callable[..., Any] | None, list[tuple[int, Any]]] = {}
    for i, payload in members:
        groups.setdefault(batch_step(owner(walkers[i]), method), []).append((i, payload))
    for batched, group in groups.items():
        objects = [owner(walkers[i]) for i, _ in group]
        fewest = None if batched is None else batch_from(objects[0])
        results: Sequence[object] | None = None
        if batched is not None and fewest is not None and len(group) >= fewest:
            start = time.perf_counter()
            try:
                results = vectorised(batched, objects, [payload for _, payload in group])
                if len(results) != len(group):  # states moved, results lost: these runs fail
                    broken = RuntimeError(
                        f"{type(objects[0]).__name__}.{method} gave {len(results)} results "
                        f"for {len(group)} walkers"
                    )
                    results = [broken] * len(group)
            except Exception:
                results = None
            share = (time.perf_counter() - start) / len(group)
            for i, _ in group:
                walkers[i].wall += share
        if results is not None:
            outs.update(zip((i for i, _ in group), results, strict=True))
        else:  # no vectorised form, too few walkers for it to pay, or it raised
            for i, payload in group:
                outs[i] = _scalar(walkers[i], scalar, payload)
    return outs


def _spend(walker: _Walker, seconds: float) -> None:
    walker.wall += seconds


def _scalar(walker: _Walker, step: Callable[[_Walker, Any], object], payload: Any) -> object:
    start = time.perf_counter()
    try:
        out = step(walker, payload)
    except Exception as error:
        out = error
    walker.wall += time.perf_counter() - start
    return out


def _decide(
    walkers: Sequence[_Walker], observed: Sequence[tuple[int, Observation]]
) -> dict[int, object]:
    """The controller stage (:func:`_grouped`): each observed walker's controller output, or
    the exception its ``Onboard.decide`` raises."""

    def vectorised(step: BatchStep, controllers: list[Any], obs: list[Any]) -> list[object]:
        return list(step(controllers, BatchObservation.stack(obs)).actions())

    return _grouped(
        walkers,
        observed,
        lambda w: w.loop.onboard.controller,
        lambda w, obs: w.loop.onboard.decide(obs),
        vectorised,
    )


def _by_class(
    walkers: Sequence[_Walker],
    members: Sequence[tuple[int, Any]],
    owner: Callable[[_Walker], Any],
    scalar: str,
    vectorised: str = "step_batch",
) -> dict[int, object]:
    """A stage of objects stepped on one input each (:func:`_grouped`): each member walker's
    ``owner``'s ``scalar`` method on its input, or a class's ``vectorised`` classmethod on all
    its objects and inputs at once; each output, or the exception the scalar step raises."""
    return _grouped(
        walkers,
        members,
        owner,
        lambda w, payload: getattr(owner(w), scalar)(payload),
        lambda step, objects, inputs: step(objects, inputs),
        method=vectorised,
    )


def _push(
    walkers: Sequence[_Walker], truths: Sequence[tuple[int, GroundTruth]]
) -> dict[int, object]:
    """The person stage: each walker's person's handle forces on its truth."""
    return _by_class(walkers, truths, lambda w: w.loop.person, "step")


def _read(
    walkers: Sequence[_Walker], truths: Sequence[tuple[int, GroundTruth]]
) -> dict[int, object]:
    """The sensor stage: each walker's sensors' reading of its truth (``Sensors.read_batch``)."""
    return _by_class(walkers, truths, lambda w: w.loop.sensors, "read", "read_batch")


def _estimate(
    walkers: Sequence[_Walker], inputs: Sequence[tuple[int, EstimatorInput]]
) -> dict[int, object]:
    """The estimator stage: each walker's estimate."""
    return _by_class(walkers, inputs, lambda w: w.loop.onboard.estimator, "step")


def _monitor(
    walkers: Sequence[_Walker], evidence: Sequence[tuple[int, MonitorInputs]]
) -> dict[int, object]:
    """The monitor stage: each walker's health on its evidence."""
    return _by_class(walkers, evidence, lambda w: w.loop.onboard.monitor, "step")


def _observe(
    walkers: Sequence[_Walker], active: Sequence[int], plants: PlantSet
) -> list[tuple[int, Observation]]:
    """The observation stage of the walkers ``active``: the truths (``plants.truths``), the people
    (:func:`_push`), the push through the faults per walker (``LoopRun.apply_push``), the
    sensors (:func:`_read`), the reading through the faults (``LoopRun.sensed``) and the
    estimator's input per walker, the estimators (:func:`_estimate`), the monitor's evidence
    per walker (``Onboard.monitor_inputs``), the monitors (:func:`_monitor`), the controller's
    view per walker (``Onboard.observe_health``). Those that fail are marked so (``aborted``)
    and left out."""
    found = plants.truths(active, spent=lambda i, seconds: _spend(walkers[i], seconds))
    truths: list[tuple[int, GroundTruth]] = []
    for i in active:
        w, truth = walkers[i], found[i]
        if isinstance(truth, Exception):
            w.aborted = ("failed", truth)
            continue
        start = time.perf_counter()
        truths.append((i, w.run.read_truth(truth)))
        w.wall += time.perf_counter() - start
    pushes = _push(walkers, truths)
    pushed: list[tuple[int, GroundTruth]] = []
    for i, truth in truths:
        w, push = walkers[i], pushes[i]
        if isinstance(push, Exception):
            w.aborted = ("failed", push)
            continue
        start = time.perf_counter()
        try:
            w.run.apply_push(push)  # type: ignore[arg-type]
            pushed.append((i, truth))
        except Exception as error:
            w.aborted = ("failed", error)
        w.wall += time.perf_counter() - start
    readings = _read(walkers, pushed)
    sensed: list[tuple[int, Sensed]] = []
    inputs: list[tuple[int, EstimatorInput]] = []
    for i, _ in pushed:
        w, measurement = walkers[i], readings[i]
        if isinstance(measurement, Exception):
            w.aborted = ("failed", measurement)
            continue
        start = time.perf_counter()
        try:
            reading = w.run.sensed(measurement)  # type: ignore[arg-type]
            inp = w.loop.onboard.estimator_input(
                reading.measured, reading.encoder_valid, reading.oracle
            )
            sensed.append((i, reading))
            if inp is not None:
                inputs.append((i, inp))
        except Exception as error:
            w.aborted = ("failed", error)
        w.wall += time.perf_counter() - start
    estimates = _estimate(walkers, inputs)
    evidence: list[tuple[int, MonitorInputs]] = []
    for i, reading in sensed:
        w = walkers[i]
        estimate: Any = estimates.get(i)  # an Estimate, None (no reading) or the step's error
        if isinstance(estimate, Exception):
            w.aborted = ("failed", estimate)
            continue
        start = time.perf_counter()
        measured, encoder_valid, pose_valid, _ = reading
        try:
            evidence.append(
                (i, w.loop.onboard.monitor_inputs(measured, encoder_valid, pose_valid, estimate))
            )
        except Exception as error:
            w.aborted = ("failed", error)
        w.wall += time.perf_counter() - start
    healths = _monitor(walkers, evidence)
    measurements = {i: reading.measured for i, reading in sensed}
    observed: list[tuple[int, Observation]] = []
    for i, _ in evidence:
        w, health = walkers[i], healths[i]
        if isinstance(health, Exception):
            w.aborted = ("failed", health)
            continue
        start = time.perf_counter()
        try:
            observed.append((i, w.loop.onboard.observe_health(measurements[i], health)))  # type: ignore[arg-type]
        except Exception as error:
            w.aborted = ("failed", error)
        w.wall += time.perf_counter() - start
    return observed


def run_loops(
    loops: Sequence[ClosedLoop],
    sinks: Sequence[Sequence[BlockSink]] | None = None,
    *,
    keep_series: bool = True,
    should_stop: Callable[[], bool] | None = None,
    nthread: int = 1,
    on_done: Callable[[int, Outcome], None] | None = None,
) -> list[Outcome]:
    """Run ``loops`` in lockstep to their ends; return each one's outcome, in order.

    Args:
        loops: the closed loops (each used once).
        sinks: each loop's block sinks (default none).
        keep_series: keep every walker's per-tick series in memory.
        should_stop: asked once per tick; True interrupts every walker still running.
        nthread: MuJoCo threads that step the batch.
        on_done: called with (index, outcome) as each walker ends, in the order they end.

    A walker's wall time (``wall_time_s``) is the time of its own ticks plus its share of the
    batched physics steps it took part in.
    """
    sinks = sinks if sinks is not None else [()] * len(loops)
    walkers = [_Walker(loop, s, keep_series) for loop, s in zip(loops, sinks, strict=True)]
    plants = PlantSet([w.loop.plant for w in walkers], nthread)
    outcomes: list[Outcome | None] = [None] * len(walkers)

    def add_wall(i: int, seconds: float) -> None:
        walkers[i].wall += seconds

    def end(i: int) -> None:
        outcomes[i] = outcome = walkers[i].finish()
        if on_done is not None:
            on_done(i, outcome)

    active = list(range(len(walkers)))
    try:
        while active:
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt("stop requested")
            for i in active:
                if walkers[i].run.done:
                    end(i)
            observed = _observe(walkers, [i for i in active if outcomes[i] is None], plants)
            for i in active:
                if outcomes[i] is None and walkers[i].aborted is not None:
                    end(i)
            outs = _decide(walkers, observed)
            stepping: list[int] = []
            for i, obs in observed:
                w, out = walkers[i], outs[i]
                start = time.perf_counter()
                if isinstance(out, Exception):
                    w.aborted, going = ("failed", out), False
                else:
                    try:
                        w.run.act(obs, out, integrate=False)
                        going = w.run.completion_time is None
                    except Exception as error:
                        w.aborted, going = ("failed", error), False
                w.wall += time.perf_counter() - start
                if going:
                    stepping.append(i)
                else:
                    end(i)
            errors = plants.advance(
                stepping, [walkers[i].loop.substeps for i in stepping], spent=add_wall
            )
            for i, failure in errors.items():
                walkers[i].aborted = ("failed", failure)
                end(i)
            active = [i for i in stepping if i not in errors]
    except KeyboardInterrupt as error:
        for i in active:
            if outcomes[i] is None:
                walkers[i].aborted = ("interrupted", error)
                end(i)
    return [outcome for outcome in outcomes if outcome is not None]
