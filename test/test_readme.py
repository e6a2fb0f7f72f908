"""The README's and the docs' commands run as written (in a scratch folder beside links to config/, bags/, examples/).

Left to other tests, and said why: the two set-up commands (this suite is one of them; CI runs the
other's parts), and the ROS lines - the node and `moto-vib replay` need the DDS middleware and run in
test/ros/test_node.py. `out/session_bag` is the main job's recording of the sample ride; here it is a
copy of that SYNTHETIC ride's input bag, which is what the commands that read it need.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from support.ros_helpers import requires_ros, ros_env

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
ROS_OR_SETUP = ("bash scripts/", "moto_vib_node ", "ros2 ", "python -m moto_vib_ros.ros.node", "moto-vib replay")


QUICK_START = re.search(r"## Quick start\n\n```bash\n(.*?)```", README, re.S).group(1)


DOCS = [ROOT / "docs" / f"{name}.md" for name in ("analysis", "model", "lab_data", "diagnosis", "robustness", "node")]


def _commands() -> list[str]:
    """The bash lines of the README, then of the docs pages, in that order (later ones read earlier outputs)."""
    out = []
    texts = [README, *(p.read_text() for p in DOCS)]
    for block in (b for text in texts for b in re.findall(r"```bash\n(.*?)```", text, re.S)):
        if block == QUICK_START:  # run as one script (node in the background) below
            continue
        for raw in block.replace("\\\n", " ").splitlines():
            line = raw.split("  #")[0].strip()
            if line and not line.startswith(ROS_OR_SETUP):
                out.append(line)
    return out


def _python_blocks() -> list[tuple[str, str]]:
    """(page, code) of every Python block of the README and the docs pages."""
    pages = [("README.md", README), *((f"docs/{p.name}", p.read_text()) for p in DOCS)]
    return [(name, code) for name, text in pages for code in re.findall(r"```python\n(.*?)```", text, re.S)]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    for name in ("config", "bags", "examples"):
        (d / name).symlink_to(ROOT / name)
    shutil.copytree(ROOT / "bags" / "iso8608_class_c", d / "out" / "session_bag")
    return d


def test_the_readme_shows_commands_beyond_set_up():
    cmds = _commands()
    assert len(cmds) >= 10 and any(c.startswith("moto-vib diagnose") for c in cmds)
    for c in cmds:
        assert "[" not in c.split("#")[0], f"not runnable as written (optional-argument brackets): {c}"


def test_readme_commands_run_as_written(scratch):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for cmd in _commands():
        argv = shlex.split(cmd)
        if argv[0] == "moto-vib":
            argv = [sys.executable, "-m", "moto_vib_ros", *argv[1:], *(["--quiet"] if argv[1] in (
                "diagnose", "import", "export") else [])]
        elif argv[0] == "python":
            argv = [sys.executable, *argv[1:]]
        run = subprocess.run(argv, cwd=scratch, env=env, capture_output=True, text=True, check=False, timeout=600)
        assert run.returncode == 0, f"{cmd}\n{run.stderr[-2000:]}"
        assert "Traceback" not in run.stderr, cmd


@requires_ros
def test_quick_start_runs_as_a_script(scratch):
    """The quick start as written: frf, the node in the background with replay waiting for it, the
    node stopped with SIGINT, then validate and diagnose of what it recorded. The two set-up commands
    are this suite and the main job; `source .venv/bin/activate` is this interpreter's folder on PATH."""
    lines = [ln for ln in QUICK_START.splitlines() if not ln.startswith(("bash scripts/", "source .venv/"))]
    assert any(ln.startswith("moto_vib_node ") and ln.rstrip().endswith("&") for ln in lines)
    env = {**ros_env(31), "MPLBACKEND": "Agg", "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    run = subprocess.run(["bash", "-euo", "pipefail", "-c", "\n".join(lines)], cwd=scratch, env=env,
                         capture_output=True, text=True, check=False, timeout=900)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-3000:]
    assert "Traceback" not in run.stderr
    from moto_vib_ros import topics as T
    from moto_vib_ros.recording.dataset import load_bag

    ride = load_bag(scratch / "out" / "quick" / "ride")
    native = load_bag(ROOT / "bags" / "iso8608_class_c")
    # replay waited for the node: every road sample was recorded (none lost at the start)
    assert ride.streams[T.ROAD_FRONT].t.size == native.streams[T.ROAD_FRONT].t.size
    assert ride.streams[T.ROAD_FRONT].t[0] == native.streams[T.ROAD_FRONT].t[0]
    quick = scratch / "out" / "quick"
    diagnosis = json.loads((quick / "diagnosis" / "diagnosis.json").read_text())
    assert [e["name"] for e in diagnosis["effects"]][:1] == ["wheelbase_delay"]
    assert (quick / "validate").is_dir() and (quick / "frf" / "frf.csv").is_file()


def test_readme_python_snippets_run(scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    blocks = _python_blocks()
    assert len(blocks) >= 2
    for page, code in blocks:
        exec(compile(code, page, "exec"), {})
