"""The batched engine (``friwalk_mj.batch``) against bare batched physics and the per-run sweep.

- Loop vs bare, at N = 1, 8, 32, 128 walkers and 1 and 2 MuJoCo threads: N closed loops of
  paper-cooperative (seeds 0..N-1; MuJoCo, guidance, the coupled estimator, the monitor and the
  metrics; no recording, no series kept) run by ``batch.loop.run_loops``, against a bare
  ``mujoco.batch.Batch`` of the same model and N, reset to the ``home`` keyframe and stepped
  ``nstep`` = substeps per call for the same number of ticks (no inputs: the walkers stand, the
  contacts stay active). Each figure is simulated seconds per wall second over all walkers;
  the ratio is taken side by side (bare, then loop, in one round). Judged: N = 32, 1 thread,
  >= 0.7. The walker-ticks per N are fixed (fewer ticks at larger N) so that every N costs
  about the same.
- The 2 x 3 x 10 sweep of docs/sweep.md on one worker, batched (``--batch 16``: jobs of 15
  runs, the engine's at least 4 jobs per worker) against one run at a time (``--batch 1``, the
  per-run engine), in fresh folders, one after the other. Judged >= 3x.
- Physics glue: ``BatchPhysics.advance`` less the time inside ``Batch.step``, per walker-tick
  at N = 32, as it is (state, xmat and sensordata from bound arrays) and with every walker's
  whole ``MjData`` brought back (what reading the contacts for the rear loads cost), side by side.
- Memory per walker: resident memory added by N = 32 assembled loops and their batch, per walker.
- Paper controller per walker-tick at N = 8, 32, 128: N paper-cooperative controllers stepped
  one by one (``step``) against the vectorised ``step_batch`` with what the engine pays around
  it (``BatchObservation.stack`` and ``BatchAction.actions``), on the same observations of
  walkers moving along the path near it, side by side on twin controllers.

- The tick's pieces at N = 32 (what remains between the loop and bare physics, without
  cProfile's distortion): inclusive wall time per walker-tick of each piece of the batched tick,
  timed by wrapping its method with a clock for one run of ``run_loops`` (about 0.1 us per
  wrapped call, included), against the same run's wall time per walker-tick.
- The controller, estimator, person, sensor, monitor and truth stages inside the loop at
  N = 8, 32, 128 (the same clock): the scalar steps against one vectorised call
  (``step_batch``; the sensors' ``read_batch``, the MuJoCo plants' ``truth_batch``), the
  class's ``batch_from`` set above and below N, where the physics between two calls leaves the
  caches cold: what each class's ``batch_from`` rests on.

``python -m friwalk_mj.benchmarks.bench_batch --profile`` prints the cProfile of a batched loop
at N = 32.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from collections.abc import Callable
from typing import Any

from friwalk_mj.benchmarks import Result, bench_main, gc_paused, judged, report, status_mb

SCENARIO = "paper-cooperative"
SIZES = (1, 8, 32, 128)
QUICK_SIZES = (1, 8)
THREADS = (1, 2)
WALKER_TICKS = 6400  # per figure: N walkers x ticks
QUICK_WALKER_TICKS = 800
TARGET_RATIO = 0.7
TARGET_SWEEP = 3.0
SWEEP_GRID = (("guidance.T_d", ("0.02", "0.5")), ("person.gains.v_d", ("0.4", "0.6", "0.8")))


def _scenarios(n: int, ticks: int) -> list[Any]:
    from friwalk_mj import scenarios

    base = scenarios.get(SCENARIO)
    base = dataclasses.replace(base, duration=ticks * base.control_period)
    return [dataclasses.replace(base, seed=seed) for seed in range(n)]


def batched_loop(n: int, ticks: int, nthread: int) -> tuple[float, float]:
    """(wall [s], simulated walker-seconds) of ``run_loops`` over ``n`` loops (assembly
    excluded)."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.loop import run_loops
    from friwalk_mj.loop import RunResult

    loops = [make_loop(s) for s in _scenarios(n, ticks)]
    with gc_paused():
        start = time.perf_counter()
        outcomes = run_loops(loops, keep_series=False, nthread=nthread)
        wall = time.perf_counter() - start
    simulated = 0.0
    for outcome in outcomes:
        if not isinstance(outcome, RunResult):
            raise RuntimeError(f"a benchmark walker did not finish: {outcome}")
        simulated += float(outcome.metrics["sim_time_s"])
    return wall, simulated


def bare_batch(n: int, ticks: int, nthread: int) -> tuple[float, float]:
    """(wall [s], simulated walker-seconds) of a bare Batch of the walker's model."""
    import mujoco
    import mujoco.batch as mjbatch

    from friwalk_mj import model as names
    from friwalk_mj.model import load_model, physics_step
    from friwalk_mj.plant import substeps

    scenario = _scenarios(1, ticks)[0]
    model = load_model(scenario.walker.scene, scenario.walker)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET  # as MujocoPlant does
    n_sub = substeps(scenario.control_period, physics_step(scenario.walker.scene))
    batch = mjbatch.Batch(model, n, nthread=nthread, persistent=True)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, names.HOME_KEYFRAME)
    batch.reset(keyframe=key)
    with gc_paused():
        start = time.perf_counter()
        for _ in range(ticks):
            batch.step(nstep=n_sub)
        wall = time.perf_counter() - start
    return wall, n * ticks * scenario.control_period


def physics_glue(n: int, ticks: int, whole_data: bool) -> float:
    """The batched physics' glue per walker-tick [us]: ``BatchPhysics.advance`` less the time
    inside ``Batch.step``, for ``n`` paper-cooperative walkers pushed with 20 N per handle and
    braked at level 0.3 (viscous brake, locks off). ``whole_data``: bring every walker's whole
    ``MjData`` back as when the truth read the contacts (before the rear-load touch sensors),
    for the before/after figure."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.physics import BatchPhysics
    from friwalk_mj.mujoco_plant import MujocoPlant
    from friwalk_mj.plant import BrakeCommand, HandleForces

    loops = [make_loop(s) for s in _scenarios(n, ticks)]
    plants = [loop.plant for loop in loops]
    for plant in plants:
        if not isinstance(plant, MujocoPlant):
            raise RuntimeError("the glue benchmark needs MuJoCo walkers")
        plant.set_brakes(BrakeCommand(0.3, 0.3))
        plant.apply_handle_forces(HandleForces((20.0, 0.0), (20.0, 0.0)))
    physics = BatchPhysics(plants)  # type: ignore[arg-type]
    inside = [0.0]
    for group in physics.groups:
        step = group.batch.step

        def timed(*args: Any, _step: Any = step, **kwargs: Any) -> None:
            start = time.perf_counter()
            _step(*args, **kwargs)
            inside[0] += time.perf_counter() - start

        group.batch.step = timed
    original = MujocoPlant.reads_constraints
    walkers, n_steps = list(range(n)), [loops[0].substeps] * n
    try:
        if whole_data:
            MujocoPlant.reads_constraints = property(lambda self: True)  # type: ignore[assignment,method-assign]
        with gc_paused():
            start = time.perf_counter()
            for _ in range(ticks):
                if physics.advance(walkers, n_steps):
                    raise RuntimeError("a glue benchmark walker failed")
            wall = time.perf_counter() - start
    finally:
        MujocoPlant.reads_constraints = original  # type: ignore[method-assign]
    return (wall - inside[0]) / (n * ticks) * 1e6


def physics_inside(n: int, ticks: int) -> tuple[float, float, float]:
    """``Batch.step``'s own time per walker-tick [us] for ``n`` paper-cooperative walkers:
    inside the batched loop; replaying the loop's inputs (brake controls, handle wrench, locks)
    on fresh walkers with nothing between the steps (the same physics: the final states are
    checked equal to the bit); and at rest (:func:`bare_batch`). Loop less replay is what the
    loop's own work between the steps costs the physics (its caches); replay less rest, what
    the walk's motion and contacts cost it."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch import physics as batch_physics
    from friwalk_mj.batch.loop import run_loops

    calls: list[tuple[list[int], int, dict[str, Any]]] = []
    groups: list[Any] = []
    inside = [0.0]
    made = batch_physics._Group.__init__

    def capturing(self: Any, *args: Any, **kwargs: Any) -> None:
        made(self, *args, **kwargs)
        groups.append(self)
        step = self.batch.step

        def timed(rows: list[int], nstep: int, _step: Any = step, group: Any = self) -> None:
            inputs = {name: values[rows].copy() for name, values in group.inputs}
            calls.append((list(rows), nstep, inputs))
            start = time.perf_counter()
            _step(rows, nstep=nstep)
            inside[0] += time.perf_counter() - start

        self.batch.step = timed

    batch_physics._Group.__init__ = capturing  # type: ignore[method-assign]
    try:
        with gc_paused():
            run_loops([make_loop(s) for s in _scenarios(n, ticks)], keep_series=False)
    finally:
        batch_physics._Group.__init__ = made  # type: ignore[method-assign]
    if len(groups) != 1:
        raise RuntimeError("the physics benchmark needs walkers of one layout")
    walker_ticks = sum(len(rows) for rows, _, _ in calls)
    fresh = [make_loop(s) for s in _scenarios(n, ticks)]
    for loop in fresh:
        loop.plant.reset(loop.initial_pose)
    replay = batch_physics.BatchPhysics([loop.plant for loop in fresh]).groups[0]  # type: ignore[misc]
    binds = dict(replay.inputs)
    spent = 0.0
    with gc_paused():
        for rows, nstep, inputs in calls:
            for name, values in inputs.items():
                binds[name][rows] = values
            replay.batch.set_models(replay.models)
            start = time.perf_counter()
            replay.batch.step(rows, nstep=nstep)
            spent += time.perf_counter() - start
    for name in ("qpos", "qvel"):
        if not (replay.state[name] == groups[0].state[name]).all():
            raise RuntimeError(f"the replay did not give the loop's {name}: not the same physics")
    rest_wall, _ = bare_batch(n, ticks, 1)
    return (
        inside[0] / walker_ticks * 1e6,
        spent / walker_ticks * 1e6,
        rest_wall / (n * ticks) * 1e6,
    )


PAPER_SIZES = (8, 32, 128)


def _paper_observations(paths: list[Any], ticks: int, seed: int = 0) -> list[list[Any]]:
    """Per tick, N observations of walkers at about 0.6 m/s near their paths (a few cm and
    degrees off, wheel speeds and torques with noise of an estimate's size)."""
    import numpy as np

    from friwalk_mj.controllers.interface import Observation

    rng = np.random.default_rng(seed)
    out = []
    for tick in range(ticks):
        t = 0.01 * tick
        row = []
        for path in paths:
            s = min(0.5 + 0.6 * t, path.length)
            x, y = path.point(s)
            l, dh = rng.normal(0.0, (0.05, 0.05))
            h = path.heading(s)
            x, y = x - l * math.sin(h), y + l * math.cos(h)
            w_l, w_r = rng.normal(6.0, 0.5, 2)
            tau_l, tau_r = rng.normal(0.5, 0.2, 2)
            row.append(Observation(t, x, y, h + dh, w_l, w_r, tau_l, tau_r, 0.6, 0.0, s, l, dh,
                                   path.curvature(s), path.length))  # fmt: skip
        out.append(row)
    return out


def paper_controller(n: int, ticks: int) -> tuple[float, float]:
    """(scalar, vectorised) paper controller per walker-tick [us] for ``n`` paper-cooperative
    controllers over ``ticks`` ticks; the vectorised figure includes ``BatchObservation.stack``
    and ``BatchAction.actions``."""
    import copy

    from friwalk_mj.assembly import make_loop
    from friwalk_mj.controllers.guidance import PaperController
    from friwalk_mj.controllers.interface import BatchObservation

    loops = [make_loop(s) for s in _scenarios(n, ticks)]
    scalar = [
        c for c in (loop.onboard.controller for loop in loops) if isinstance(c, PaperController)
    ]
    if len(scalar) != n:
        raise RuntimeError("the paper controller benchmark needs paper controllers")
    vector = [copy.deepcopy(c) for c in scalar]
    observations = _paper_observations([loop.path for loop in loops], ticks)

    def one_by_one() -> None:
        for row in observations:
            for c, o in zip(scalar, row, strict=True):
                c.step(o)

    def at_once() -> None:
        for row in observations:
            PaperController.step_batch(vector, BatchObservation.stack(row)).actions()

    alone, batched = _per_walker_tick_us(n * ticks, one_by_one, at_once)
    return alone, batched


def _per_walker_tick_us(walker_ticks: int, *runs: Callable[[], None]) -> list[float]:
    """Each of ``runs`` timed one after the other (garbage collection paused), in us per
    walker-tick."""
    out = []
    with gc_paused():
        for run in runs:
            start = time.perf_counter()
            run()
            out.append((time.perf_counter() - start) / walker_ticks * 1e6)
    return out


def _pieces() -> list[tuple[str, Any, str]]:
    """(figure name, owner, attribute) of the tick's pieces that :func:`tick_pieces` times, in
    the order of a tick; indented names are parts of the piece above them."""
    from friwalk_mj import loop, metrics, onboard, sensors
    from friwalk_mj.batch import loop as batch_loop
    from friwalk_mj.batch import physics
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator
    from friwalk_mj.people.person import Person

    return [
        ("observe", batch_loop, "_observe"),
        ("  truth", physics.PlantSet, "truths"),
        ("  people", batch_loop, "_push"),
        ("    person", Person, "step"),
        ("  sensors", batch_loop, "_read"),
        ("    sensor", sensors.Sensors, "read"),
        ("  estimators", batch_loop, "_estimate"),
        ("    estimator", CoupledEstimator, "step"),
        ("  monitors", batch_loop, "_monitor"),
        ("    monitor", onboard.Monitor, "step"),
        ("  observe_health", onboard.Onboard, "observe_health"),
        ("controller", batch_loop, "_decide"),
        ("act", loop.LoopRun, "act"),
        ("  command", onboard.Onboard, "command"),
        ("  row_buffer", loop._Buffer, "append"),
        ("  metrics", metrics.MetricsAccumulator, "add"),
        ("physics", physics.BatchPhysics, "advance"),
    ]


_INHERITED = object()


def tick_pieces(
    n: int, ticks: int, batch_from: dict[type, int] | None = None
) -> tuple[float, dict[str, float]]:
    """(wall time per walker-tick [us], {piece: inclusive time per walker-tick [us]}) of one
    ``run_loops`` over ``n`` loops, each piece's method wrapped with a clock meanwhile
    (``batch_from``: classes' ``batch_from`` meanwhile, default their own)."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.loop import run_loops

    if batch_from:
        owns = {cls: cls.__dict__.get("batch_from", _INHERITED) for cls in batch_from}
        for cls, value in batch_from.items():
            cls.batch_from = value  # type: ignore[attr-defined]
        try:
            return tick_pieces(n, ticks)
        finally:
            for cls, own in owns.items():
                if own is _INHERITED:
                    del cls.batch_from  # type: ignore[attr-defined]
                else:
                    cls.batch_from = own  # type: ignore[attr-defined]

    spent = dict.fromkeys((name for name, _, _ in _pieces()), 0.0)
    originals = []

    def clocked(name: str, method: Any) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - start

        return timed

    loops = [make_loop(s) for s in _scenarios(n, ticks)]
    try:
        for name, owner, attribute in _pieces():
            method = owner.__dict__[attribute]
            originals.append((owner, attribute, method))
            setattr(owner, attribute, clocked(name, getattr(owner, attribute)))
        with gc_paused():
            start = time.perf_counter()
            run_loops(loops, keep_series=False)
            wall = time.perf_counter() - start
    finally:
        for owner, attribute, method in originals:
            setattr(owner, attribute, method)
    walker_ticks = n * ticks
    return wall / walker_ticks * 1e6, {k: v / walker_ticks * 1e6 for k, v in spent.items()}


def rss_after_loops(n: int) -> float:
    """Resident memory [MB] of this process after assembling ``n`` loops and running them 20
    ticks in one batch, with the loops still held."""
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.loop import run_loops

    loops = [make_loop(s) for s in _scenarios(n, 20)]
    run_loops(loops, keep_series=False)
    return status_mb()


def memory_per_walker(n: int = 32) -> float:
    """Resident memory [MB] per walker: (RSS with n + 1 walkers - RSS with 1) / n, each in a
    fresh process (what a batched sweep holds per run)."""
    import subprocess
    import sys

    def rss(count: int) -> float:
        code = (
            f"from friwalk_mj.benchmarks.bench_batch import rss_after_loops as r; print(r({count}))"
        )
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
        return float(out.stdout.split()[-1])

    return (rss(n + 1) - rss(1)) / n


def sweep_time(out: str, batch: int, quick: bool) -> float:
    from friwalk_mj.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        SCENARIO,
        seeds=2 if quick else 10,
        grid=SWEEP_GRID,
        overrides=("duration=3",) if quick else (),
    )
    start = time.perf_counter()
    result = run_sweep(spec, out, workers=1, progress=False, batch=batch)
    wall = time.perf_counter() - start
    if result.failed:
        raise RuntimeError(f"{result.failed} runs of the benchmark sweep failed")
    return wall


SWEEP_BATCH = 16


def coupled_estimator(n: int, ticks: int) -> tuple[float, float, float]:
    """(scalar, vectorised, arithmetic) coupled estimator per walker-tick [us] for ``n``
    paper-cooperative estimators on the same encoder readings: ``step`` one by one,
    ``step_batch`` (gathering the states and handing them back), and its array arithmetic
    alone (``filter_batch`` on arrays gathered once; the brake torque's per-brake gain still
    read at each call: an upper bound of what an engine that kept every walker's state in
    arrays would pay), on twin estimators."""
    import copy

    import numpy as np

    from friwalk_mj.assembly import make_loop
    from friwalk_mj.controllers.brakes import batch_kind
    from friwalk_mj.controllers.estimation import EstimatorInput
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator, filter_batch

    loops = [make_loop(s) for s in _scenarios(n, ticks)]
    scalar = [
        e for e in (loop.onboard.estimator for loop in loops) if isinstance(e, CoupledEstimator)
    ]
    if len(scalar) != n:
        raise RuntimeError("the estimator benchmark needs coupled estimators")
    vector = [copy.deepcopy(e) for e in scalar]
    rng = np.random.default_rng(0)
    q = scalar[0].params.encoder_resolution
    rows = []
    for tick in range(ticks):  # wheels at about 6 rad/s with different levels
        angles = 6.0 * 0.01 * tick + rng.normal(0.0, 1e-3, (n, 2))
        held = rng.uniform(0.0, 0.5, (n, 2))
        rows.append([EstimatorInput(int(a / q), int(b / q), c, d)
                     for (a, b), (c, d) in zip(angles.tolist(), held.tolist(), strict=True)])  # fmt: skip
    brakes = [e.brake for e in scalar]
    res = np.array([e.speed_resolution for e in scalar])
    constants = [np.array(c) for c in zip(*(e._constants for e in scalar), strict=True)]
    W = np.stack([e._W for e in scalar])
    h = np.array([0.5 * e.dt for e in scalar])
    x = [np.zeros(n) for _ in range(6)]
    z = (np.zeros(n), np.zeros(n))
    levels = (np.full(n, 0.2), np.full(n, 0.3))

    kind = batch_kind(brakes[0])  # one kind here: no per-brake look-up in the arithmetic
    if any(batch_kind(b) is not kind for b in brakes):
        raise RuntimeError("the estimator benchmark needs one brake kind")

    def torque(level: Any, speed: Any) -> Any:
        return kind.torque_batch(brakes, level, speed, res)

    def one_by_one() -> None:
        for row in rows:
            for e, inp in zip(scalar, row, strict=True):
                e.step(inp)

    def at_once() -> None:
        for row in rows:
            CoupledEstimator.step_batch(vector, row)

    def arithmetic() -> None:
        state = x
        for _ in rows:
            state = list(filter_batch(constants, W, torque, state, z, levels, h)[:, :6].T)

    alone, batched, core = _per_walker_tick_us(n * ticks, one_by_one, at_once, arithmetic)
    return alone, batched, core


def run(quick: bool = False) -> list[Result]:
    results: list[Result] = []
    sizes = QUICK_SIZES if quick else SIZES
    walker_ticks = QUICK_WALKER_TICKS if quick else WALKER_TICKS
    batched_loop(2, 20, 1)  # warm-up: imports, model compilation caches
    print("N  threads  bare [sim-s/s]  loop [sim-s/s]  loop/bare", flush=True)
    for n in sizes:
        ticks = max(50, walker_ticks // n)
        for nthread in THREADS:
            bare_wall, bare_sim = bare_batch(n, ticks, nthread)
            loop_wall, loop_sim = batched_loop(n, ticks, nthread)
            bare_rate, loop_rate = bare_sim / bare_wall, loop_sim / loop_wall
            ratio = loop_rate / bare_rate
            print(f"{n:<3} {nthread:^7}  {bare_rate:14.0f}  {loop_rate:14.1f}  {ratio:9.3f}")
            name = f"batch.loop_vs_bare.n{n}.t{nthread}"
            note = f"{ticks} ticks; loop {loop_rate:.0f}, bare {bare_rate:.0f} sim-s/s"
            if n == 32 and nthread == 1:
                results.append(judged(name, ratio, "x", ">=", TARGET_RATIO, note))
            else:
                results.append(report(name, ratio, "x", note))
            results.append(report(f"batch.loop_rate.n{n}.t{nthread}", loop_rate, "sim-s/s"))
    glue_n, glue_ticks = 32, 20 if quick else 100
    glue_whole = physics_glue(glue_n, glue_ticks, True)
    glue_bound = physics_glue(glue_n, glue_ticks, False)
    print(f"physics glue per walker-tick at N = {glue_n}: {glue_bound:.1f} us (whole MjData "
          f"back: {glue_whole:.1f} us)", flush=True)  # fmt: skip
    results.append(
        report("batch.glue_us", glue_bound, "us", f"whole MjData back: {glue_whole:.1f} us")
    )
    in_loop, replayed, at_rest = physics_inside(32, 50 if quick else 200)
    print(f"Batch.step per walker-tick at N = 32: in the loop {in_loop:.1f} us, replaying its "
          f"inputs {replayed:.1f} us, at rest {at_rest:.1f} us", flush=True)  # fmt: skip
    note = f"replaying the loop's inputs {replayed:.1f} us, at rest {at_rest:.1f} us"
    results.append(report("batch.physics_in_loop_us.n32", in_loop, "us", note))
    for n in PAPER_SIZES:
        alone, batched = paper_controller(n, max(20, (400 if quick else 6400) // n))
        print(f"paper controller per walker-tick at N = {n}: step {alone:.1f} us, step_batch "
              f"{batched:.1f} us ({alone / batched:.1f}x)", flush=True)  # fmt: skip
        note = f"scalar step {alone:.1f} us; with stack and actions"
        results.append(report(f"batch.paper_controller_us.n{n}", batched, "us", note))
    total, pieces = tick_pieces(32, 30 if quick else 200)
    print(f"the tick's pieces at N = 32, per walker-tick (whole tick {total:.1f} us):")
    for name, value in pieces.items():
        print(f"  {name:<20} {value:6.1f} us ({100 * value / total:4.1f} %)", flush=True)
    parts = sum(pieces[k] for k in ("observe", "controller", "act", "physics"))
    note = f"the rest (stages' own lines) {total - parts:.1f} us"
    results.append(report("batch.tick_us.n32", total, "us", note))
    for name, value in pieces.items():
        results.append(report(f"batch.tick_us.n32.{name.strip()}", value, "us"))
    from friwalk_mj.controllers.estimation.coupled import CoupledEstimator
    from friwalk_mj.controllers.guidance import PaperController
    from friwalk_mj.mujoco_plant import MujocoPlant
    from friwalk_mj.onboard import Monitor
    from friwalk_mj.people.person import Person
    from friwalk_mj.sensors import Sensors

    stages = (
        ("controller", "controller", PaperController),
        ("estimator", "  estimators", CoupledEstimator),
        ("person", "  people", Person),
        ("sensors", "  sensors", Sensors),
        ("monitor", "  monitors", Monitor),
        ("truth", "  truth", MujocoPlant),
    )
    for n in PAPER_SIZES:
        ticks = max(20, (400 if quick else 6400) // n)
        for stage, piece, cls in stages:
            scalar = tick_pieces(n, ticks, {cls: n + 1})[1][piece]
            vectorised = tick_pieces(n, ticks, {cls: 1})[1][piece]
            print(f"the {stage} stage in the loop at N = {n}, per walker-tick: scalar steps "
                  f"{scalar:.1f} us, step_batch {vectorised:.1f} us", flush=True)  # fmt: skip
            note = f"scalar steps {scalar:.1f} us ({cls.__name__}.batch_from decides)"
            results.append(report(f"batch.{stage}_stage_us.n{n}", vectorised, "us", note))
    for n in PAPER_SIZES:
        alone, batched, core = coupled_estimator(n, max(20, (400 if quick else 6400) // n))
        print(f"coupled estimator per walker-tick at N = {n}: step {alone:.2f} us, step_batch "
              f"{batched:.2f} us, its array arithmetic alone {core:.2f} us", flush=True)  # fmt: skip
        note = f"scalar step {alone:.2f} us, step_batch {batched:.2f} us"
        results.append(report(f"batch.estimator_arithmetic_us.n{n}", core, "us", note))
    per_walker = memory_per_walker(8 if quick else 32)
    print(f"memory per walker: {per_walker:.1f} MB", flush=True)
    note = f"RSS, {8 if quick else 32} walkers more, fresh processes"
    results.append(report("batch.memory_per_walker", per_walker, "MB", note))

    with tempfile.TemporaryDirectory(prefix="friwalk-bench-batch-") as tmp:
        alone = sweep_time(os.path.join(tmp, "alone"), 1, quick)
        batched = sweep_time(os.path.join(tmp, "batched"), SWEEP_BATCH, quick)
    speedup = alone / batched
    print(f"2x3x{2 if quick else 10} sweep, 1 worker: one at a time {alone:.1f} s, batched "
          f"{batched:.1f} s: {speedup:.2f}x", flush=True)  # fmt: skip
    results.append(
        judged(
            "batch.sweep_speedup",
            speedup,
            "x",
            ">=",
            TARGET_SWEEP,
            f"--batch {SWEEP_BATCH} vs 1, one worker: {batched:.1f} s vs {alone:.1f} s",
        )
    )
    return results


def profile() -> None:
    import cProfile
    import pstats

    from friwalk_mj.assembly import make_loop
    from friwalk_mj.batch.loop import run_loops

    loops = [make_loop(s) for s in _scenarios(32, 200)]
    profiler = cProfile.Profile()
    profiler.enable()
    run_loops(loops, keep_series=False)
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(30)


if __name__ == "__main__":
    raise SystemExit(bench_main(run, profile=profile))
