"""friwalk-mj: a passive walker guided by braking its rear wheels, simulated in MuJoCo.

``friwalk_mj.run(scenario, out_dir=None)`` runs a scenario (see ``scenarios.get``) and returns
its metrics and time series.
"""

from __future__ import annotations

from typing import Any


def run(*args: Any, **kwargs: Any):
    """Run a scenario; see ``friwalk_mj.runner.run``."""
    from friwalk_mj.runner import run as _run

    return _run(*args, **kwargs)


__all__ = ["run"]
