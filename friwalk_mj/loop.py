"""The closed loop: person, sensors, on-board computer and plant, one control period at a time.

Each tick: read the plant's state, let the person push, read the sensors (through the injected
faults), let the on-board computer brake, hold both for one control period while the plant
integrates ``control_period / physics_step`` steps (derived once, refused unless whole).

The on-board computer (``friwalk_mj.onboard``) sees only what a walker measures; the loop owns
the plant, the person, the sensors and the faults that act on the hardware (a stuck brake, a
push spike). Ticks are kept in blocks of :data:`BLOCK_TICKS`: each full block goes to the
metrics and to the sinks (a recording, a Parquet file) as it is made, so a long run's memory is
bounded unless the caller keeps the whole series.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple, Protocol

import numpy as np

from friwalk_mj.controllers.estimation import TruthSample
from friwalk_mj.controllers.interface import Observation, batch_from
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.walker import handle_forces_to_wheel_torques
from friwalk_mj.faults import FaultInjector
from friwalk_mj.metrics import Metrics, MetricsAccumulator
from friwalk_mj.onboard import Onboard
from friwalk_mj.people.own import PersonModel
from friwalk_mj.plant import GroundTruth, HandleForces, Plant, Pose, substeps
from friwalk_mj.records import DIAGNOSTIC_PREFIX, SERIES_KEYS, TickRecord
from friwalk_mj.sensors import Measurement, Sensors

# Ticks per block sent to the metrics and the sinks: 5 s of simulated time, cheap to send
# (columns) and small enough that a run that dies leaves nearly all of its recording behind.
BLOCK_TICKS = 500
# Ticks whose rows are allocated up front when the series is kept: 22 min of 10 ms ticks (52 MB).
PREALLOCATED_TICKS = 2**17

Series = dict[str, np.ndarray]


class RunResult(NamedTuple):
    """A run's metrics and, unless it was not kept, its per-tick series (``SERIES_KEYS`` and
    the controller's diagnostics as ``ctrl_<name>``)."""

    metrics: Metrics
    series: Series


class RunAborted(RuntimeError):
    """A run that stopped early (physics error, interruption); ``result`` holds the partial run.

    ``status`` is ``"failed"`` or ``"interrupted"``; ``cause`` the original exception.
    """

    def __init__(self, status: str, cause: BaseException, result: RunResult) -> None:
        super().__init__(f"run {status} at t = {result.metrics['sim_time_s']:.2f} s: {cause}")
        self.status = status
        self.cause = cause
        self.result = result

    def __reduce__(self) -> tuple[type[RunAborted], tuple[str, BaseException, RunResult]]:
        # Rebuilt from its three arguments in another process (a pool's worker raised it).
        return (type(self), (self.status, self.cause, self.result))


class Sensed(NamedTuple):
    """One tick's readings for the on-board computer (``Onboard.observe``'s arguments): the
    fault-injected measurement, whether the encoders and the localisation gave a reading, and
    the plant's truth for the oracle estimator."""

    measured: Measurement
    encoder_valid: bool
    pose_valid: bool
    oracle: TruthSample


class BlockSink(Protocol):
    """Where the loop sends blocks of consecutive ticks as they are made (a recording)."""

    def log_block(self, block: Mapping[str, np.ndarray]) -> None: ...


class _Buffer:
    """The ticks of a run in a row buffer: the record's fields, then the controller's
    diagnostics (their names fixed by the first tick).

    When the series is kept the buffer is sized for the run's ticks up to
    ``PREALLOCATED_TICKS`` and grown by doubling beyond (a long run's memory grows with what it
    made, not with its duration); else one block is reused.
    """

    def __init__(self, keep: bool, expected_ticks: int) -> None:
        self.keep = keep
        self._capacity = (
            max(BLOCK_TICKS, min(expected_ticks, PREALLOCATED_TICKS)) if keep else BLOCK_TICKS
        )
        self.keys: tuple[str, ...] = SERIES_KEYS
        self._diagnostics: tuple[str, ...] = ()
        self.rows = np.empty((0, len(SERIES_KEYS)))
        self.made = self.sent = 0

    def _start(self, diagnostics: Mapping[str, float]) -> None:
        self._diagnostics = tuple(diagnostics)
        self.keys = SERIES_KEYS + tuple(DIAGNOSTIC_PREFIX + k for k in self._diagnostics)
        self.rows = np.empty((self._capacity, len(self.keys)))

    def append(self, record: TickRecord, diagnostics: Mapping[str, float]) -> None:
        if not len(self.rows):
            self._start(diagnostics)
        if self.made == len(self.rows):
            if not self.keep:
                self.made = self.sent = 0
            else:
                grown = np.empty((2 * len(self.rows), len(self.keys)))
                grown[: self.made] = self.rows
                self.rows = grown
        row = self.rows[self.made]
        n = len(SERIES_KEYS)
        row[:n] = record
        if self._diagnostics:  # the first tick's names (Onboard.command refuses others)
            row[n:] = [diagnostics.get(key, math.nan) for key in self._diagnostics]
        self.made += 1

    def pending(self) -> Series:
        """The ticks made since the last call, as named columns (copies); marks them sent."""
        start, self.sent = self.sent, self.made
        return {key: self.rows[start : self.made, i].copy() for i, key in enumerate(self.keys)}

    def series(self) -> Series:
        """Every tick as named columns (views), or nothing when the series is not kept."""
        if not self.keep:
            return {}
        return {key: self.rows[: self.made, i] for i, key in enumerate(self.keys)}


class ClosedLoop:
    """One run's closed loop, put together from its parts (``friwalk_mj.assembly`` does).

    Args:
        plant: the walker's physics.
        person: who pushes the handles.
        sensors: the walker's sensors.
        faults: the injected faults between the hardware and the on-board computer.
        onboard: the on-board computer.
        path: the path, for completion and the tracking errors.
        initial_pose: where the walker starts, at rest.
        control_period: [s].
        duration: longest simulated time [s].
        goal_tolerance: the path counts as completed when the walker crosses the normal line
            at its end within this lateral distance of the end point [m].
        T_d: the comfort threshold the metrics refer to.
        injected: the injected fault kinds by group, for the metrics' fault report.
    """

    def __init__(
        self,
        *,
        plant: Plant,
        person: PersonModel,
        sensors: Sensors,
        faults: FaultInjector,
        onboard: Onboard,
        path: Path,
        initial_pose: Pose,
        control_period: float,
        duration: float,
        goal_tolerance: float,
        T_d: float,
        injected: Mapping[str, str],
    ) -> None:
        self.plant, self.person, self.sensors = plant, person, sensors
        self.faults, self.onboard, self.path = faults, onboard, path
        self.initial_pose = initial_pose
        self.dt, self.duration, self.goal_tolerance = control_period, duration, goal_tolerance
        self.T_d, self.injected = T_d, dict(injected)
        self.substeps = substeps(control_period, plant.physics_step)
        for part in (person, sensors):  # a bad batch_from fails the run here, not a batched tick
            batch_from(part)

    def start(self, sinks: Sequence[BlockSink] = (), *, keep_series: bool = True) -> LoopRun:
        """A run of this loop from its initial pose, to be made tick by tick (:class:`LoopRun`)."""
        return LoopRun(self, sinks, keep_series)

    def run(
        self,
        sinks: Sequence[BlockSink] = (),
        *,
        keep_series: bool = True,
        should_stop: Callable[[], bool] | None = None,
    ) -> RunResult:
        """Run to completion or ``duration``; return the metrics and (if kept) the series.

        ``sinks`` receive the ticks in blocks of ``BLOCK_TICKS`` as the run goes.
        ``should_stop`` is asked once per tick; True ends the run as interrupted at a tick
        boundary (what a signal handler sets, so that no block is ever half sent).

        Raises:
            RunAborted: the run stopped early (a physics error, a non-finite state, Ctrl-C,
                SIGTERM or ``should_stop``); its ``result`` has the metrics and the series up
                to the last tick made.
        """
        ticks = self.start(sinks, keep_series=keep_series)
        decide, observe, act = self.onboard.decide, ticks.observe, ticks.act
        aborted: tuple[str, BaseException] | None = None
        try:
            while not ticks.done:
                if should_stop is not None and should_stop():
                    raise KeyboardInterrupt("stop requested")
                obs = observe()
                act(obs, decide(obs))
        except KeyboardInterrupt as error:
            aborted = ("interrupted", error)
        except Exception as error:
            aborted = ("failed", error)
        except BaseException:  # SystemExit and the like: send what was made, then go on out
            ticks.close(keep_first_error=True)
            raise
        outcome = ticks.finish(aborted)
        if isinstance(outcome, BaseException):
            raise outcome
        return outcome


class LoopRun:
    """One run of a :class:`ClosedLoop`, made one tick at a time (``ClosedLoop.start``).

    A tick is two halves with the controller between them: :meth:`observe` reads the plant's
    state, lets the person push, reads the sensors (through the faults) and runs the on-board
    estimation and monitor, returning the controller's observation; :meth:`act` takes a
    controller's output for it through the safety monitor to the brakes, records the tick,
    tests completion and integrates one control period. ``ClosedLoop.run`` puts the run's
    controller between them; a learning environment puts its agent's action there
    (``friwalk_mj.envs``). :meth:`close` sends the last ticks, :meth:`result` gives the run's
    metrics and series. ``done`` is True once the path is completed or the duration is reached;
    ``record`` is the last tick's record (the plant's truth), ``completion_time`` [s] or None.
    """

    def __init__(self, loop: ClosedLoop, sinks: Sequence[BlockSink], keep_series: bool) -> None:
        self.loop, self.sinks = loop, tuple(sinks)
        loop.plant.reset(loop.initial_pose)
        path = loop.path
        self._length = path.length
        self._near_end = self._length - 2.0 * loop.goal_tolerance
        self._ticks = self._ticks_left = math.ceil(loop.duration / loop.dt - 1e-9)
        self.done = self._ticks_left <= 0
        self._metrics = MetricsAccumulator(loop.dt, loop.T_d)
        self._buffer = _Buffer(keep_series, self._ticks_left)
        start = loop.initial_pose
        self._s_metric = path.project_start(start.x, start.y)
        # Completion is a crossing of the end's normal line: a walker that starts beyond it
        # (a path shorter than its tolerances, a loop) has to come back short of it first.
        self._short_of_end = path.frenet(start.x, start.y, start.theta, self._length).p < 0.0
        self.completion_time: float | None = None
        self.record: TickRecord | None = None
        self._wall_start = time.perf_counter()

    def observe(self) -> Observation:
        """The first half of the next tick: the controller's observation (:meth:`sense`, then
        the on-board computer's ``observe``)."""
        return self.loop.onboard.observe(*self.sense())

    def sense(self) -> Sensed:
        """The hardware's part of :meth:`observe`: the plant's state read (:meth:`read_truth`),
        the person's push on it applied (:meth:`apply_push`) and the sensors read, through the
        faults (:meth:`sensed`); what the on-board computer gets."""
        self.apply_push(self.loop.person.step(self.read_truth()))
        return self.sensed(self.loop.sensors.read(self._truth))

    def read_truth(self, truth: GroundTruth | None = None) -> GroundTruth:
        """The plant's state at the start of the tick (what the person sees and the tick
        records): its ``truth()``, or ``truth`` when given (a batched engine computes many
        plants' at once), at the tick's time k dt.

        The time is the tick's, k dt, not the plant's clock: that is a sum of k substeps (10 s
        read 9.999999999999831 after 1000 ticks of the ideal plant), which would start a fault
        or a controller's ``obs.t >= 10`` one tick late."""
        if truth is None:
            truth = self.loop.plant.truth()
        self._truth = truth = truth._replace(t=self._time(self._ticks - self._ticks_left))
        return truth

    def _time(self, k: int) -> float:
        """Tick ``k``'s time k dt to the nanosecond (0.35, not the 0.35000000000000003 of
        35 * 0.01; 0.33, not the 0.32999999999999996 of 11 * 0.03), as the metrics give it."""
        return round(k * self.loop.dt, 9)

    def apply_push(self, push: HandleForces) -> None:
        """The person's push ``push`` on the truth of :meth:`read_truth`, through the faults,
        on the handles (a batched engine steps many people before, and many sensors after)."""
        loop = self.loop
        self._forces = forces = loop.faults.forces(push, self._truth.t)
        loop.plant.apply_handle_forces(forces)
        self._tau_h = handle_forces_to_wheel_torques(forces.left, forces.right, loop.plant.params)

    def sensed(self, reading: Measurement) -> Sensed:
        """The rest of :meth:`sense` once the sensors have read the truth of :meth:`read_truth`
        (``reading``): the reading through the faults, and the truth the oracle estimator gets."""
        truth, tau_h = self._truth, self._tau_h
        measured, encoder_valid, pose_valid = self.loop.faults.measurement(reading)
        oracle = TruthSample(truth.wheel_speed_left, truth.wheel_speed_right, *tau_h)
        return Sensed(measured, encoder_valid, pose_valid, oracle)

    def act(self, obs: Observation, out: object, integrate: bool = True) -> None:
        """The second half of the tick :meth:`observe` began: a controller's output ``out`` for
        ``obs`` through the safety monitor to the brakes, the tick recorded, completion tested,
        one control period integrated (unless completed). ``integrate=False`` leaves the period
        to the caller, which then integrates the plant itself unless ``completion_time`` is set
        (a batched engine steps many plants at once: ``friwalk_mj.batch``).

        Raises:
            ControllerError: ``out`` is not a brake command.
            PhysicsError: the simulation broke down.
        """
        loop, buffer, path = self.loop, self._buffer, self.loop.path
        truth, forces, tau_h = self._truth, self._forces, self._tau_h
        tick = loop.onboard.command(obs, out)
        applied = loop.faults.brakes(tick.command, truth.t)
        loop.plant.set_brakes(applied)

        pose = truth.pose
        est, health = tick.estimate, tick.health
        injected = loop.faults.active(truth.t)
        self._s_metric = s_metric = path.project(pose.x, pose.y, self._s_metric)
        p, l, th = path.frenet(pose.x, pose.y, pose.theta, s_metric)
        self.record = record = TickRecord(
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
            V=0.5 * (p * p + l * l + th * th),  # p is 0 but beyond an end of the path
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
            wheel_angle_left=truth.wheel_angle_left,
            wheel_angle_right=truth.wheel_angle_right,
            caster_swivel_left=truth.caster_swivel_left,
            caster_swivel_right=truth.caster_swivel_right,
            rear_load_left=truth.rear_load_left,
            rear_load_right=truth.rear_load_right,
        )
        buffer.append(record, tick.diagnostics)
        if buffer.made - buffer.sent >= BLOCK_TICKS:
            self._flush()
        self._ticks_left -= 1
        # Completion can only happen with the closest path point near the end: test there.
        if s_metric >= self._near_end:
            p_end, l_end, _ = path.frenet(pose.x, pose.y, pose.theta, self._length)
            if p_end < 0.0:
                self._short_of_end = True
            elif self._short_of_end:  # the tick it crosses: within the tolerance, or a miss
                self._short_of_end = False  # (another try only after coming back short of it)
                if (
                    abs(l_end) <= loop.goal_tolerance
                    and s_metric >= self._length - loop.goal_tolerance  # walked, not drifted
                ):
                    self.completion_time = truth.t
                    self.done = True
                    return
        if integrate:
            loop.plant.advance(loop.substeps)
        self.done = self._ticks_left <= 0

    def _flush(self) -> None:
        block = self._buffer.pending()
        self._metrics.add(block)
        for sink in self.sinks:
            sink.log_block(block)

    def close(self, keep_first_error: bool = False) -> None:
        """Send the ticks not sent yet to the metrics and the sinks. ``keep_first_error``: the
        run already failed, so a sink's error now is not raised (the run's first error is what
        counts)."""
        if self._buffer.made > self._buffer.sent:
            try:
                self._flush()
            except Exception:
                if not keep_first_error:
                    raise

    def finish(
        self, aborted: tuple[str, BaseException] | None = None, wall_time_s: float | None = None
    ) -> RunResult | BaseException:
        """:meth:`close`, then the run's outcome: its :meth:`result`; with ``aborted`` (status,
        cause: the run stopped early) the ``RunAborted`` carrying the partial result; or the
        error a sink raised at the last flush of a run that had not failed."""
        try:
            self.close(keep_first_error=aborted is not None)
        except Exception as sink_error:
            return sink_error
        result = self.result(wall_time_s)
        if aborted is None:
            return result
        status, cause = aborted
        stopped = RunAborted(status, cause, result)
        stopped.__cause__ = cause
        return stopped

    def result(self, wall_time_s: float | None = None) -> RunResult:
        """The run's metrics and (if kept) series so far; call :meth:`close` first.
        ``wall_time_s``: the run's own share of the wall time (default: all since the start)."""
        wall_time = time.perf_counter() - self._wall_start if wall_time_s is None else wall_time_s
        return RunResult(
            self._metrics.result(self.completion_time, wall_time, self.loop.injected),
            self._buffer.series(),
        )
