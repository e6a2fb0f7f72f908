"""Helpers for tests that run real ROS 2 processes (node, replay) on this machine only."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def ros_available() -> bool:
    try:
        import rclpy  # noqa: F401
    except ImportError:
        return False
    return True


requires_ros = pytest.mark.skipif(not ros_available(), reason="rclpy (ros-jazzy wheels) not installed")


def ros_env(tag: int) -> dict[str, str]:
    """Environment for ROS processes: loopback discovery, a domain of this test's own (``tag`` < 50; each of two
    pytest-xdist workers draws from its own half of domains 100-199, so tests running side by side never meet)."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    half = int(worker[2:]) % 2 if worker[2:].isdigit() else 0
    env["ROS_DOMAIN_ID"] = str(100 + 50 * half + (os.getpid() * 7 + tag) % 50)
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


@contextlib.contextmanager
def process_ros_env(env: dict[str, str]):
    """This test process in the ROS domain and discovery range of ``env`` (as its own ROS processes), restored
    after."""
    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: env[k] for k in keys})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def probe_node(env: dict[str, str], name: str):
    """An rclpy node of this test process that sees the graph of the processes started with ``env``."""
    import rclpy

    with process_ros_env(env):
        rclpy.init(args=None)
        node = rclpy.create_node(name)
        try:
            yield node
        finally:
            node.destroy_node()
            rclpy.shutdown()


def start_node(record_dir: Path, env: dict[str, str], *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "moto_vib_ros.ros.node", "--ros-args", "-p", f"record_dir:={record_dir}"]
    for p in params:
        args += ["-p", p]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 30
    while not (record_dir / "metadata.yaml").exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            out = proc.stdout.read() if proc.stdout else ""
            raise RuntimeError(f"node did not start: {out}")
        time.sleep(0.1)
    return proc


def stop_node(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 30.0) -> str:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGUSR1)  # the node dumps every thread's stack (faulthandler) before the kill
        time.sleep(2.0)
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"the node did not stop within {timeout:g} s of signal {sig}; its output and "
                             f"stacks:\n{(out or '')[-6000:]}") from None
    return out or ""
