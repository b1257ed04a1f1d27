"""The layers point one way: maths <- simulation <- scenarios <- applications.

- maths (``friwalk_mj.controllers``): numpy and scipy only, nothing else of the project;
- simulation (plants, people, sensors, faults, the on-board computer, the controllers by name,
  the loop, metrics, recordings and Parquet series, package versions): the maths and each other, never the scenarios or an
  application;
- scenarios (schema and registry): the maths and the simulation's parameter types;
- applications (assembly, cli, runner, compare, reproduce, sweep, benchmarks): anything.

Checked on the source (every import statement, also those inside functions), and by importing
the scenario schema and every parameter type in a fresh interpreter without MuJoCo being loaded.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FOLDERS = {
    "friwalk_mj.controllers": REPO / "controllers",
    "friwalk_mj.scenarios": REPO / "scenarios",
    "friwalk_mj.benchmarks": REPO / "benchmarks",
    "friwalk_mj": REPO / "friwalk_mj",
}
SIMULATION = {
    "friwalk_mj.plant",
    "friwalk_mj.unicycle",
    "friwalk_mj.mujoco_plant",
    "friwalk_mj.model",
    "friwalk_mj.walker_spec",
    "friwalk_mj.geometry",
    "friwalk_mj.people",
    "friwalk_mj.sensors",
    "friwalk_mj.faults",
    "friwalk_mj.onboard",
    "friwalk_mj.records",
    "friwalk_mj.loop",
    "friwalk_mj.batch",
    "friwalk_mj.metrics",
    "friwalk_mj.recording",
    "friwalk_mj.timeseries",
    "friwalk_mj.versions",
    "friwalk_mj.plugins",
    "friwalk_mj.models",
}
MATHS_THIRD_PARTY = {"numpy", "scipy"}


def _modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def _layer(module: str) -> str:
    if module.startswith("friwalk_mj.controllers"):
        return "maths"
    if module == "friwalk_mj.scenarios" or module.startswith("friwalk_mj.scenarios."):
        return "scenarios"
    if any(module == name or module.startswith(name + ".") for name in SIMULATION):
        return "simulation"  # a simulation module, or a module of a simulation package
    return "applications"


ALLOWED = {
    "maths": {"maths"},
    "simulation": {"maths", "simulation"},
    "scenarios": {"maths", "simulation", "scenarios"},
    "applications": {"maths", "simulation", "scenarios", "applications"},
}


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module an imported name belongs to (the longest known prefix)."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def _violations(modules: dict[str, Path]) -> list[str]:
    wrong = []
    for module, path in modules.items():
        layer = _layer(module)
        for name in _imports(path):
            if name == "friwalk_mj" or name.startswith("friwalk_mj."):
                target = _resolve(name, modules)
                if target is None or target == "friwalk_mj":
                    continue  # the top package itself (lazy entry points)
                if _layer(target) not in ALLOWED[layer]:
                    wrong.append(f"{module} ({layer}) imports {target} ({_layer(target)})")
            elif layer == "maths":
                top = name.split(".")[0]
                stdlib = top in sys.stdlib_module_names
                if not (stdlib or top in MATHS_THIRD_PARTY or top == "__future__"):
                    wrong.append(f"{module} (maths) imports {name}")
    return wrong


def test_every_import_points_down_the_layers() -> None:
    modules = _modules()
    assert len(modules) > 30, "the module scan found too little"
    wrong = _violations(modules)
    assert not wrong, "\n".join(wrong)


def test_the_layer_check_catches_an_upward_import(tmp_path: Path) -> None:
    """A simulation module importing the scenarios, inside a function, and maths importing
    mujoco are both caught: the check is not vacuous."""
    loop = tmp_path / "loop.py"
    loop.write_text("def f():\n    from friwalk_mj.scenarios.scenario import Scenario\n")
    maths = tmp_path / "maths.py"
    maths.write_text("import mujoco\n")
    modules = _modules() | {"friwalk_mj.loop": loop, "friwalk_mj.controllers.path": maths}
    wrong = _violations(modules)
    assert any(
        w.startswith("friwalk_mj.loop (simulation) imports friwalk_mj.scenarios") for w in wrong
    )
    assert "friwalk_mj.controllers.path (maths) imports mujoco" in wrong


@pytest.mark.parametrize(
    "imports",
    [
        "import friwalk_mj.scenarios",
        "import friwalk_mj\nfriwalk_mj.scenarios.get('paper-cooperative')",  # on first use
        "from friwalk_mj.scenarios import get, names, with_overrides, to_dict",
        "import friwalk_mj.people, friwalk_mj.sensors, friwalk_mj.faults, friwalk_mj.walker_spec",
        "import friwalk_mj.controllers.guidance, friwalk_mj.controllers.monitor",
        "import friwalk_mj.controllers.estimation, friwalk_mj.controllers.brakes",
    ],
)
def test_the_schema_and_parameter_types_import_without_mujoco(imports: str) -> None:
    code = f"import sys\n{imports}\nassert 'mujoco' not in sys.modules, sorted(sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
