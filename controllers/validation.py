"""The one exception type for bad parameters, and the checks every parameter type uses.

Every frozen parameter type validates itself in ``__post_init__`` with these helpers, so an
invalid value is refused where it is made (``dataclasses.replace`` included) with a message that
names the field, the rule and the value. Numbers must be real numbers: a ``bool`` or a string is
refused rather than coerced (``duration="60"`` is a mistake, not a number). Other real numbers
(numpy's ``int64``, ``float32``, ...) are accepted, and :func:`plain_fields` turns them into
Python's own ``int`` and ``float`` where they are stored, so that what is saved (JSON) is plain.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any


class InvalidParameter(ValueError):
    """A parameter, scenario field or input outside what is allowed; the message says what is.

    A ``ValueError`` subclass, so code that catches ``ValueError`` keeps working.
    """


def _label(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def number(where: str, name: str, value: Any) -> float:
    """``value`` as a float if it is a real number (not a bool, not a string), else InvalidParameter."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidParameter(
            f"{_label(where, name)} must be a number, got {type(value).__name__} {value!r}"
        )
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise InvalidParameter(f"{_label(where, name)} is out of range: {value!r}") from None


def finite(where: str, name: str, value: Any) -> float:
    """A finite real number."""
    x = number(where, name, value)
    if not math.isfinite(x):
        raise InvalidParameter(f"{_label(where, name)} must be finite, got {value!r}")
    return x


def positive(where: str, name: str, value: Any) -> float:
    """A finite real number > 0."""
    x = number(where, name, value)
    if not (math.isfinite(x) and x > 0.0):
        raise InvalidParameter(f"{_label(where, name)} must be finite and > 0, got {value!r}")
    return x


def non_negative(where: str, name: str, value: Any) -> float:
    """A finite real number >= 0."""
    x = number(where, name, value)
    if not (math.isfinite(x) and x >= 0.0):
        raise InvalidParameter(f"{_label(where, name)} must be finite and >= 0, got {value!r}")
    return x


def in_range(where: str, name: str, value: Any, low: float, high: float, unit: str = "") -> float:
    """A real number in the closed interval [low, high] (a physically meaningful range)."""
    x = number(where, name, value)
    if not low <= x <= high:  # also refuses NaN
        suffix = f" {unit}" if unit else ""
        raise InvalidParameter(
            f"{_label(where, name)} must lie in [{low:g}, {high:g}]{suffix}, got {value!r}"
        )
    return x


def integer(where: str, name: str, value: Any, low: int, high: int) -> int:
    """An int (not bool) in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidParameter(
            f"{_label(where, name)} must be an integer, got {type(value).__name__} {value!r}"
        )
    as_int = int(value)
    if not low <= as_int <= high:
        raise InvalidParameter(f"{_label(where, name)} must lie in [{low}, {high}], got {value!r}")
    return as_int


def up_to(where: str, name: str, value: Any, high: float, unit: str = "") -> float:
    """A real number in (0, high]: above zero and at most ``high`` (a physical bound)."""
    x = number(where, name, value)
    if not 0.0 < x <= high:  # also refuses NaN
        suffix = f" {unit}" if unit else ""
        raise InvalidParameter(
            f"{_label(where, name)} must be > 0 and at most {high:g}{suffix}, got {value!r}"
        )
    return x


def boolean(where: str, name: str, value: Any) -> bool:
    """A bool (not 0 or 1)."""
    if not isinstance(value, bool):
        raise InvalidParameter(
            f"{_label(where, name)} must be true or false, got {type(value).__name__} {value!r}"
        )
    return value


def free_params(where: str, name: str, value: Any) -> dict[str, float | str | bool]:
    """A user's piece's own parameters: a copy of a mapping of text names to finite numbers,
    text or booleans (what a scenario file, ``--set`` and the run's scenario.json carry; JSON
    has no nan or inf, so scenario.json could not give them back)."""
    label = _label(where, name)
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, int | float | str | bool) for k, v in value.items()
    ):
        raise InvalidParameter(
            f"{label} must map names to numbers, text or booleans, got {value!r}"
        )
    for key, item in value.items():
        if isinstance(item, float) and not math.isfinite(item):
            raise InvalidParameter(
                f"{label}.{key} must be a finite number (or text, or true/false), got {item!r}"
            )
    return dict(value)


def one_of(where: str, name: str, value: Any, allowed: Iterable[str]) -> str:
    """One of the ``allowed`` strings."""
    options = tuple(allowed)
    if not isinstance(value, str) or value not in options:
        raise InvalidParameter(
            f"{_label(where, name)} must be one of {', '.join(options)}; got {value!r}"
        )
    return value


def each(where: str, check: Any, obj: object, *names: str) -> None:
    """Apply ``check(where, name, value)`` to the named attributes of ``obj``."""
    for name in names:
        check(where, name, getattr(obj, name))


def within(where: str, obj: object, limits: Mapping[str, tuple[float, float, str]]) -> None:
    """Each named attribute of ``obj`` in its closed range: ``{name: (low, high, unit)}``.

    The ranges are physical bounds with room to spare (a time constant of an hour is no brake);
    they keep every accepted value one the simulation can run with.
    """
    for name, (low, high, unit) in limits.items():
        in_range(where, name, getattr(obj, name), low, high, unit)


_PLAIN_TYPES = frozenset({int, float, bool, str, type(None)})


def plain(value: Any) -> Any:
    """``value`` with every non-Python number in it (numpy's ``int64``, ``float32``, ``bool_``,
    ...) turned into a Python ``int`` (integers), ``float`` (other real numbers) or ``bool``,
    through tuples, lists, dicts and dataclasses; ``value`` itself when nothing changes."""
    kind = type(value)
    if kind in _PLAIN_TYPES:
        return value
    if kind is tuple or kind is list:
        items = [plain(item) for item in value]
        if all(new is old for new, old in zip(items, value, strict=True)):
            return value
        return kind(items)
    if kind is dict:
        entries = {key: plain(item) for key, item in value.items()}
        return value if all(entries[k] is v for k, v in value.items()) else entries
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {}
        for name in _init_fields(kind):
            old = getattr(value, name)
            new = plain(old)
            if new is not old:
                changes[name] = new
        return dataclasses.replace(value, **changes) if changes else value
    if isinstance(value, bool | str):  # subclasses of them (numpy's str_) are kept as they are
        return value
    if getattr(value, "shape", None) == () and callable(getattr(value, "item", None)):
        return plain(value.item())  # a numpy scalar (numpy's bool_ too) or 0-d array
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


_INIT_FIELDS: dict[type, tuple[str, ...]] = {}


def _init_fields(cls: type) -> tuple[str, ...]:
    """The names of a dataclass's fields that ``dataclasses.replace`` takes, looked up once."""
    names = _INIT_FIELDS.get(cls)
    if names is None:
        names = _INIT_FIELDS[cls] = tuple(f.name for f in dataclasses.fields(cls) if f.init)
    return names


def plain_fields(obj: Any) -> None:
    """Store :func:`plain` of each field of the frozen dataclass ``obj`` in place (for its
    ``__post_init__``): a numpy number given to it, or to a group under it, is saved as a Python
    number."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        new = plain(value)
        if new is not value:
            object.__setattr__(obj, f.name, new)
