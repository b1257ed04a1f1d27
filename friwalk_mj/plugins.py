"""Controllers by name: the built-ins, and a user's own from a module or a file.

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
or file must exist too).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import re
import sys
from pathlib import Path
from typing import Any

from friwalk_mj.controllers.bangbang import BangBangController
from friwalk_mj.controllers.guidance import PaperController
from friwalk_mj.controllers.interface import ControllerFactory, Released
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.files import from_folder

BUILTIN_CONTROLLERS: dict[str, ControllerFactory] = {
    "paper": PaperController,
    "bangbang": BangBangController,
    "none": Released,
}
"""The built-in controllers by name; ``paper`` is the default."""

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

# The module attribute holding the hash of the source a controller file's module ran.
_SOURCE_HASH = "__friwalk_source_hash__"


def check_name(spec: str) -> str:
    """``spec`` if it has the form of a controller name (no import), else InvalidParameter."""
    if not isinstance(spec, str):
        raise InvalidParameter(f"controller must be a name, got {spec!r}")
    if spec in BUILTIN_CONTROLLERS:
        return spec
    target, sep, attr = spec.rpartition(":")
    if not sep or not target or not _NAME.fullmatch(attr):
        raise InvalidParameter(
            f"controller must be one of {', '.join(BUILTIN_CONTROLLERS)}, "
            f"package.module:factory or path/to/file.py:factory; got {spec!r}"
        )
    return spec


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
    target, _, attr = spec.rpartition(":")
    module = _load_file(target) if target.endswith(".py") else _import(target)
    factory = getattr(module, attr, None)
    if factory is None:
        raise InvalidParameter(f"controller {spec!r}: {target} has no {attr!r}")
    if not callable(factory):
        raise InvalidParameter(f"controller {spec!r}: {attr!r} is not callable")
    return factory


def _import(name: str) -> Any:
    try:
        return importlib.import_module(name)
    except Exception as error:
        raise InvalidParameter(
            f"controller module {name!r} does not import: {type(error).__name__}: {error}"
        ) from None


def _load_file(path: str) -> Any:
    where = from_folder(path)
    file = Path(where).resolve()
    named = repr(path) if where == path else f"{path!r} at {where}"
    if not file.is_file():
        raise InvalidParameter(f"controller file {named} does not exist")
    try:
        source = file.read_bytes()
    except OSError as error:
        raise InvalidParameter(
            f"controller file {named} cannot be read ({error.strerror or error})"
        ) from None
    # One module per file, named after its absolute path, so two files never collide; it is
    # executed again only when the file's content has changed since (the hash says).
    name = "friwalk_controller_" + hashlib.blake2b(str(file).encode(), digest_size=6).hexdigest()
    digest = hashlib.blake2b(source).hexdigest()
    loaded = sys.modules.get(name)
    if loaded is not None and getattr(loaded, _SOURCE_HASH, None) == digest:
        return loaded
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise InvalidParameter(f"controller file {named} is not a Python module")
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
            f"controller file {named} does not run: {type(error).__name__}: {error}"
        ) from None
    return module
