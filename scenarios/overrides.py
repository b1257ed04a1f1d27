"""Setting scenario fields by name: ``--set guidance.T_d=0.02``, scenario files, scenario.json.

Values are converted by the declared type of the field they address, never by evaluating code.
From the command line they are text: numbers with ``float``/``int``, booleans from true/false,
text as it is, lists in JSON or as TOML arrays (``--set path.waypoints=[[0,0],[5,0]]``, ``--set
'path.pieces=[{length = 3.0}, {length = 1.5, radius = 1.0}]'``). From a scenario file or a run's
``scenario.json`` they are typed already (TOML or JSON numbers, booleans, strings, arrays and
tables) and must match the field's type. The field's own validation then checks the value;
every error names the key and says what is allowed.

A change to the path moves the walker with it, the same from ``--set`` and from a scenario
file's ``[path]`` table: a new path (``path.waypoints`` or ``path.pieces``), or a ``path.start``
or ``path.heading`` that moves where the path starts, puts the initial pose at the new path's
start, at its start heading, unless the same ``--set`` list (or the same file) gives
``initial_pose``, which then wins. ``path.corner_radius`` alone keeps the initial pose.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, Literal

from friwalk_mj.scenarios.scenario import PathSpec, Scenario, ScenarioError

__all__ = ["build", "parse_assignment", "with_overrides", "with_values"]

# The path keys that give a path anew: the walker starts on it unless initial_pose is given.
_NEW_PATH_KEYS = frozenset({"waypoints", "pieces"})

# A value nested deeper than this is not a path, a pose or a scenario.
_MAX_DEPTH = 8


def parse_assignment(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` -> (KEY, VALUE), both stripped."""
    if not isinstance(text, str) or "=" not in text:
        raise ScenarioError(f"--set wants KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    return key.strip(), value.strip()


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _from_text(key: str, text: str, hint: Any) -> Any:
    """A field's value from command-line text."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is Literal or hint is str:
        return _typed(key, text, hint, 0)
    if origin in (typing.Union, types.UnionType):
        non_none = [a for a in args if a is not type(None)]
        if text.lower() in ("none", "null") and len(non_none) < len(args):
            return None
        return _from_text(key, text, non_none[0])
    if hint is bool:
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off"):
            return False
        raise ScenarioError(f"{key} wants a boolean (true/false), got {text!r}")
    if hint is int:
        try:
            return int(text)
        except ValueError:
            raise ScenarioError(f"{key} wants an integer, got {text!r}") from None
    if hint is float:
        try:
            return float(text)
        except ValueError:
            raise ScenarioError(f"{key} wants a number, got {text!r}") from None
    if origin is tuple:
        return _typed(key, _list_from_text(key, text, hint), hint, 0)
    raise ScenarioError(f"{key} cannot be set from the command line")


def _list_from_text(key: str, text: str, hint: Any) -> Any:
    """A list from command-line text, in JSON or as a TOML array (inline tables included)."""
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        pass
    if "\n" not in text and "\r" not in text:  # one value, not a TOML document of several keys
        try:
            return tomllib.loads(f"value = {text}")["value"]
        except (tomllib.TOMLDecodeError, RecursionError):
            pass
    items = typing.get_args(hint)
    if items and isinstance(items[0], type) and dataclasses.is_dataclass(items[0]):
        example = '[{"length": 3.0}] (JSON) or [{length = 3.0}] (TOML)'
    elif items and typing.get_origin(items[0]) is tuple:
        example = "[[0, 0], [5, 0]]"
    else:
        example = "[" + ", ".join("0" for item in items if item is not Ellipsis) + "]"
    raise ScenarioError(f"{key} wants a JSON list or a TOML array, such as {example}, got {text!r}")


def _free_value(key: str, text: str) -> float | str | bool:
    """A free mapping's value from text: a number or true/false if it reads as one, else text;
    a list or a table is refused, as from a scenario file (it would be taken for text)."""
    if text.startswith(("[", "{")):
        raise ScenarioError(
            f"{key}={text}: a parameter takes a number, text or true/false, not a list or a table"
        )
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _typed(key: str, value: Any, hint: Any, depth: int) -> Any:
    """A field's value from typed data (TOML, JSON), checked against the field's type."""
    if depth > _MAX_DEPTH:
        raise ScenarioError(f"{key}: nested more than {_MAX_DEPTH} deep")
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is Literal:
        if value not in args:
            raise ScenarioError(f"{key} must be one of {', '.join(map(str, args))}; got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return _typed(key, value, option, depth)
            except ScenarioError as error:
                errors.append(str(error))
        raise ScenarioError(errors[0])
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{key} wants true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{key} wants an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{key} wants a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{key} wants text, got {value!r}")
        return value
    if origin is tuple:
        if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
            raise ScenarioError(f"{key} wants a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_typed(f"{key}[{i}]", v, args[0], depth + 1) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(f"{key} wants {len(args)} values, got {value!r}")
        return tuple(
            _typed(f"{key}[{i}]", v, a, depth + 1)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{key} wants a table of names to values, got {value!r}")
        return {str(k): v for k, v in value.items()}
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ScenarioError(f"{key} wants a table of its fields, got {value!r}")
        return build(hint, value, key, depth + 1)
    raise ScenarioError(f"{key} cannot be set from a file")


def _replace(obj: Any, changes: dict[str, Any]) -> Any:
    """``obj`` with ``changes``, by its own ``replace`` where it defines the meaning of a change
    (a path switching from waypoints to pieces), else ``dataclasses.replace``."""
    own = getattr(obj, "replace", None)
    return own(**changes) if callable(own) else dataclasses.replace(obj, **changes)


def _unknown(key: str, names: Iterable[str]) -> ScenarioError:
    return ScenarioError(f"unknown key {key!r}; {', '.join(names)} exist there")


def build(cls: type, data: Mapping[str, Any], where: str = "", depth: int = 0) -> Any:
    """A ``cls`` dataclass from a mapping of its fields (typed values; missing ones default)."""
    names = [f.name for f in dataclasses.fields(cls)]
    hints = _hints(cls)
    values = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else str(name)
        if name not in names:
            raise _unknown(key, names)
        values[name] = _typed(key, value, hints[name], depth)
    try:
        return cls(**values)
    except ScenarioError:
        raise
    except TypeError as error:  # a required field is missing
        missing = [n for n in names if n not in values]
        raise ScenarioError(f"{where or cls.__name__}: missing {missing} ({error})") from None
    except ValueError as error:
        raise ScenarioError(f"{where}: {error}" if where else str(error)) from None


def _start_on_new_path(before: Scenario, after: Scenario, path_keys: Iterable[str]) -> Scenario:
    """``after`` with its initial pose at its path's start, at the start heading, when the
    change from ``before`` named the path keys ``path_keys`` (and not ``initial_pose``) and gave
    a new path (``waypoints`` or ``pieces``) or moved the path's start point or start heading;
    otherwise ``after`` as it is (a new ``corner_radius`` keeps the initial pose)."""
    keys = set(path_keys)
    if not keys:
        return after
    start = after.path.start_pose()
    if keys & _NEW_PATH_KEYS or start != before.path.start_pose():
        return dataclasses.replace(after, initial_pose=start)
    return after


def with_values(obj: Any, data: Mapping[str, Any], where: str = "") -> Any:
    """``obj`` (a dataclass) with the fields of a nested mapping set, the others kept: a group
    given as a table changes only the fields it names.

    For a scenario, a ``path`` table without ``initial_pose`` that gives a new path or moves
    its start also starts the walker there, as :func:`with_overrides` does."""
    names = [f.name for f in dataclasses.fields(obj)]
    hints = _hints(type(obj))
    changes = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else str(name)
        if name not in names:
            raise _unknown(key, names)
        current = getattr(obj, name)
        if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
            changes[name] = with_values(current, value, key)
        elif isinstance(current, dict) and isinstance(value, Mapping):
            changes[name] = {**current, **_typed(key, value, hints[name], 0)}
        else:
            changes[name] = _typed(key, value, hints[name], 0)
    try:
        changed = _replace(obj, changes)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as error:
        raise ScenarioError(f"{where}: {error}" if where else str(error)) from None
    path = data.get("path")
    if isinstance(obj, Scenario) and isinstance(path, Mapping) and "initial_pose" not in data:
        return _start_on_new_path(obj, changed, path)
    return changed


def _replace_path(obj: Any, parts: list[str], text: str, full_key: str) -> Any:
    hints = _hints(type(obj))
    names = [f.name for f in dataclasses.fields(obj)]
    name = parts[0]
    if name not in hints or name not in names:
        prefix = full_key[: len(full_key) - len(".".join(parts))]
        raise ScenarioError(f"unknown key {full_key!r}: {prefix}{{{', '.join(names)}}} exist here")
    current = getattr(obj, name)
    if isinstance(current, dict):  # a free mapping (controller_params): any key, any scalar
        if len(parts) != 2 or not parts[1]:
            raise ScenarioError(f"{full_key}: set one of its entries, e.g. {name}.gain=2")
        new_value = {**current, parts[1]: _free_value(full_key, text)}
    elif len(parts) == 1:
        if dataclasses.is_dataclass(current):
            raise ScenarioError(f"{full_key} is a group; set one of its fields, e.g. {full_key}.x")
        new_value = _from_text(full_key, text, hints[name])
    else:
        if not dataclasses.is_dataclass(current):
            raise ScenarioError(f"{full_key!r}: {name} has no fields")
        new_value = _replace_path(current, parts[1:], text, full_key)
    try:
        return _replace(obj, {name: new_value})
    except ScenarioError:
        raise
    except (ValueError, TypeError) as error:
        raise ScenarioError(f"{full_key}={text}: {error}") from None


def with_overrides(scenario: Scenario, overrides: Mapping[str, str] | Iterable[str]) -> Scenario:
    """Apply dotted ``KEY=VALUE`` overrides (text, converted by field type), in order; the
    path's keys (``path.*``) all at once, as a scenario file's ``[path]`` table gives them, so
    ``path.start`` may come before the ``path.pieces`` it places.

    A new path (``path.waypoints`` or ``path.pieces``), or a ``path.start`` or ``path.heading``
    that moves where the path starts, starts the walker at the new path's start, at its start
    heading, unless the same overrides give ``initial_pose`` (which then wins, in any order);
    ``path.corner_radius`` alone keeps the initial pose. A scenario file's ``[path]`` table does
    the same (:func:`with_values`).
    """
    items: Iterable[tuple[str, str]]
    if isinstance(overrides, Mapping):
        items = overrides.items()
    else:
        items = [parse_assignment(item) for item in overrides]
    before = scenario
    hints = _hints(PathSpec)
    path: dict[str, Any] = {}  # the path's fields, set together as a file's [path] table sets them
    given: list[str] = []
    pose_given = False
    for key, value in items:
        parts = key.split(".")
        if parts[0] == "path" and len(parts) == 2 and parts[1] in hints:
            path[parts[1]] = _from_text(key, value, hints[parts[1]])
            given.append(f"{key}={value}")
        else:
            scenario = _replace_path(scenario, parts, value, key)
        pose_given = pose_given or parts[0] == "initial_pose"
    if path:
        try:
            scenario = _replace(scenario, {"path": _replace(scenario.path, path)})
        except (ValueError, TypeError) as error:  # ScenarioError too: say which keys gave it
            raise ScenarioError(f"{', '.join(given)}: {error}") from None
    if pose_given:
        return scenario
    return _start_on_new_path(before, scenario, path)
