"""What a sweep runs: its spec, the runs it expands to, their seeds and ids (module docs of
``friwalk_mj.sweep`` give the decisions)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj import scenarios
from friwalk_mj.scenarios import Scenario, ScenarioError, to_dict, with_overrides
from friwalk_mj.scenarios.overrides import parse_assignment
from friwalk_mj.scenarios.scenario import FILE_KEYS, absolute_file, file_value, own_file

# spawn_key of the jitter stream under a run's seed (a run spawns (0,), (1,) and (2,)).
JITTER_STREAM = 0x4A17
_ID_HASH_BYTES = 5
_SLUG_MAX = 80
# More runs than this is not a sweep a machine finishes; the runs are listed before any starts.
MAX_RUNS = 1_000_000


class SweepError(ScenarioError):
    """A sweep argument that does not fit (grid, jitter, seeds, workers); says what is allowed."""


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs.

    Attributes:
        scenario: a registered scenario name, a TOML scenario file or a run folder
            (``scenarios.load``); it is read once, when the sweep is expanded.
        grid: (dotted key, value strings) per axis; the sweep runs their cartesian product.
        seeds: runs per grid point, each with its own seed.
        overrides: ``KEY=VALUE`` applied to every run, before the grid.
        record: keep each run's recording.rrd (large; off by default).
        jitter: (dotted key, REL): per run, value times (1 + REL u), u ~ U(-1, 1), seeded.
    """

    scenario: str
    grid: tuple[tuple[str, tuple[str, ...]], ...] = ()
    seeds: int = 1
    overrides: tuple[str, ...] = ()
    record: bool = False
    jitter: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes:
        index: position in the sweep's run order.
        id: stable identifier and directory name (see the module docstring).
        scenario: the scenario as the sweep names it (a name or a file).
        base: that scenario, as loaded when the sweep was expanded (workers need no file).
        point_index: index of its grid point.
        point: (key, value string) of its grid point.
        seed_index: index among the point's seeds.
        seed: the run's scenario seed.
        jitter: (key, drawn value) of its jittered parameters.
        overrides: every ``KEY=VALUE`` that turns the scenario into this run, in order.
    """

    index: int
    id: str
    scenario: str
    base: Scenario
    point_index: int
    point: tuple[tuple[str, str], ...]
    seed_index: int
    seed: int
    jitter: tuple[tuple[str, float], ...]
    overrides: tuple[str, ...]


# --------------------------------------------------------------------------------------------
# Parsing and expansion


def split_values(text: str) -> tuple[str, ...]:
    """``a,b,[1,2]`` -> ``("a", "b", "[1,2]")``: commas inside brackets do not split."""
    values, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char in "[(":
            depth += 1
        elif char in "])":
            depth -= 1
        elif char == "," and depth == 0:
            values.append(text[start:i].strip())
            start = i + 1
    values.append(text[start:].strip())
    return tuple(values)


def parse_grid(text: str) -> tuple[str, tuple[str, ...]]:
    """``--grid KEY=V1,V2,...`` -> ``(KEY, (V1, V2, ...))``."""
    key, sep, values = text.partition("=")
    if not sep or not key.strip():
        raise SweepError(f"--grid wants KEY=V1,V2,..., got {text!r}")
    parsed = split_values(values)
    if any(not v for v in parsed):
        raise SweepError(f"--grid {key.strip()}: empty value in {values!r}")
    return key.strip(), parsed


def parse_jitter(text: str) -> tuple[str, float]:
    """``--jitter KEY=REL`` -> ``(KEY, REL)``."""
    key, sep, value = text.partition("=")
    try:
        rel = float(value)
    except ValueError:
        rel = math.nan
    if not sep or not key.strip() or not (math.isfinite(rel) and rel >= 0.0):
        raise SweepError(f"--jitter wants KEY=REL with REL a number >= 0, got {text!r}")
    return key.strip(), rel


def run_seed(base_seed: int, seed_index: int) -> int:
    """The seed of seed index ``seed_index`` under ``base_seed`` (stable across versions)."""
    sequence = np.random.SeedSequence(base_seed, spawn_key=(seed_index,))
    return int(sequence.generate_state(1, dtype=np.uint32)[0])


def jitter_draws(seed: int, n: int) -> np.ndarray:
    """The n uniform draws u in [-1, 1) of a run's jitter."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(JITTER_STREAM,)))
    return rng.uniform(-1.0, 1.0, size=n)


def _get(scenario: Scenario, key: str) -> Any:
    value: Any = scenario
    for part in key.split("."):
        value = getattr(value, part)
    return value


def _slug(point: Sequence[tuple[str, str]], seed_index: int, width: int) -> str:
    parts = [f"{key.rsplit('.', 1)[-1]}={value}" for key, value in point]
    text = re.sub(r"[^A-Za-z0-9.=+-]+", "_", "_".join(parts))[:_SLUG_MAX]
    seed = f"seed{seed_index:0{width}d}"
    return f"{text}_{seed}" if text else seed


def _run_id(name: str, base: Scenario, overrides: Sequence[str], slug: str) -> str:
    """The slug and a hash of what makes the run: a registered name, or the whole scenario of a
    file (an edited file gives new ids, so a resumed sweep never mixes old and new runs)."""
    identity: Any = name if name in scenarios.names() else to_dict(base)
    canonical = json.dumps(
        {"scenario": identity, "overrides": list(overrides)}, sort_keys=True, default=list
    )
    digest = hashlib.blake2b(canonical.encode(), digest_size=_ID_HASH_BYTES).hexdigest()
    return f"{slug}-{digest}"


def resolve(run: RunSpec) -> Scenario:
    """The run's scenario: its base with the run's overrides."""
    return with_overrides(run.base, run.overrides)


def _check_path(scenario: Scenario, where: str) -> None:
    """What can be checked before a run (path geometry, control period against the plant)."""
    from friwalk_mj.assembly import check_scenario

    try:
        check_scenario(scenario)
    except ScenarioError as error:
        raise ScenarioError(f"{where}: {error}") from None


def _check_real(scenario: Scenario, key: str, value: int) -> None:
    """SweepError unless ``key``, which holds the integer ``value``, takes real numbers (a float
    field may hold an int): a jittered value is a real number, and rounding it would change the
    distribution asked for (and could give 0 or a value a field refuses)."""
    try:
        with_overrides(scenario, [f"{key}={float(value)!r}"])
    except ScenarioError:
        raise SweepError(
            f"--jitter {key}: {key} is an integer ({value}), and jitter draws real numbers; "
            f"jitter a real-valued field, or sweep this one with --grid {key}=V1,V2,..."
        ) from None


def definition(spec: SweepSpec, runs: Sequence[RunSpec]) -> dict[str, Any]:
    """What decides a sweep's runs (``folder`` module docstring): the scenario as named, the
    scenario it loaded as, the spec fields that change the runs, and the content of the files
    of one's own pieces they run (:func:`own_files`)."""
    return {
        "scenario": spec.scenario,
        "base_scenario": to_dict(runs[0].base),
        "grid": spec.grid,
        "seeds": spec.seeds,
        "overrides": spec.overrides,
        "jitter": spec.jitter,
        "record": spec.record,
        "own_files": own_files(runs),
    }


def _absolute(assignments: Sequence[str]) -> list[str]:
    """``KEY=VALUE`` assignments with the file paths of :data:`FILE_KEYS` made absolute."""
    out = []
    for text in assignments:
        key, value = parse_assignment(text)
        out.append(f"{key}={absolute_file(key, value)}" if key in FILE_KEYS else text)
    return out


def own_files(runs: Sequence[RunSpec]) -> dict[str, str]:
    """The files of one's own pieces that ``runs`` run (a controller's or a person's module
    file, a walker's MJCF), each with a hash of its content (``missing`` when it cannot be
    read): a sweep resumed after one was edited would mix two versions of it, so its folder
    then holds another sweep. A walker's MJCF is hashed alone, not the files it includes."""
    named: set[str] = set()
    for run in runs:
        if run.seed_index:
            continue  # the seeds of a point run the same pieces
        scenario = resolve(run)
        for key in FILE_KEYS:
            file = own_file(key, file_value(scenario, key))
            if file is not None:
                named.add(file)
    return {path: _content_hash(path) for path in sorted(named)}


def _content_hash(path: str) -> str:
    try:
        return hashlib.blake2b(Path(path).read_bytes(), digest_size=16).hexdigest()
    except OSError:
        return "missing"


def _fingerprint(scenario: Scenario) -> bytes:
    text = json.dumps(to_dict(scenario), sort_keys=True, default=list)
    return hashlib.blake2b(text.encode(), digest_size=16).digest()


def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run of ``spec``, in run order; ScenarioError if any run's scenario is not valid.

    Validation is complete: each run's overrides are applied (unknown keys, values that do not
    parse or that a field refuses, path geometry), so nothing fails here once runs have started.
    """
    if isinstance(spec.seeds, bool) or not isinstance(spec.seeds, int) or spec.seeds < 1:
        raise SweepError(f"seeds must be an integer >= 1, got {spec.seeds!r}")
    keys = [key for key, _ in spec.grid]
    for key in set(keys):
        if keys.count(key) > 1:
            raise SweepError(f"--grid {key} is given twice; list all its values in one --grid")
    jitter_keys = [key for key, _ in spec.jitter]
    for key in set(jitter_keys):
        if jitter_keys.count(key) > 1:
            raise SweepError(f"--jitter {key} is given twice")
    for key, values in spec.grid:
        if not values:
            raise SweepError(f"--grid {key} has no values")
        repeated = sorted({v for v in values if values.count(v) > 1})
        if repeated:
            raise SweepError(f"--grid {key} lists {', '.join(repeated)} more than once")
    total = spec.seeds
    for _, values in spec.grid:
        total *= len(values)
    if total > MAX_RUNS:
        raise SweepError(
            f"this sweep has {total} runs, more than the {MAX_RUNS} a sweep may have; "
            "use fewer seeds or grid values"
        )
    for key, rel in spec.jitter:
        if not (math.isfinite(rel) and rel >= 0.0):
            raise SweepError(f"--jitter {key}: REL must be finite and >= 0, got {rel!r}")
    if "seed" in keys or "seed" in jitter_keys:
        raise SweepError("seed cannot be swept or jittered; use --seeds (and --set seed=BASE)")

    loaded = scenarios.load(spec.scenario)
    points = list(itertools.product(*[[(key, v) for v in values] for key, values in spec.grid]))
    width = len(str(spec.seeds - 1))
    runs: list[RunSpec] = []
    seen: dict[bytes, str] = {}  # a digest per point: a point's scenario is kilobytes
    for point_index, point in enumerate(points):
        assignments = [f"{key}={value}" for key, value in point]
        where = ", ".join(assignments) or spec.scenario
        # In one call, as each run's overrides: the path's keys go in together, and a given
        # initial_pose wins over a grid's new path. ScenarioError names the key and value.
        at_point = with_overrides(loaded, [*spec.overrides, *assignments])
        if at_point.seed < 0:
            raise SweepError(f"the base seed must be >= 0, got {at_point.seed}")
        same = seen.setdefault(_fingerprint(at_point), where)
        if same != where:  # 0.5 and 0.50: two spellings of one value
            raise SweepError(f"--grid points {same} and {where} give the same scenario")
        _check_path(at_point, where)
        for seed_index in range(spec.seeds):
            seed = run_seed(at_point.seed, seed_index)
            # A file's path as it is here, not as a worker in another folder would read it.
            overrides = [*_absolute(spec.overrides), *_absolute(assignments), f"seed={seed}"]
            drawn: list[tuple[str, float]] = []
            if spec.jitter:
                seeded = with_overrides(at_point, [f"seed={seed}"])
                for (key, rel), u in zip(
                    spec.jitter, jitter_draws(seed, len(spec.jitter)), strict=True
                ):
                    try:
                        value = _get(seeded, key)
                    except AttributeError:
                        with_overrides(seeded, [f"{key}=0"])  # raises the listing error
                        raise
                    if isinstance(value, bool) or not isinstance(value, int | float):
                        raise SweepError(f"--jitter {key}: not a number ({value!r})")
                    if isinstance(value, int):
                        _check_real(seeded, key, value)
                    drawn.append((key, float(value) * (1.0 + rel * float(u))))
                overrides += [f"{key}={value!r}" for key, value in drawn]
            try:
                with_overrides(loaded, overrides)
            except ScenarioError as error:
                raise ScenarioError(f"{where}, seed index {seed_index}: {error}") from None
            run_id = _run_id(spec.scenario, loaded, overrides, _slug(point, seed_index, width))
            runs.append(
                RunSpec(
                    index=len(runs),
                    id=run_id,
                    scenario=spec.scenario,
                    base=loaded,
                    point_index=point_index,
                    point=tuple(point),
                    seed_index=seed_index,
                    seed=seed,
                    jitter=tuple(drawn),
                    overrides=tuple(overrides),
                )
            )
    return runs
