"""Scenarios in files: TOML scenario files, a run's ``scenario.json``, and TOML out again.

A scenario file is TOML whose keys are the dotted names of ``--set``, written as tables::

    base = "paper-cooperative"     # optional: start from a registered scenario
    duration = 40.0

    [guidance]
    T_d = 0.02

    [path]                          # a U-turn: waypoints cannot express it, pieces can
    pieces = [{length = 4.0}, {length = 3.1416, radius = 1.0}, {length = 4.0}]

It is parsed by the standard library's ``tomllib`` and never evaluated. Without ``base`` the
file gives at least ``[path]``; ``name`` defaults to the file's stem, ``initial_pose`` to the
start of the path, every other key to its default. With ``base``, a table changes only the keys
it names, as ``--set`` does: ``[path]`` with only ``corner_radius = 0.8`` rounds the base's own
path's corners. With ``base`` and without ``initial_pose``, a ``[path]`` that gives a new path
(``waypoints`` or ``pieces``) or moves where the path starts (``start``, ``heading``) starts the
walker at the new path's start, at its start heading; ``initial_pose`` in the file wins, and
``corner_radius`` alone keeps the base's initial pose (``overrides``). A base may be another
file of a scenarios folder, but the bases may not form a cycle. Values must have the field's
type (a number where a number is expected, ...); each error names the file and the key and says
what is allowed. A relative file path in a file (``controller = "ctrl.py:make"``, ``[walker]
model = "lab/scene.xml"``) is taken from the file's folder, not the current one, and kept as
an absolute path (a base's paths from the base's file's folder); ``friwalk show`` prints it so.

A run folder's ``scenario.json`` holds the resolved scenario with the package versions that ran
it; loading it back gives the same scenario (the same seed, so the same run), with a
:class:`VersionMismatch` warning when the installed versions differ. Its file paths are
absolute, so it runs from any folder (a relative one, written by an older version, is taken
from the current folder, as it was then).
"""

from __future__ import annotations

import contextvars
import dataclasses
import inspect
import json
import math
import os
import re
import textwrap
import tomllib
import typing
import warnings
from pathlib import Path
from typing import Any

from friwalk_mj.scenarios.overrides import build, with_values
from friwalk_mj.scenarios.scenario import (
    FILE_KEYS,
    FORM_FIELDS,
    NAME_PATTERN,
    PATH_FORMS,
    PathSpec,
    Scenario,
    ScenarioError,
    absolute_file,
)
from friwalk_mj.versions import package_versions

__all__ = [
    "BASE_KEY",
    "FILE_SUFFIXES",
    "BaseCycle",
    "VersionMismatch",
    "is_file_source",
    "read_run",
    "read_toml",
    "to_toml",
]

BASE_KEY = "base"
FILE_SUFFIXES = (".toml", ".json")
RUN_FILE = "scenario.json"

# The scenario files being read, outermost first, with the name each was given by: a file
# whose base leads back to one of them is a cycle, not a recursion without end.
_reading: contextvars.ContextVar[tuple[tuple[Path, Path], ...]] = contextvars.ContextVar(
    "friwalk_scenario_files_reading", default=()
)


class BaseCycle(ScenarioError):
    """Scenario files whose ``base`` leads back to themselves; names the files of the cycle."""


class VersionMismatch(UserWarning):
    """A run's scenario.json was written by other package versions than the installed ones:
    re-running it may not reproduce its metrics exactly."""


def is_file_source(source: str | os.PathLike[str]) -> bool:
    """Whether ``source`` names a file or folder (by its suffix, or because it exists)
    rather than a registered scenario."""
    path = Path(source)
    return path.suffix.lower() in FILE_SUFFIXES or path.is_dir() or os.sep in str(source)


def _default_name(path: Path) -> str:
    name = re.sub(r"[^A-Za-z0-9._+-]+", "-", path.stem).strip("-._+") or "scenario"
    return name[:100] if NAME_PATTERN.fullmatch(name[:100]) else "scenario"


def _pose_at_start(path_data: Any) -> list[float]:
    """(x, y, heading) at the start of the path a file gives: the default initial pose."""
    if not isinstance(path_data, dict):
        raise ScenarioError(f"path wants a table of its fields, got {path_data!r}")
    return list(build(PathSpec, path_data, "path").start_pose())


def _from_folder(data: dict[str, Any], folder: Path) -> None:
    """The file paths of a scenario file's ``data`` (its :data:`FILE_KEYS`: a controller or a
    person file, ``walker.model``) taken from ``folder``, the file's own, in place; the other
    values as they are."""
    for key in FILE_KEYS:
        *groups, name = key.split(".")
        table: Any = data
        for group in groups:
            table = table.get(group) if isinstance(table, dict) else None
        if isinstance(table, dict) and isinstance(table.get(name), str):
            table[name] = absolute_file(key, table[name], folder)


def read_toml(path: str | os.PathLike[str]) -> Scenario:
    """The scenario of a TOML scenario file (see the module docstring).

    Raises:
        ScenarioError: the file is missing or not TOML, or a key or value does not fit; the
            message names the file and the key.
        BaseCycle: the file's base is a scenario file whose bases lead back to it; the message
            names the files of the cycle.
    """
    file = Path(path)
    reading = _reading.get()
    try:
        key = file.resolve()
    except (OSError, ValueError):  # reading it says what is wrong with the name
        key = file.absolute()
    keys = [resolved for resolved, _ in reading]
    if key in keys:
        chain = [str(given) for _, given in reading[keys.index(key) :]] + [str(file)]
        if len(chain) == 2:
            raise BaseCycle(f"{file}: its base is the file itself; base must be another scenario")
        raise BaseCycle(
            f"scenario files whose bases form a cycle: {' -> '.join(chain)} (each file's base is "
            "the next); base one of them on another scenario, or give it a [path] instead"
        )
    token = _reading.set((*reading, (key, file)))
    try:
        return _read_toml(file)
    finally:
        _reading.reset(token)


def _read_toml(file: Path) -> Scenario:
    from friwalk_mj.scenarios import get, names

    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except OSError as error:
        raise ScenarioError(f"{file}: cannot read it ({error.strerror or error})") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{file}: not a text file (UTF-8 TOML expected)") from None
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{file}: not valid TOML ({error})") from None
    allowed = [BASE_KEY, *(f.name for f in dataclasses.fields(Scenario))]
    try:
        for key in data:
            if key not in allowed:
                raise ScenarioError(f"unknown key {key!r}; {', '.join(allowed)} exist at the top")
        _from_folder(data, file.parent)
        base_name = data.pop(BASE_KEY, None)
        data.setdefault("name", _default_name(file))
        if base_name is None:
            if "path" not in data:
                raise ScenarioError(
                    f"a scenario file needs [path] (or base = NAME, one of {', '.join(names())})"
                )
            data.setdefault("description", f"from {file.name}")
            if "initial_pose" not in data:
                data["initial_pose"] = _pose_at_start(data["path"])
            return typing.cast(Scenario, build(Scenario, data))
        if not isinstance(base_name, str):
            raise ScenarioError(f"base must be a scenario name, got {base_name!r}")
        try:
            base = get(base_name)
        except BaseCycle:
            raise
        except ScenarioError as error:
            raise ScenarioError(f"base: {error}") from None
        data.setdefault("description", f"{base.description} (changed by {file.name})")
        # Merged with the base's path, as --set is; a new path also brings the walker to it.
        return typing.cast(Scenario, with_values(base, data))
    except BaseCycle:
        raise
    except ScenarioError as error:
        raise ScenarioError(f"{file}: {error}") from None


def _one_path_form(scenario: dict[str, Any]) -> dict[str, Any]:
    """A whole scenario as a run wrote it, without the fields of the path form its path does
    not use: a version before they were refused kept a base's (a ``corner_radius`` beside
    pieces, a ``start`` beside waypoints), and that run is still the same run."""
    path = scenario.get("path")
    forms = [form for form in PATH_FORMS if isinstance(path, dict) and path.get(form)]
    if not forms or not isinstance(path, dict):
        return scenario
    unused = FORM_FIELDS[PATH_FORMS[forms[0]]]
    return {**scenario, "path": {key: value for key, value in path.items() if key not in unused}}


def read_run(path: str | os.PathLike[str]) -> Scenario:
    """The scenario of a run: its folder or its ``scenario.json``, seed included.

    Warns :class:`VersionMismatch` (naming the packages) when the run was made with other
    package versions than the installed ones.
    """
    file = Path(path)
    if file.is_dir():
        file = file / RUN_FILE
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except OSError as error:
        raise ScenarioError(f"{file}: cannot read it ({error.strerror or error})") from None
    except (ValueError, RecursionError) as error:
        raise ScenarioError(f"{file}: not valid JSON ({error})") from None
    if not isinstance(data, dict) or not isinstance(data.get("scenario"), dict):
        raise ScenarioError(f"{file}: not a run's scenario.json (no 'scenario' table)")
    try:
        scenario = typing.cast(Scenario, build(Scenario, _one_path_form(data["scenario"])))
    except ScenarioError as error:
        raise ScenarioError(f"{file}: {error}") from None
    recorded = data.get("versions")
    if isinstance(recorded, dict):
        installed = package_versions()
        changed = [
            f"{name} {recorded[name]} -> {installed.get(name, 'not installed')}"
            for name in sorted(recorded)
            if recorded[name] != installed.get(name, "not installed")
        ]
        if changed:
            warnings.warn(
                VersionMismatch(
                    f"{file} was written with other package versions ({', '.join(changed)}); "
                    "the run may not reproduce its metrics exactly"
                ),
                stacklevel=2,
            )
    return scenario


# --------------------------------------------------------------------------------------------
# TOML out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        items = [
            f"{f.name} = {_toml_value(getattr(value, f.name))}"
            for f in dataclasses.fields(value)
            if getattr(value, f.name) is not None
        ]
        return "{" + ", ".join(items) + "}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML form for {value!r}")


def _key(name: str) -> str:
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _notes(cls: type) -> dict[str, str]:
    """Each field's entry in the class docstring's Attributes section, as one line."""
    doc = inspect.getdoc(cls) or ""
    notes: dict[str, str] = {}
    _, found, section = doc.partition("Attributes:\n")
    if not found:
        return notes
    current = ""
    for line in section.splitlines():
        match = re.match(r"    (\w+): (.*)", line)
        if match:
            current = match.group(1)
            notes[current] = match.group(2)
        elif line.startswith("        ") and current:
            notes[current] += " " + line.strip()
        elif line.strip():
            break
    return {name: " ".join(text.replace("``", "`").split()) for name, text in notes.items()}


def _comment(text: str) -> list[str]:
    return [f"# {line}" for line in textwrap.wrap(text, width=96)]


def _table(obj: Any, header: str, lines: list[str]) -> None:
    notes = _notes(type(obj))
    groups = []
    if header:
        lines.append(f"[{header}]")
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if (dataclasses.is_dataclass(value) and not isinstance(value, type)) or isinstance(
            value, dict
        ):
            groups.append((f.name, value))
            continue
        if f.name in notes:
            lines += _comment(notes[f.name])
        if value is None:
            lines.append(f"# {f.name} is unset (give a value to set it)")
        else:
            lines.append(f"{f.name} = {_toml_value(value)}")
    for name, value in groups:
        key = f"{header}.{name}" if header else name
        lines.append("")
        if name in notes:
            lines += _comment(f"{name}: {notes[name]}")
        if isinstance(value, dict):
            lines += [f"[{key}]", *(f"{_key(k)} = {_toml_value(v)}" for k, v in value.items())]
        else:
            _table(value, key, lines)


def to_toml(scenario: Scenario) -> str:
    """The scenario as a complete TOML scenario file: every key with its value (and the first
    line of its documentation as a comment). ``read_toml`` of it gives the same scenario."""
    lines = [
        f"# friwalk scenario {scenario.name}: every key with its value.",
        "# Keep the keys you change (and base = NAME for the rest), or all of them.",
    ]
    _table(scenario, "", lines)
    return "\n".join(lines).replace("\n\n\n", "\n\n") + "\n"
