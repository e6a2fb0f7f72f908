"""The architecture holds: the science imports without ROS, and matplotlib only in figure modules.

(The ruff rule TID251 in pyproject.toml says the same of the source; this checks what importing does.)
"""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import moto_vib_ros

ROS_PACKAGES = ("rclpy", "builtin_interfaces", "geometry_msgs", "sensor_msgs", "std_msgs", "diagnostic_msgs",
                "rosgraph_msgs", "rcl_interfaces")


def _modules() -> list[str]:
    root = Path(moto_vib_ros.__file__).parent
    names = [m.name for m in pkgutil.walk_packages([str(root)], "moto_vib_ros.")]
    return [n for n in names if not n.startswith("moto_vib_ros.ros") and not n.endswith("figures")
            and n != "moto_vib_ros.__main__"]


def test_every_module_but_the_ros_adapter_imports_without_ros_and_matplotlib():
    modules = _modules()
    assert "moto_vib_ros.model.realisation" in modules and "moto_vib_ros.analysis.diagnose.selection" in modules
    code = f"""
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {ROS_PACKAGES!r}:
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
for m in {modules!r}:
    importlib.import_module(m)
loaded = sorted({{k.split('.')[0] for k in sys.modules}} & ({set(ROS_PACKAGES)!r} | {{'matplotlib'}}))
print('LOADED', loaded)
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "LOADED []" in run.stdout, run.stdout


# The floors, lowest first: a package imports only from its own floor and those below (the contract modules
# at the package's root are the ground floor, the CLI the roof).
FLOORS = ("dsp", "model", "dynamics", "recording", "live", "synthetic", "analysis", "ros")
GROUND = ("topics", "errors", "outputs", "progress", "cli_args")


def _imported_packages(path: Path) -> set[str]:
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module else
                 [a.name for a in node.names] if isinstance(node, ast.Import) else [])
        for name in names:
            parts = name.split(".")
            if parts[0] != "moto_vib_ros":
                continue
            if len(parts) == 1:  # from moto_vib_ros import topics
                parts += [a.name for a in node.names][:1]
            out.add(parts[1])
    return out


def test_no_import_runs_back_up_a_floor():
    root = Path(moto_vib_ros.__file__).parent
    assert set(FLOORS) == {p.name for p in root.iterdir() if (p / "__init__.py").exists()}
    for floor, package in enumerate(FLOORS):
        for path in (root / package).rglob("*.py"):
            for imported in _imported_packages(path) - {package}:
                assert imported in GROUND or (imported in FLOORS and FLOORS.index(imported) < floor), (
                    f"{path.relative_to(root)} imports {imported}, a floor above {package}")
    for name in GROUND:
        assert _imported_packages(root / f"{name}.py") <= set(GROUND), name


def test_the_tree_shows_the_architecture():
    """A newcomer finds the physics, the live path and the analysis by folder name."""
    root = Path(moto_vib_ros.__file__).parent
    for folder in ("model", "model/effects", "dynamics", "dsp", "live", "ros", "recording", "synthetic", "analysis",
                   "analysis/diagnose", "analysis/diagnose/kinds"):
        assert (root / folder / "__init__.py").exists(), folder
    for path in root.rglob("*.py"):
        assert len(path.read_text().splitlines()) <= 600, path  # small modules (diagnose's are <= 400)
    for path in (root / "analysis" / "diagnose").glob("*.py"):
        assert len(path.read_text().splitlines()) <= 400, path
