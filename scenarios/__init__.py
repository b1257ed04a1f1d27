"""Named, runnable scenarios: ``scenarios.get(name)``, ``scenarios.names()``, ``scenarios.load``.

Each built-in entry is a small factory returning a frozen ``Scenario``; generic tests iterate the
registry, so a scenario added here is tested for free. A lab's own scenario files join the
registry from folders: every ``*.toml`` in a folder given to :func:`add_folder` (``friwalk
--scenarios-dir DIR``) or listed in the ``FRIWALK_SCENARIOS`` environment variable (folders
separated by ``os.pathsep``) is registered under its file name without ``.toml``.
:func:`load` takes a name, a scenario file or a run folder; :func:`entries` lists them all with
their descriptions, a file that does not load with its error. Importing this package loads no
MuJoCo.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

from friwalk_mj.scenarios.beyond import (
    hallway_right_angles,
    lazy_person,
    noisy_localisation,
    ramp_friction_payload,
    s_curve,
)
from friwalk_mj.scenarios.files import (
    BaseCycle,
    VersionMismatch,
    is_file_source,
    read_run,
    read_toml,
    to_toml,
)
from friwalk_mj.scenarios.overrides import parse_assignment, with_overrides, with_values
from friwalk_mj.scenarios.paper import (
    paper_cooperative,
    paper_cooperative_tight,
    paper_uncooperative,
)
from friwalk_mj.scenarios.people import (
    corner_cutting_person,
    drifting_person,
    older_adults_hallway,
    older_adults_paper_path,
    rollator_users_hallway,
    rollator_users_paper_path,
    stop_and_go_person,
)
from friwalk_mj.scenarios.scenario import (
    PathPiece,
    PathSpec,
    Scenario,
    ScenarioError,
    to_dict,
)

DEFAULT = "paper-cooperative"

_REGISTRY: dict[str, Callable[[], Scenario]] = {
    "paper-cooperative": paper_cooperative,
    "paper-cooperative-tight": paper_cooperative_tight,
    "paper-uncooperative": paper_uncooperative,
    "hallway-right-angles": hallway_right_angles,
    "ramp-friction-payload": ramp_friction_payload,
    "lazy-person": lazy_person,
    "s-curve": s_curve,
    "noisy-localisation": noisy_localisation,
    "older-adults-paper-path": older_adults_paper_path,
    "older-adults-hallway": older_adults_hallway,
    "rollator-users-paper-path": rollator_users_paper_path,
    "rollator-users-hallway": rollator_users_hallway,
    "drifting-person": drifting_person,
    "corner-cutting-person": corner_cutting_person,
    "stop-and-go-person": stop_and_go_person,
}


FOLDERS_VARIABLE = "FRIWALK_SCENARIOS"
_folders: list[Path] = []


def add_folder(folder: str | os.PathLike[str]) -> None:
    """Register every ``*.toml`` in ``folder`` as a scenario named after its file."""
    path = Path(folder)
    if not path.is_dir():
        raise ScenarioError(f"scenarios folder {str(path)!r} is not a folder")
    if path.resolve() not in [f.resolve() for f in _folders]:
        _folders.append(path)


def folders() -> list[Path]:
    """The scenario folders: those of ``FRIWALK_SCENARIOS``, then those added."""
    listed = [Path(p) for p in os.environ.get(FOLDERS_VARIABLE, "").split(os.pathsep) if p]
    for path in listed:
        if not path.is_dir():
            raise ScenarioError(f"{FOLDERS_VARIABLE} lists {str(path)!r}, which is not a folder")
    return [*listed, *_folders]


def _files() -> dict[str, Path]:
    """Scenario files of the folders, by name; a name given twice is refused."""
    found: dict[str, Path] = {}
    for folder in folders():
        for file in sorted(folder.glob("*.toml")):
            name = file.stem
            if name in _REGISTRY:
                raise ScenarioError(
                    f"{file} has the name of the built-in scenario {name!r}; rename the file"
                )
            if name in found and found[name].resolve() != file.resolve():
                raise ScenarioError(f"scenario {name!r} is both {found[name]} and {file}")
            found[name] = file
    return found


def names() -> list[str]:
    """Registered scenario names: the built-in ones in registration order, then the files."""
    return [*_REGISTRY, *_files()]


def source(name: str) -> Path | None:
    """The file a registered scenario comes from, None for a built-in one."""
    return None if name in _REGISTRY else _files().get(name)


def get(name: str) -> Scenario:
    """A fresh copy of the named scenario; ScenarioError lists the names that exist."""
    factory = _REGISTRY.get(name) if isinstance(name, str) else None
    if factory is not None:
        return factory()
    file = _files().get(name) if isinstance(name, str) else None
    if file is not None:
        return read_toml(file)
    raise ScenarioError(f"unknown scenario {name!r}; choose one of: {', '.join(names())}")


@dataclasses.dataclass(frozen=True)
class Entry:
    """One registered scenario, as ``friwalk list`` shows it.

    Attributes:
        name: the registered name.
        description: the scenario's one line; empty when its file does not load.
        source: the file it comes from, None for a built-in scenario.
        error: why its file does not load (what ``get(name)`` raises), None when it loads.
    """

    name: str
    description: str
    source: Path | None
    error: str | None = None


def entries() -> list[Entry]:
    """Every registered scenario in the order of :func:`names`, with its description: a file
    that does not load is an entry with its error, so the other files are still listed.

    Raises:
        ScenarioError: the folders themselves do not fit (see :func:`names`).
    """
    listed = []
    for name in names():
        where = source(name)
        try:
            listed.append(Entry(name, get(name).description, where))
        except ScenarioError as error:
            listed.append(Entry(name, "", where, str(error)))
    return listed


def load(name_or_file: str | os.PathLike[str]) -> Scenario:
    """A scenario from a registered name, a TOML scenario file, a run's ``scenario.json`` or
    its run folder."""
    text = os.fspath(name_or_file)
    if isinstance(text, str) and text in names():
        return get(text)
    path = Path(text)
    if path.suffix.lower() == ".toml":
        return read_toml(path)
    if path.suffix.lower() == ".json" or path.is_dir():
        return read_run(path)
    raise ScenarioError(
        f"unknown scenario {text!r}: not a registered name ({', '.join(names())}), "
        "nor a .toml scenario file, a scenario.json or a run folder"
    )


__all__ = [
    "DEFAULT",
    "FOLDERS_VARIABLE",
    "BaseCycle",
    "Entry",
    "PathPiece",
    "PathSpec",
    "Scenario",
    "ScenarioError",
    "VersionMismatch",
    "add_folder",
    "entries",
    "folders",
    "get",
    "is_file_source",
    "load",
    "names",
    "parse_assignment",
    "read_run",
    "read_toml",
    "source",
    "to_dict",
    "to_toml",
    "with_overrides",
    "with_values",
]
