"""The package as a Jazzy user meets it: `colcon build` installs what `ros2 run` / `ros2 launch` need,
`moto-vib` is on PATH after sourcing the workspace, package.xml names every library the code imports,
and the launch file passes its arguments to the node.

colcon-core and colcon-ros come from PyPI (the [test] extra); `launch` and `launch_ros` do not, so the
launch file is always run against small recording doubles of their classes (labelled below), with the real
ament_index_python resolving the share folder of the colcon install; where the real launch and launch_ros
are importable (a Jazzy install, or both built from source), two namespaced launches are also run with
them and checked on the ROS graph.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from moto_vib_ros.dynamics.statespace import MODES
from moto_vib_ros.live.parameters import NODE_PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
COLCON = shutil.which("colcon") or str(Path(sys.executable).with_name("colcon"))
# The rosdep key of each library the package imports (ROS packages are keys under their own name).
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "rosbags": "python3-rosbags-pip",
               "mcap": "python3-mcap-pip", "zstandard": "python3-zstandard", "lz4": "python3-lz4",
               "markdown": "python3-markdown", "threadpoolctl": "python3-threadpoolctl"}
OPTIONAL = {"pandas", "pyarrow", "nptdms", "asammdf", "tables", "foxglove", "distributed"}  # extras: data, lab,
# foxglove, fleet
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "sensor_msgs", "geometry_msgs", "std_msgs",
                "diagnostic_msgs", "rosgraph_msgs", "ament_index_python", "launch", "launch_ros"}


def _imports(paths) -> set[str]:
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(Path(path).read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_package_xml_names_every_library_the_code_imports():
    xml = ET.parse(ROOT / "package.xml").getroot()
    deps = {e.text for e in xml if e.tag in ("depend", "exec_depend")}
    stdlib = set(sys.stdlib_module_names) | {"moto_vib_ros"}
    used = _imports([*ROOT.glob("moto_vib_ros/**/*.py"), *ROOT.glob("launch/*.py")]) - stdlib - OPTIONAL
    assert used <= set(ROSDEP_KEYS) | ROS_PACKAGES, used - set(ROSDEP_KEYS) - ROS_PACKAGES
    expected = {ROSDEP_KEYS.get(name, name) for name in used}
    assert expected <= deps, expected - deps
    assert xml.find("export/build_type").text == "ament_python"
    # the -pip keys are defined in the shipped rosdep file, in the format rosdep reads
    rules = yaml.safe_load((ROOT / "rosdep" / "moto_vib_ros.yaml").read_text())
    for key in (k for k in deps if k.endswith("-pip")):
        pkg = key.removeprefix("python3-").removesuffix("-pip")
        assert rules[key]["ubuntu"]["pip"]["packages"] == [pkg], key


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    if not Path(COLCON).exists():
        pytest.skip("colcon not installed (the [test] extra has it)")
    ws = tmp_path_factory.mktemp("ws")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for name in files:
        if (ROOT / name).is_file():
            dest = ws / "src" / "moto_vib_ros" / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON", "AMENT"))}
    run = subprocess.run([COLCON, "build", "--base-paths", "src"], cwd=ws, env=env, capture_output=True,
                         text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return ws / "install"


def test_colcon_build_installs_what_ros2_run_and_launch_need(colcon_install):
    prefix = colcon_install / "moto_vib_ros"
    share = prefix / "share" / "moto_vib_ros"
    for rel in ("package.xml", "launch/moto_vib.launch.py", "config/moto_vib_node.yaml", "config/paper_model.yaml",
                "config/references/iso5982_2001_annex_c_sth.csv", "bags/iso8608_class_c/metadata.yaml"):
        assert (share / rel).is_file(), rel
    assert (colcon_install / "moto_vib_ros" / "share" / "ament_index" / "resource_index" / "packages" /
            "moto_vib_ros").is_file()
    for exe in ("moto_vib_node", "moto-vib"):  # `ros2 run moto_vib_ros <exe>` looks in lib/<package>
        assert os.access(prefix / "lib" / "moto_vib_ros" / exe, os.X_OK), exe
    # `moto-vib` on PATH after sourcing the workspace, running the installed package
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    script = (f". {colcon_install}/setup.sh && command -v moto-vib && moto-vib --version && "
              "python -c 'import moto_vib_ros; print(moto_vib_ros.__file__)'")
    run = subprocess.run(["sh", "-c", script], cwd=colcon_install, env=env, capture_output=True, text=True,
                         timeout=120, check=False)  # not from the checkout, whose package `python -c` would find
    assert run.returncode == 0, run.stderr
    where, version, module = run.stdout.split("\n")[:3]
    assert where == str(prefix / "bin" / "moto-vib") and version.startswith("moto-vib ")
    assert module.startswith(str(prefix))


class _Recorded:
    """TEST DOUBLE of a launch / launch_ros class: records its constructor arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch_modules() -> dict[str, types.ModuleType]:
    mods = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
        "launch_ros.parameter_descriptions")}
    kinds = {"launch": ["LaunchDescription"], "launch.actions": ["DeclareLaunchArgument"],
             "launch.substitutions": ["LaunchConfiguration"], "launch_ros.actions": ["Node"],
             "launch_ros.parameter_descriptions": ["ParameterValue"]}
    for module, classes in kinds.items():
        for cls in classes:
            setattr(mods[module], cls, type(cls, (_Recorded,), {}))
    return mods


def test_launch_file_declares_its_arguments_and_passes_them_to_the_node(colcon_install, monkeypatch):
    share_launch = colcon_install / "moto_vib_ros" / "share" / "moto_vib_ros" / "launch" / "moto_vib.launch.py"
    for name, mod in _fake_launch_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(colcon_install / "moto_vib_ros"))
    namespace: dict = {}
    exec(compile(share_launch.read_text(), str(share_launch), "exec"), namespace)
    desc = namespace["generate_launch_description"]()
    entities = desc.args[0]
    declared = {e.args[0]: e.kwargs for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    assert set(declared) == {"mode", "model", "record_dir", "use_sim_time", "namespace", "params_file"}
    assert declared["mode"]["choices"] == list(MODES)
    defaults = {p.name: p.default for p in NODE_PARAMETERS}
    assert declared["mode"]["default_value"] == defaults["mode"] and declared["model"]["default_value"] == ""
    params_file = Path(declared["params_file"]["default_value"])
    assert params_file.is_file() and params_file.is_relative_to(colcon_install)  # the installed file
    node = next(e for e in entities if type(e).__name__ == "Node")
    assert node.kwargs["package"] == "moto_vib_ros" and node.kwargs["executable"] == "moto_vib_node"
    assert node.kwargs["namespace"].args == ("namespace",)
    params = node.kwargs["parameters"]
    assert params[0].args == ("params_file",)
    for key in ("mode", "model", "record_dir", "use_sim_time"):
        assert params[1][key].args[0].args == (key,), key  # ParameterValue(LaunchConfiguration(key))
    assert params[1]["use_sim_time"].kwargs["value_type"] is bool


LAUNCH_RUNNER = """
import sys
from launch import LaunchDescription, LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource
# what `ros2 launch <file> name:=value ...` does (ros2launch.api.launch_a_launch_file)
path, *pairs = sys.argv[1:]
service = LaunchService(argv=pairs, noninteractive=True)
service.include_launch_description(LaunchDescription([IncludeLaunchDescription(
    AnyLaunchDescriptionSource(path), launch_arguments=[tuple(p.split(":=", 1)) for p in pairs])]))
sys.exit(service.run())
"""


def _real_launch_available() -> bool:
    try:
        import launch  # noqa: F401
        import launch_ros.actions  # noqa: F401
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _real_launch_available(), reason="the real launch / launch_ros are not installed (they "
                    "are not on PyPI: a Jazzy install, or both built from source, has them)")
def test_namespaced_launches_give_distinct_node_names(colcon_install, tmp_path):
    """Two bikes launched with the real launch API (namespace:=bike1 and namespace:=bike2, one ROS domain):
    four distinct nodes in the graph, each bike's topics under its namespace, and a clean stop on SIGINT that
    closes each bike's recording."""
    import signal
    import time

    import rclpy

    from support.ros_helpers import probe_node, ros_env

    env = ros_env(11)
    env["ROS_LOG_DIR"] = str(tmp_path / "log")
    env["PATH"] = f"{Path(sys.executable).parent}:{env['PATH']}"
    share_launch = colcon_install / "moto_vib_ros" / "share" / "moto_vib_ros" / "launch" / "moto_vib.launch.py"
    launches = {}
    for bike in ("bike1", "bike2"):
        script = f'. "{colcon_install}/setup.sh" && exec python -c "$0" "$@"'
        launches[bike] = subprocess.Popen(
            ["sh", "-c", script, LAUNCH_RUNNER, str(share_launch), f"namespace:={bike}",
             f"record_dir:={tmp_path / bike}"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True)
    expected = [("moto_vib", "/bike1"), ("moto_vib", "/bike2"), ("moto_vib_inputs", "/bike1"),
                ("moto_vib_inputs", "/bike2")]
    try:
        with probe_node(env, "launch_probe") as probe:
            deadline = time.monotonic() + 90
            names: list = []
            while time.monotonic() < deadline and all(p.poll() is None for p in launches.values()):
                rclpy.spin_once(probe, timeout_sec=0.2)
                names = sorted(n for n in probe.get_node_names_and_namespaces() if n[1] in ("/bike1", "/bike2"))
                topics = dict(probe.get_topic_names_and_types())
                if names == expected and all(f"/{b}/moto_vib/predicted/seat_accel" in topics for b in launches):
                    break
            assert names == expected, names
            assert "/moto_vib/predicted/seat_accel" not in topics and "/bike1/road/front" in topics
    finally:
        outs = {}
        for proc in launches.values():
            proc.send_signal(signal.SIGINT)  # Ctrl-C: launch passes SIGINT on to its node
        for bike, proc in launches.items():
            try:
                outs[bike], _ = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                outs[bike], _ = proc.communicate()
    for bike, proc in launches.items():
        assert proc.returncode == 0 and "Traceback" not in outs[bike], outs[bike][-3000:]
        meta = yaml.safe_load((tmp_path / bike / "metadata.yaml").read_text())
        assert meta["rosbag2_bagfile_information"]["storage_identifier"] == "mcap", bike
