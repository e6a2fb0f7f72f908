"""``moto-vib replay BAG``: publish a bag's messages with their original timing, and ``/clock``.

A stand-in for ``ros2 bag play`` (not on PyPI). Messages are published as the recorded CDR bytes, so
nothing is re-serialized; ``/clock`` carries the bag time for nodes running with ``use_sim_time``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from moto_vib_ros import topics as T
from moto_vib_ros.cli_args import OneLineParser, error_line, number
from moto_vib_ros.recording.bagio import TYPESTORE, BagError, read_raw

RATE = number("a playback speed factor", 0.0, 1000.0, open_low=True)
CLOCK_HZ = number("a /clock rate [Hz]", 0.0, 10000.0)
WAIT_S = number("a wait [s]", 0.0, 3600.0)


def _ros_class(msgtype: str) -> type:
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def namespaced(namespace: str, topic: str) -> str:
    """``topic`` of the contract as a node under ``namespace`` sees it (``/diagnostics``, ``/clock`` stay)."""
    if not namespace or namespace == "/" or topic in T.GLOBAL_TOPICS:
        return topic
    return "/" + namespace.strip("/") + topic


def _namespace(text: str) -> str:
    parts = text.strip("/").split("/")
    if text and not all(p and (p[0].isalpha() or p[0] == "_") and p.replace("_", "").isalnum() for p in parts):
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a ROS namespace such as /bike1")
    return text


def replay(bag: str, rate: float = 1.0, loop: bool = False, topics: Sequence[str] | None = None,
           clock_hz: float = 100.0, wait_for_subscribers_s: float = 5.0, quiet: bool = False,
           namespace: str = "") -> int:
    """Publish ``bag`` (its topics under ``namespace``, if given); returns the number of messages published."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from moto_vib_ros.ros.rosconv import seconds_to_stamp

    if rate <= 0:
        raise ValueError(f"--rate: got {rate}, expected > 0")
    messages = [m for m in read_raw(bag, topics) if m[0] != T.CLOCK]
    if not messages:
        raise BagError(f"{bag}: no messages to replay" + (f" on topics {list(topics)}" if topics else ""))
    rclpy.init(args=None)
    node = rclpy.create_node("moto_vib_replay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    for topic, msgtype, _, _ in messages:
        if topic not in pubs:
            if msgtype not in TYPESTORE.types:
                continue
            pubs[topic] = node.create_publisher(_ros_class(msgtype), namespaced(namespace, topic), qos)
    clock_pub = node.create_publisher(Clock, T.CLOCK, 10)
    deadline = time.monotonic() + wait_for_subscribers_s
    while time.monotonic() < deadline and not any(p.get_subscription_count() for p in pubs.values()):
        time.sleep(0.05)
    time.sleep(0.2 if any(p.get_subscription_count() for p in pubs.values()) else 0.0)  # let discovery settle
    sent = 0
    try:
        while True:
            t0_bag = messages[0][2]
            t0_wall = time.monotonic()
            next_clock = t0_bag
            for topic, _, t_ns, data in messages:
                due = t0_wall + (t_ns - t0_bag) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                if clock_hz > 0 and t_ns >= next_clock:
                    clock_pub.publish(Clock(clock=seconds_to_stamp(t_ns * 1e-9)))
                    next_clock = t_ns + int(1e9 / clock_hz)
                pub = pubs.get(topic)
                if pub is not None:
                    pub.publish(data)
                    sent += 1
            if not loop:
                break
        time.sleep(0.5)  # let the last messages leave before the participant goes away
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if not quiet:
        print(f"replayed {sent} messages from {bag}")
    return sent


def main(argv: Sequence[str] | None = None) -> int:
    ap = OneLineParser(prog="moto-vib replay", description=__doc__)
    ap.add_argument("bag")
    ap.add_argument("--rate", type=RATE, default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--loop", action="store_true", help="play again from the start (stamps jump back)")
    ap.add_argument("--topics", nargs="+", help="only these topics")
    ap.add_argument("--clock-hz", type=CLOCK_HZ, default=100.0, help="/clock rate (0 = no /clock)")
    ap.add_argument("--wait-for-subscribers", type=WAIT_S, default=5.0, help="wait up to this long [s]")
    ap.add_argument("--namespace", type=_namespace, default="",
                    help="publish under this namespace (a node started with __ns:=/bike1 listens there)")
    args = ap.parse_args(argv)
    try:
        replay(args.bag, args.rate, args.loop, args.topics, args.clock_hz, args.wait_for_subscribers,
               namespace=args.namespace)
    except ImportError as exc:
        from moto_vib_ros.ros.entry import ros_missing

        return ros_missing("moto-vib replay", exc)
    except (BagError, ValueError) as exc:
        print(error_line("moto-vib replay", exc), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
