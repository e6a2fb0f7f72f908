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


def test_the_tree_shows_the_architecture():
    """A newcomer finds the physics, the live path and the analysis by folder name."""
    root = Path(moto_vib_ros.__file__).parent
    for folder in ("model", "model/effects", "dynamics", "dsp", "live", "ros", "recording", "analysis",
                   "analysis/diagnose"):
        assert (root / folder / "__init__.py").exists(), folder
    for path in root.rglob("*.py"):
        assert len(path.read_text().splitlines()) <= 600, path  # small modules (diagnose's are <= 400)
    for path in (root / "analysis" / "diagnose").glob("*.py"):
        assert len(path.read_text().splitlines()) <= 400, path
