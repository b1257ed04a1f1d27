"""Many MuJoCo walkers stepped together on ``mujoco.batch.Batch``.

Each walker stays a :class:`~friwalk_mj.mujoco_plant.MujocoPlant` with its own model and
``MjData``: its inputs (brake levels, locks, the handle wrench) are set and its truth and checks
read exactly as in a single run. Only the physics moves: instead of ``mj_step`` on the plant's
data, the walker's row of a persistent batch is stepped, with the others on MuJoCo's threads
(GIL released). Back into the plant's ``MjData`` come what the plant reads: the state
(``qpos``, ``qvel``, ``time``), the chassis orientation the tip-over check reads (``xmat``),
the sensors (``sensordata``: the rear loads are touch sensors) and the warning counters, from
the batch's bound arrays (a few microseconds); the whole ``MjData``
(``Batch.get_data``: 20-300 us measured, it copies the arena) only for walkers whose truth reads
constraint forces (``MujocoPlant.reads_constraints``: the friction brake, held locks).

Walkers whose models give ``MjData`` the same layout (same sizes: a payload adds a body, so
walkers with and without one differ) share one batch; each simulation runs on its walker's own
compiled model (``Batch.set_models``), so payload, floor friction, slope, brake gain and the
fields the brakes edit every tick (``dof_frictionloss``, the locks' ``eq_data``) are the
walker's own, set again before every step because the plant edits them in place. Caller
models rather than ``expand`` of the fields that differ: a walker's compiled model is its model
by construction (derived constants included, no ``set_const``), and nothing has to list which
fields a walker spec or a brake changes.

A step is ``mj_step`` per simulation: the batch's result is bit-identical to the scalar plant's
(``tests/test_batch.py`` checks the whole closed loop to 1e-9; measured identical to the bit).
A simulation in which MuJoCo raises an error keeps its state (``SimulationError``) and becomes
that walker's :class:`~friwalk_mj.plant.PhysicsError`; the others go on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import cast

import mujoco
import mujoco.batch as mjbatch
import numpy as np

from friwalk_mj.mujoco_plant import MujocoPlant
from friwalk_mj.plant import GroundTruth, PhysicsError, Plant

# The MjData fields a step starts from (the state of mj_getState's mjSTATE_INTEGRATION): copied
# into a simulation's row when its walker is reset.
STATE_FIELDS = (
    "time",
    "qpos",
    "qvel",
    "act",
    "history",
    "qacc_warmstart",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "eq_active",
    "mocap_pos",
    "mocap_quat",
    "userdata",
    "plugin_state",
    "plastic",
)
# What a plant writes between steps (brake controls, the handle wrench, the holding locks).
INPUT_FIELDS = ("ctrl", "xfrc_applied", "eq_active")
# What a plant reads after a step when it reads no constraint forces (the rear loads are
# touch sensors: sensordata).
READ_FIELDS = ("qpos", "qvel", "xmat", "sensordata")
# A state beyond this magnitude may overflow the plant's finiteness test (the squared norm of
# qpos and qvel): such a walker is checked by the plant itself, as is every non-finite one.
HUGE = 1e150


def layout(model: mujoco.MjModel) -> tuple[tuple[str, int], ...]:
    """The sizes that fix ``MjData``'s layout: models with equal layouts can share a batch."""
    return tuple(
        (name, int(getattr(model, name)))
        for name in sorted(dir(model))
        if name.startswith("n") and isinstance(getattr(model, name, None), int)
    )


class _Group:
    """One persistent batch of walkers with one layout."""

    def __init__(self, plants: Sequence[MujocoPlant], members: list[int], nthread: int) -> None:
        self.members = members  # indices into the engine's plants
        self.row = {walker: row for row, walker in enumerate(members)}
        self.plants = [plants[i] for i in members]
        self.batch = mjbatch.Batch(
            self.plants[0].model, len(members), nthread=nthread, persistent=True
        )
        present = {
            name for name in STATE_FIELDS if np.asarray(getattr(self.plants[0].data, name)).size
        }
        self.state = {name: self.batch.bind(name) for name in STATE_FIELDS if name in present}
        self.inputs = [(name, self.state[name]) for name in INPUT_FIELDS if name in present]
        self.models = tuple(p.model for p in self.plants)
        self.reads = [(name, self.batch.bind(name)) for name in READ_FIELDS]
        self.time = self.state["time"]
        self.warnings = self.batch.warning  # (nsim, warnings, (lastinfo, number))
        # Per row, the plant's MjData arrays (views, stable for the data's life) beside the
        # batch's: what goes in before a call and what comes back after it.
        self.sources = [
            tuple((getattr(p.data, name), values) for name, values in self.inputs)
            for p in self.plants
        ]
        self.tips = np.array([p.tip_check for p in self.plants])  # (chassis id, cos tip)
        self.chassis = self.tips[:, 0].astype(np.int64)
        self.targets = [
            tuple((getattr(p.data, name), values) for name, values in self.reads)
            for p in self.plants
        ]
        # Walkers loaded and not stepped since: the derived fields of their rows (the sensors)
        # are not their plants' yet, so their truths are read from their plants.
        self.fresh: set[int] = set()

    def load(self, walker: int) -> None:
        """Copy the walker's whole state (after its reset) into its simulation's row, with its
        warning counters (a reset zeroes them: a row keeping an earlier run's warnings would fail
        the walker's next step)."""
        row, data = self.row[walker], self.plants[self.row[walker]].data
        for name, values in self.state.items():
            values[row] = getattr(data, name)
        self.fresh.add(walker)
        for i, warning in enumerate(data.warning):
            self.warnings[row, i] = (warning.lastinfo, warning.number)

    def store(self, walker: int) -> None:
        """Copy the walker's whole simulation (``Batch.get_data``) into its plant's ``MjData``."""
        row = self.row[walker]
        self.batch.get_data(row, self.plants[row].data)

    def step(
        self, walkers: Sequence[int], n_steps: int
    ) -> tuple[dict[int, PhysicsError], list[int]]:
        """``n_steps`` physics steps of ``walkers`` (members of this group); the errors MuJoCo
        raised, by walker, and the walkers that may fail the plant's checks. Walkers with a
        brake lag go one physics step per call, the lag advanced before each (as
        ``MujocoPlant.advance``); the others in one call.

        The checks of ``MujocoPlant.end_advance`` (a warning, a non-finite state, a tipped
        walker) are screened here for all walkers at once, conservatively (a warning, any
        state component not within +-``HUGE``, R_zz below the tip cosine); only the walkers
        screened out go through the plant's own check, which decides and words the error."""
        failed: dict[int, PhysicsError] = {}
        instant = [w for w in walkers if not self.plants[self.row[w]].lagged]
        lagged = [w for w in walkers if self.plants[self.row[w]].lagged]
        if instant:
            self._call(instant, n_steps, False, failed)
        for _ in range(n_steps if lagged else 0):
            lagged = [w for w in lagged if w not in failed]
            if lagged:
                self._call(lagged, 1, True, failed)
        done = [w for w in walkers if w not in failed]
        if not done:
            return failed, []
        rows = np.array([self.row[w] for w in done])
        warned = self.warnings[rows, :, 1].any(axis=1)
        qpos, qvel, xmat = (values[rows] for _, values in self.reads[:3])
        suspect = (
            warned
            | ~(np.abs(qpos) <= HUGE).all(axis=1)
            | ~(np.abs(qvel) <= HUGE).all(axis=1)
            | ~(xmat[np.arange(len(rows)), self.chassis[rows], 8] >= self.tips[rows, 1])
        )
        for row, warning in zip(rows.tolist(), warned.tolist(), strict=True):
            self._read(row, warning)
        return failed, [w for w, s in zip(done, suspect.tolist(), strict=True) if s]

    def truths(self, walkers: Sequence[int]) -> dict[int, GroundTruth | Exception]:
        """The truths of ``walkers`` (members of this group) at their simulations' present
        state: by ``MujocoPlant.truth_batch`` from the batch's arrays for the plants it
        computes (one call per truth layout with at least ``MujocoPlant.batch_from`` plants),
        by each other plant's ``truth`` (and by each plant's should a ``truth_batch`` call
        raise); a plant's error is its walker's."""
        out: dict[int, GroundTruth | Exception] = {}
        by_layout: dict[object, list[int]] = {}
        alone: list[int] = []
        for w in walkers:
            layout = self.plants[self.row[w]].truth_layout
            if layout is None or w in self.fresh:
                alone.append(w)
            else:
                by_layout.setdefault(layout, []).append(w)
        for members in list(by_layout.values()):
            if len(members) < MujocoPlant.batch_from:
                alone += members
                continue
            rows = np.array([self.row[w] for w in members])
            try:
                truths = MujocoPlant.truth_batch(
                    [self.plants[row] for row in rows.tolist()],
                    self.time[rows],
                    self.state["qpos"][rows],
                    self.state["qvel"][rows],
                    self.reads[3][1][rows],
                    self.state["ctrl"][rows],
                )
            except Exception:  # each plant's own truth then says whose it was
                alone += members
                continue
            out.update(zip(members, truths, strict=True))
        for w in alone:
            try:
                out[w] = self.plants[self.row[w]].truth()
            except Exception as error:
                out[w] = error
        return out

    def _read(self, row: int, warned: bool) -> None:
        """Bring the plant's MjData up to its simulation's state (what the plant reads)."""
        plant = self.plants[row]
        data = plant.data
        if plant.reads_constraints:
            self.batch.get_data(row, data)
            return
        for target, values in self.targets[row]:
            target[...] = values[row]
        data.time = float(self.time[row])
        if warned:
            for i, (lastinfo, number) in enumerate(self.warnings[row]):
                data.warning[i].lastinfo, data.warning[i].number = int(lastinfo), int(number)

    def _call(
        self, walkers: list[int], nstep: int, lag: bool, failed: dict[int, PhysicsError]
    ) -> None:
        rows = [self.row[w] for w in walkers]
        self.fresh.difference_update(walkers)
        for row in rows:
            if lag:
                self.plants[row].brake_step()
            for source, values in self.sources[row]:
                values[row] = source
        self.batch.set_models(self.models)
        try:
            self.batch.step(rows, nstep=nstep)
        except mjbatch.SimulationError as error:
            bad = {int(i) for i in error.ids}
            for walker, row in zip(walkers, rows, strict=True):
                if row in bad:
                    failed[walker] = PhysicsError(f"MuJoCo error: {self.batch.error(row)}")


class BatchPhysics:
    """The physics of many :class:`MujocoPlant` walkers, in one batch per layout.

    Args:
        plants: the walkers, each taken as it is now (after its ``reset``) and used only through
            this engine's :meth:`advance` from now on.
        nthread: MuJoCo threads per batch (0: all CPUs).
    """

    def __init__(self, plants: Sequence[MujocoPlant], nthread: int = 1) -> None:
        self.plants = list(plants)
        by_layout: dict[tuple[tuple[str, int], ...], list[int]] = {}
        for i, plant in enumerate(self.plants):
            by_layout.setdefault(layout(plant.model), []).append(i)
        self.groups = [_Group(self.plants, members, nthread) for members in by_layout.values()]
        self._group_of = {i: g for g in self.groups for i in g.members}
        for walker in range(len(self.plants)):
            self.load(walker)

    def load(self, walker: int) -> None:
        """Take the walker's state as it is now (call after a later ``reset`` of its plant)."""
        self._group_of[walker].load(walker)

    def store(self, walker: int) -> None:
        """Give the walker's plant its whole simulation state (the inverse of :meth:`load`: the
        plant's ``MjData`` becomes its batch row's, warm start included), so that the plant can
        go on in another engine (a new batch, or its own ``advance``) as if it had never left."""
        self._group_of[walker].store(walker)

    def truths(self, walkers: Sequence[int]) -> dict[int, GroundTruth | Exception]:
        """Each walker's truth now, as its plant's ``truth`` gives it (:meth:`_Group.truths`),
        or the error that raised."""
        by_group: dict[int, list[int]] = {}
        for walker in walkers:
            by_group.setdefault(id(self._group_of[walker]), []).append(walker)
        out: dict[int, GroundTruth | Exception] = {}
        for members in by_group.values():
            out.update(self._group_of[members[0]].truths(members))
        return out

    def advance(self, walkers: Sequence[int], n_steps: Sequence[int]) -> dict[int, Exception]:
        """Advance each walker ``n_steps[k]`` physics steps with its held inputs, as its
        ``MujocoPlant.advance`` would; return the walkers that failed and their PhysicsError."""
        starts: dict[int, float] = {}
        errors: dict[int, Exception] = {}
        calls: dict[tuple[int, int], list[int]] = {}
        for walker, n in zip(walkers, n_steps, strict=True):
            try:
                starts[walker] = self.plants[walker].begin_advance(n)
            except Exception as error:
                errors[walker] = error
                continue
            calls.setdefault((id(self._group_of[walker]), n), []).append(walker)
        suspects: list[int] = []
        for (_, n), members in calls.items():
            failed, suspect = self._group_of[members[0]].step(members, n)
            errors.update(failed)
            suspects += suspect
        for walker in suspects:
            try:
                self.plants[walker].end_advance(starts[walker])
            except Exception as error:
                errors[walker] = error
        return errors


class PlantSet:
    """Plants of any kind advanced together: the MuJoCo ones in one :class:`BatchPhysics`,
    every other (the unicycle) by its own ``advance``, so that a caller steps them all in one
    call (the batched loop, the Gymnasium vector).

    Args:
        plants: the plants, each as it is now (after its ``reset``); index i is plants[i].
        nthread: MuJoCo threads per batch (0: all CPUs).
    """

    def __init__(self, plants: Sequence[Plant], nthread: int = 1) -> None:
        self.plants = list(plants)
        self.batched = [i for i, plant in enumerate(self.plants) if isinstance(plant, MujocoPlant)]
        """The indices of the MuJoCo plants, in the order of their walkers in ``physics``."""
        self._slot = {i: k for k, i in enumerate(self.batched)}
        mujoco = [self.plants[i] for i in self.batched]
        self.physics = BatchPhysics(mujoco, nthread) if mujoco else None  # type: ignore[arg-type]

    def load(self, i: int) -> None:
        """Take plant i's state as it is now (after a later ``reset``)."""
        if self.physics is not None and i in self._slot:
            self.physics.load(self._slot[i])

    def store(self, i: int) -> None:
        """Give plant i its whole simulation state (:meth:`BatchPhysics.store`)."""
        if self.physics is not None and i in self._slot:
            self.physics.store(self._slot[i])

    def truths(
        self, indices: Sequence[int], spent: Callable[[int, float], None] | None = None
    ) -> dict[int, GroundTruth | Exception]:
        """Plant ``indices[k]``'s truth now (the MuJoCo ones' by :meth:`BatchPhysics.truths`,
        every other by its own ``truth``), or the error that raised, by index; ``spent`` as
        in :meth:`advance`."""
        physics = self.physics

        def together(slots: list[int]) -> Mapping[int, object]:
            assert physics is not None  # there are slots only with MuJoCo plants
            return physics.truths(slots)

        found = self._each(indices, together, lambda i: self.plants[i].truth(), spent)
        return cast("dict[int, GroundTruth | Exception]", found)

    def advance(
        self,
        indices: Sequence[int],
        n_steps: Sequence[int],
        spent: Callable[[int, float], None] | None = None,
    ) -> dict[int, Exception]:
        """Advance plant ``indices[k]`` by ``n_steps[k]`` physics steps; the errors by index.
        ``spent(i, seconds)`` is told each plant's wall time: its share of the batched call, or
        its own ``advance``."""
        steps = dict(zip(indices, n_steps, strict=True))
        physics = self.physics
        slot_steps = {self._slot[i]: n for i, n in steps.items() if i in self._slot}

        def together(slots: list[int]) -> Mapping[int, object]:
            assert physics is not None  # there are slots only with MuJoCo plants
            return physics.advance(slots, [slot_steps[k] for k in slots])

        done = self._each(indices, together, lambda i: self.plants[i].advance(steps[i]), spent)
        return {i: out for i, out in done.items() if isinstance(out, Exception)}

    def _each(
        self,
        indices: Sequence[int],
        together: Callable[[list[int]], Mapping[int, object]],
        alone: Callable[[int], object],
        spent: Callable[[int, float], None] | None,
    ) -> dict[int, object]:
        """``together`` on the MuJoCo plants among ``indices`` (by slot in ``physics``; what
        it returns by slot, for the slots it names), ``alone(i)`` on each other plant (its
        result, or the error it raised); by index. ``spent(i, seconds)``: each plant's share
        of the ``together`` call, or its own call's time."""
        batched = [i for i in indices if i in self._slot]
        out: dict[int, object] = {}
        if batched:
            start = time.perf_counter()
            found = together([self._slot[i] for i in batched])
            out = {i: found[self._slot[i]] for i in batched if self._slot[i] in found}
            share = (time.perf_counter() - start) / len(batched)
            if spent is not None:
                for i in batched:
                    spent(i, share)
        for i in indices:
            if i in self._slot:
                continue
            start = time.perf_counter()
            try:
                out[i] = alone(i)
            except Exception as error:
                out[i] = error
            if spent is not None:
                spent(i, time.perf_counter() - start)
        return out
