"""Entry points that need ROS 2: without the ``[ros]`` extras they say how to install them, in one line."""

from __future__ import annotations

import sys

ROS_MISSING = ("{prog}: error: ROS 2 Jazzy's Python packages are not installed ({missing}); install them with "
               "pip install -e '.[ros]' (PyPI wheels), or source a Jazzy install")


def ros_missing(prog: str, exc: ImportError) -> int:
    print(ROS_MISSING.format(prog=prog, missing=exc.name or exc), file=sys.stderr)
    return 2


def node_main(argv: list[str] | None = None) -> int:
    """``moto_vib_node``: the live node."""
    try:
        from moto_vib_ros.ros.node import main
    except ImportError as exc:
        return ros_missing("moto_vib_node", exc)
    return main(argv)
