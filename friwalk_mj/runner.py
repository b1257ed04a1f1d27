"""Run a scenario and write its outputs: ``metrics.json`` and ``scenario.json`` in a run directory."""

from __future__ import annotations

import json
import os
import platform
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

from friwalk_mj.loop import RunResult, simulate
from scenarios.scenario import Scenario, to_dict

_VERSIONED = ("friwalk-mj", "mujoco", "numpy", "scipy", "filterpy", "rerun-sdk")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a run depends on."""
    versions = {"python": platform.python_version()}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically: a temporary file in the same folder, then a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            json.dump(data, handle, indent=2, allow_nan=False)
            handle.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run(
    scenario: Scenario, out_dir: str | os.PathLike[str] | None = None, *, guidance: bool = True
) -> RunResult:
    """Simulate ``scenario``; with ``out_dir``, write metrics.json and scenario.json there.

    Returns the ``RunResult`` (metrics and per-tick time series).
    """
    result = simulate(scenario, guidance=guidance)
    if out_dir is not None:
        out = Path(out_dir)
        write_json(
            out / "scenario.json",
            {
                "scenario": to_dict(scenario),
                "guidance": guidance,
                "seed": scenario.seed,
                "versions": package_versions(),
            },
        )
        write_json(out / "metrics.json", {"status": "finished", **result.metrics})
    return result
