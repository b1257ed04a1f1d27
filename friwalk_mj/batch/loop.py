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

The tick (person, sensors, faults, on-board computer, the record, completion) is the scalar
loop's, in the same order, so the batched run is the scalar run: ``tests/test_batch.py`` checks
every metric to 1e-9 relative and every per-tick series to 1e-9 absolute on every registered
scenario and on randomised ones (measured: identical to the bit).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

from friwalk_mj.controllers.estimation import TruthSample
from friwalk_mj.controllers.walker import handle_forces_to_wheel_torques
from friwalk_mj.loop import (
    BLOCK_TICKS,
    BlockSink,
    ClosedLoop,
    RunAborted,
    RunResult,
    _Buffer,
)
from friwalk_mj.metrics import MetricsAccumulator
from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import BrakeCommand
from friwalk_mj.records import TickRecord

Outcome = RunResult | BaseException
"""A walker's outcome: its result, or the ``RunAborted`` (or a sink's own error) that a scalar
``ClosedLoop.run`` would have raised."""


class _Walker:
    """One closed loop's state between ticks (what ``ClosedLoop.run`` keeps in its locals)."""

    def __init__(self, loop: ClosedLoop, sinks: Sequence[BlockSink], keep_series: bool) -> None:
        self.loop, self.sinks = loop, sinks
        loop.plant.reset(loop.initial_pose)
        self.n_ticks = math.ceil(loop.duration / loop.dt - 1e-9)
        self.near_end = loop.path.length - 2.0 * loop.goal_tolerance
        self.metrics = MetricsAccumulator(loop.dt, loop.T_d)
        self.buffer = _Buffer(keep_series, self.n_ticks)
        self.s_metric = loop.path.project(loop.initial_pose.x, loop.initial_pose.y)
        self.completion_time: float | None = None
        self.applied = BrakeCommand()
        self.aborted: tuple[str, BaseException] | None = None
        self.ticks = 0
        self.wall = 0.0
        self.done = False

    def flush(self) -> None:
        block = self.buffer.pending()
        self.metrics.add(block)
        for sink in self.sinks:
            sink.log_block(block)

    def tick(self) -> bool:
        """Everything of one tick before the physics; False when the run ends here (completed,
        or out of ticks before this one)."""
        loop = self.loop
        if self.ticks == self.n_ticks:
            return False
        self.ticks += 1
        plant, person, sensors, faults, onboard, path = (
            loop.plant, loop.person, loop.sensors, loop.faults, loop.onboard, loop.path
        )  # fmt: skip
        truth = plant.truth()
        pose = truth.pose
        forces = faults.forces(person.step(truth), truth.t)
        plant.apply_handle_forces(forces)
        tau_h = handle_forces_to_wheel_torques(forces.left, forces.right, plant.params)
        measured, encoder_valid, pose_valid = faults.measurement(sensors.read(truth))
        oracle = TruthSample(truth.wheel_speed_left, truth.wheel_speed_right, *tau_h)
        tick = onboard.step(measured, encoder_valid, pose_valid, oracle)
        applied = self.applied = faults.brakes(tick.command, truth.t)
        plant.set_brakes(applied)

        est, health = tick.estimate, tick.health
        injected = faults.active(truth.t)
        self.s_metric = s_metric = path.project(pose.x, pose.y, self.s_metric)
        p, l, th = path.frenet(pose.x, pose.y, pose.theta, s_metric)
        self.buffer.append(
            TickRecord(
                t=truth.t,
                x=pose.x,
                y=pose.y,
                theta=pose.theta,
                v=truth.v,
                omega=truth.omega,
                wheel_speed_left=truth.wheel_speed_left,
                wheel_speed_right=truth.wheel_speed_right,
                tau_h_left=tau_h[0],
                tau_h_right=tau_h[1],
                tau_b_left=truth.tau_b_left,
                tau_b_right=truth.tau_b_right,
                level_left=applied.level_left,
                level_right=applied.level_right,
                hold=float(applied.hold),
                force_left=forces.left[0],
                force_right=forces.right[0],
                lateral_slip=truth.lateral_slip,
                s=s_metric,
                p=p,
                l=l,
                theta_tilde=th,
                V=0.5 * (l * l + th * th),
                est_wheel_speed_left=est.wheel_speed_left,
                est_wheel_speed_right=est.wheel_speed_right,
                est_tau_h_left=est.tau_h_left,
                est_tau_h_right=est.tau_h_right,
                commanded_left=tick.command.level_left,
                commanded_right=tick.command.level_right,
                applied_left=truth.brake_level_left,
                applied_right=truth.brake_level_right,
                fault_encoder=injected.encoder,
                fault_localisation=injected.localisation,
                fault_brake=injected.brake,
                fault_push=injected.push,
                detected_encoder=health.encoder_fault,
                detected_localisation=health.localisation_fault or health.pose_rejected,
                detected_brake=health.brake_fault,
                detected_push=health.push_spike,
                degraded=health.degraded,
                pose_rejected=health.pose_rejected,
                slip_left=truth.slip_left,
                slip_right=truth.slip_right,
                est_tau_g_left=est.tau_g_left,
                est_tau_g_right=est.tau_g_right,
                est_slip=est.slip,
                est_payload_mass=est.payload_mass,
                est_payload_x=est.payload_x,
                est_slope=est.slope,
            ),
            tick.diagnostics,
        )
        if self.buffer.made - self.buffer.sent >= BLOCK_TICKS:
            self.flush()
        if s_metric >= self.near_end:
            p_end, l_end, _ = path.frenet(pose.x, pose.y, pose.theta, path.length)
            if p_end >= 0.0 and abs(l_end) <= loop.goal_tolerance:
                self.completion_time = truth.t
                return False
        return True

    def finish(self) -> Outcome:
        """The run's outcome, after the last flush (as at the end of ``ClosedLoop.run``)."""
        self.done = True
        outcome: BaseException | None = None
        if self.buffer.made > self.buffer.sent:
            try:
                self.flush()
            except Exception as error:
                if self.aborted is None:
                    outcome = error  # a sink's error of its own
        loop = self.loop
        result = RunResult(
            self.metrics.result(self.completion_time, self.wall, loop.injected),
            self.buffer.series(),
        )
        if outcome is not None:
            return outcome
        if self.aborted is not None:
            status, cause = self.aborted
            aborted = RunAborted(status, cause, result)
            aborted.__cause__ = cause
            return aborted
        return result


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
    batched = [i for i, w in enumerate(walkers) if isinstance(w.loop.plant, MujocoPlant)]
    physics = None
    if batched:
        from friwalk_mj.batch.physics import BatchPhysics

        physics = BatchPhysics([walkers[i].loop.plant for i in batched], nthread)  # type: ignore[misc]
        for k in range(len(batched)):
            physics.load(k)
    slot = {walker: k for k, walker in enumerate(batched)}
    outcomes: list[Outcome | None] = [None] * len(walkers)

    def end(i: int) -> None:
        outcomes[i] = outcome = walkers[i].finish()
        if on_done is not None:
            on_done(i, outcome)

    active = list(range(len(walkers)))
    try:
        while active:
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt("stop requested")
            stepping: list[int] = []
            for i in active:
                w = walkers[i]
                start = time.perf_counter()
                try:
                    going = w.tick()
                except Exception as error:
                    w.aborted, going = ("failed", error), False
                w.wall += time.perf_counter() - start
                if going:
                    stepping.append(i)
                else:
                    end(i)
            start = time.perf_counter()
            errors: dict[int, Exception] = {}
            in_batch = [i for i in stepping if i in slot]
            if physics is not None and in_batch:
                failed = physics.advance(
                    [slot[i] for i in in_batch], [walkers[i].loop.substeps for i in in_batch]
                )
                errors = {batched[k]: error for k, error in failed.items()}
            share = (time.perf_counter() - start) / max(1, len(in_batch))
            for i in in_batch:
                walkers[i].wall += share
            for i in stepping:
                if i in slot:
                    continue
                w = walkers[i]
                start = time.perf_counter()
                try:
                    w.loop.plant.advance(w.loop.substeps)
                except Exception as error:
                    errors[i] = error
                w.wall += time.perf_counter() - start
            for i, failure in errors.items():
                walkers[i].aborted = ("failed", failure)
                end(i)
            active = [i for i in stepping if i not in errors]
    except KeyboardInterrupt as error:
        for i in active:
            if not walkers[i].done:
                walkers[i].aborted = ("interrupted", error)
                end(i)
    return [outcome for outcome in outcomes if outcome is not None]
