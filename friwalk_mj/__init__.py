"""friwalk-mj: a passive walker guided by braking its rear wheels, simulated in MuJoCo.

``friwalk_mj.run(scenario, out_dir=None)`` runs a scenario (``friwalk_mj.scenarios.get``,
``load``, or a registered name or scenario file as ``friwalk run`` takes it) and returns its
metrics and time series; ``friwalk_mj.load_run(DIR)`` reads a run folder back (metrics,
scenario, per-tick series).
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from friwalk_mj.loop import RunResult
    from friwalk_mj.run_folder import RunData
    from friwalk_mj.scenarios import Scenario

# A control tick does only small linear algebra, where BLAS worker threads do nothing but spin:
# measured, they cost a single run ~25 % extra CPU and made two sweep workers on two cores
# oversubscribe them. One thread, unless the user chose otherwise; this takes effect only when
# numpy has not been imported yet (the `friwalk` command, sweep workers).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")


def run(
    scenario: Scenario | str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    **options: Any,
) -> RunResult:
    """Run ``scenario`` (a ``Scenario``, or a registered name, TOML scenario file, scenario.json
    or run folder) and return its metrics and per-tick series; with ``out_dir`` also write its
    run folder. A scenario that cannot be set up is an ``InvalidParameter`` before anything is
    written. ``options`` are those of ``friwalk_mj.runner.run`` (``record``, ``spawn``,
    ``keep_series``, ``should_stop``, ``origin``, ``overwrite``, ``progress``)."""
    from friwalk_mj.runner import run as _run

    return _run(scenario, out_dir, **options)


def load_run(folder: str | os.PathLike[str]) -> RunData:
    """A run folder's metrics, scenario and per-tick series (``friwalk_mj.run_folder``)."""
    from friwalk_mj.run_folder import load_run as _load_run

    return _load_run(folder)


def __getattr__(name: str) -> Any:
    """A module of the package on first use (``friwalk_mj.scenarios.get(...)`` after ``import
    friwalk_mj``), without importing them all at ``import friwalk_mj``."""
    if not name.startswith("_"):
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["load_run", "run"]
