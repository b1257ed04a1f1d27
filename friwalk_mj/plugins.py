"""Pieces by name: the built-in controllers, and a user's own controller or person from a
module or a file.

A scenario's ``controller`` is ``paper``, ``bangbang``, ``none``, or a factory given as
``package.module:factory`` (importable) or ``path/to/file.py:factory``. A relative file path
in a scenario file is taken from that file's folder, one given on the command line or from
Python from the current folder; the scenario keeps it absolute (:func:`absolute`), so the
run's scenario.json names the file wherever the run is run again from. The factory is
called once per run with a ``controllers.interface.ControllerContext`` and returns an object
with ``step(obs)``. A file is executed once per process while it stays the same, and anew once
its content changes (an edited controller runs its new code in the same Python session; the
modules it imports are not reloaded). Because a controller is named, not pickled, the same
scenario runs the same controller in worker processes and on a Dask cluster (where the module
or file must exist too). A person of one's own is named the same way, in ``person.kind``
(:func:`load_factory`; ``friwalk_mj.people.own``).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, cast

from friwalk_mj.controllers.bangbang import BangBangController
from friwalk_mj.controllers.guidance import PaperController
from friwalk_mj.controllers.interface import ControllerFactory, Released
from friwalk_mj.controllers.validation import InvalidParameter

BUILTIN_CONTROLLERS: dict[str, ControllerFactory] = {
    "paper": PaperController,
    "bangbang": BangBangController,
    "none": Released,
}
"""The built-in controllers by name; ``paper`` is the default."""

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

# The module attribute holding the hash of the source a controller file's module ran.
_SOURCE_HASH = "__friwalk_source_hash__"


def is_factory_name(spec: object) -> bool:
    """Whether ``spec`` has the form of a factory's name, ``package.module:factory`` or
    ``path/to/file.py:factory`` (no import)."""
    if not isinstance(spec, str):
        return False
    target, sep, attr = spec.rpartition(":")
    return bool(sep and target and _NAME.fullmatch(attr))


def check_name(
    spec: str, what: str = "controller", builtins: Iterable[str] = tuple(BUILTIN_CONTROLLERS)
) -> str:
    """``spec`` if it is one of the ``builtins`` names or has the form of a factory's name (no
    import), else InvalidParameter naming ``what`` and what is allowed."""
    names = tuple(builtins)
    if not isinstance(spec, str):
        raise InvalidParameter(f"{what} must be a name, got {spec!r}")
    if spec not in names and not is_factory_name(spec):
        raise InvalidParameter(
            f"{what} must be one of {', '.join(names)}, "
            f"package.module:factory or path/to/file.py:factory; got {spec!r}"
        )
    return spec


def from_folder(path: str, folder: str | os.PathLike[str] | None = None) -> str:
    """The file ``path`` as an absolute path: a relative one is taken from ``folder`` (the
    current folder when None), an absolute one is returned as it is."""
    if os.path.isabs(path):
        return path
    return os.path.abspath(os.path.join(os.fspath(folder), path) if folder is not None else path)


def absolute(spec: str, folder: str | os.PathLike[str] | None = None) -> str:
    """The controller name ``spec`` with a relative file path (``path/to/file.py:factory``)
    taken from ``folder`` (the current folder when None); a built-in name, an importable
    ``package.module:factory`` and a name of no known form are returned as they are."""
    if not isinstance(spec, str) or spec in BUILTIN_CONTROLLERS:
        return spec
    target, sep, attr = spec.rpartition(":")
    if not sep or not target.endswith(".py"):
        return spec
    return f"{from_folder(target, folder)}:{attr}"


def resolve(spec: str) -> ControllerFactory:
    """The factory the controller name ``spec`` names (imported on first use).

    Raises:
        InvalidParameter: an unknown built-in, a module or file that does not import, or a
            factory that is missing or not callable, saying which.
    """
    check_name(spec)
    if spec in BUILTIN_CONTROLLERS:
        return BUILTIN_CONTROLLERS[spec]
    return load_factory(spec, "controller")


def load_factory(spec: str, what: str) -> Callable[..., Any]:
    """The factory a user's ``package.module:factory`` or ``path/to/file.py:factory`` names
    (imported on first use; a file again once its content changes).

    Raises:
        InvalidParameter: a module or file that does not import, or a factory that is missing
            or not callable, naming ``what`` (``controller``, ``person``) and saying which.
    """
    target, _, attr = spec.rpartition(":")
    module = _load_file(target, what) if target.endswith(".py") else _import(target, what)
    factory = getattr(module, attr, None)
    if factory is None:
        raise InvalidParameter(f"{what} {spec!r}: {target} has no {attr!r}")
    if not callable(factory):
        raise InvalidParameter(f"{what} {spec!r}: {attr!r} is not callable")
    return cast(Callable[..., Any], factory)


def _import(name: str, what: str) -> Any:
    try:
        return importlib.import_module(name)
    except Exception as error:
        raise InvalidParameter(
            f"{what} module {name!r} does not import: {type(error).__name__}: {error}"
        ) from None


def _load_file(path: str, what: str) -> Any:
    where = from_folder(path)
    file = Path(where).resolve()
    named = repr(path) if where == path else f"{path!r} at {where}"
    if not file.is_file():
        raise InvalidParameter(f"{what} file {named} does not exist")
    try:
        source = file.read_bytes()
    except OSError as error:
        raise InvalidParameter(
            f"{what} file {named} cannot be read ({error.strerror or error})"
        ) from None
    # One module per file, named after its absolute path, so two files never collide; it is
    # executed again only when the file's content has changed since (the hash says).
    name = "friwalk_plugin_" + hashlib.blake2b(str(file).encode(), digest_size=6).hexdigest()
    digest = hashlib.blake2b(source).hexdigest()
    loaded = sys.modules.get(name)
    if loaded is not None and getattr(loaded, _SOURCE_HASH, None) == digest:
        return loaded
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise InvalidParameter(f"{what} file {named} is not a Python module")
    module = importlib.util.module_from_spec(spec)
    setattr(module, _SOURCE_HASH, digest)
    sys.modules[name] = module  # while it runs too: a dataclass in it looks its module up
    try:
        # The bytes hashed, not the file again (it may change meanwhile) nor a cached bytecode
        # (stale after an edit that keeps the file's size within the same second).
        exec(compile(source, str(file), "exec", dont_inherit=True), module.__dict__)
    except Exception as error:
        if loaded is None:
            del sys.modules[name]
        else:
            sys.modules[name] = loaded
        raise InvalidParameter(
            f"{what} file {named} does not run: {type(error).__name__}: {error}"
        ) from None
    return module
