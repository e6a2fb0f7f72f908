"""``moto-vib replay BAG``: publish a bag's messages with their original timing, and ``/clock``.

A stand-in for ``ros2 bag play`` (not on PyPI). Messages are published as the recorded CDR bytes, so
nothing is re-serialized; ``/clock`` carries the bag time for nodes running with ``use_sim_time``.
``--start`` and ``--duration`` play a part of the ride. With ``--wait-for-subscribers S`` (S > 0) a bag
that nobody subscribes to within S seconds is an error, and so is a replay whose every subscriber leaves
(a node that stopped): a ride played to nobody is never reported as played.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence

from moto_vib_ros import topics as T
from moto_vib_ros.cli_args import OneLineParser, error_line, number
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.recording.bagio import BagError, read_raw

RATE = number("a playback speed factor", 0.0, 1000.0, open_low=True)
CLOCK_HZ = number("a /clock rate [Hz]", 0.0, 10000.0)
WAIT_S = number("a wait [s]", 0.0, 3600.0)
OFFSET_S = number("a time from the bag's start [s]", 0.0, 1e9)
DURATION_S = number("a duration [s]", 0.0, 1e9, open_low=True)
CHECK_EVERY_S = 0.5  # how often a replay looks whether its subscribers are still there


class NoSubscriberError(RuntimeError):
    """Nobody subscribed to the replayed topics (within the wait, or any more)."""


def _ros_class(msgtype: str) -> type:
    pkg, _, name = msgtype.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def _namespace(text: str) -> str:
    parts = text.strip("/").split("/")
    if text and not all(p and (p[0].isalpha() or p[0] == "_") and p.replace("_", "").isalnum() for p in parts):
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a ROS namespace such as /bike1")
    return text


class _StopOnSignal:
    """SIGINT and SIGTERM end the replay between two messages (rclpy's own handlers would invalidate the
    context under a publish, and a publish then raises)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum = 0

    def __enter__(self) -> _StopOnSignal:
        self._old = {sig: signal.signal(sig, self._stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _stop(self, signum: int, _frame: object) -> None:
        self.signum = signum
        self.event.set()

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def replay(bag: str, rate: float = 1.0, loop: bool = False, topics: Sequence[str] | None = None,
           clock_hz: float = 100.0, wait_for_subscribers_s: float = 5.0, quiet: bool = False,
           namespace: str = "", start_s: float = 0.0, duration_s: float | None = None) -> int:
    """Publish ``bag`` (its topics under ``namespace``, if given) from ``start_s`` [s] after its first message
    for ``duration_s`` [s] (to its end when None); returns the number of messages published. SIGINT or
    SIGTERM stops it between two messages, with the same one-line summary. Raises
    :class:`NoSubscriberError` when ``wait_for_subscribers_s`` > 0 and nobody subscribes in that time, or
    every subscriber leaves while it plays."""
    with _StopOnSignal() as stop:
        return _replay(bag, rate, loop, topics, clock_hz, wait_for_subscribers_s, quiet, namespace, stop,
                       start_s, duration_s)


def _part(bag: str, messages: list, start_s: float, duration_s: float | None) -> list:
    """The messages from ``start_s`` after the first for ``duration_s`` (bag time)."""
    if start_s == 0.0 and duration_s is None:
        return messages
    t0 = min(m[2] for m in messages)
    lo = t0 + round(start_s * 1e9)
    hi = lo + round(duration_s * 1e9) if duration_s is not None else None
    part = [m for m in messages if m[2] >= lo and (hi is None or m[2] < hi)]
    if not part:
        length = (max(m[2] for m in messages) - t0) * 1e-9
        raise BagError(f"{bag}: no messages from {start_s:g} s" + (f" for {duration_s:g} s" if duration_s else "")
                       + f"; expected a part of the ride, which lasts {length:.3f} s")
    return part


# the replay's one loop (wait, play, clock, stop): long, its order is what ros2 bag play does
def _replay(bag: str, rate: float, loop: bool, topics: Sequence[str] | None, clock_hz: float,
            wait_for_subscribers_s: float, quiet: bool, namespace: str, stop: _StopOnSignal,
            start_s: float = 0.0, duration_s: float | None = None) -> int:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from moto_vib_ros.ros.rosconv import seconds_to_stamp

    if rate <= 0:
        raise MotoVibError(f"--rate: got {rate}, expected > 0")
    messages = [m for m in read_raw(bag, topics) if m[0] != T.CLOCK]
    if not messages:
        raise BagError(f"{bag}: no messages to replay" + (f" on topics {list(topics)}" if topics else ""))
    messages = _part(bag, messages, start_s, duration_s)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("moto_vib_replay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    for topic, msgtype, _, _ in messages:
        if topic not in pubs:
            if msgtype not in T.typestore().types:
                continue
            pubs[topic] = node.create_publisher(_ros_class(msgtype), T.namespaced(namespace, topic), qos)
    clock_pub = node.create_publisher(Clock, T.CLOCK, 10)

    def subscribed() -> bool:
        return any(p.get_subscription_count() for p in pubs.values())

    try:  # every way out, the refusal included, leaves through the one teardown below
        deadline = time.monotonic() + wait_for_subscribers_s
        while time.monotonic() < deadline and not subscribed():
            if stop.event.wait(0.05):
                break
        watch = wait_for_subscribers_s > 0 and not stop.event.is_set()
        if watch and not subscribed():
            raise NoSubscriberError(f"{bag}: nobody subscribed to its topics within {wait_for_subscribers_s:g} s; "
                                    "expected a node listening (is it running, under this --namespace?), or "
                                    "--wait-for-subscribers 0 to play to nobody")
        stop.event.wait(0.2 if subscribed() else 0.0)  # discovery settles
        sent = 0
        left = False
        next_check = time.monotonic() + CHECK_EVERY_S
        while not stop.event.is_set() and not left:
            t0_bag = messages[0][2]
            t0_wall = time.monotonic()
            next_clock = t0_bag
            for topic, _, t_ns, data in messages:
                due = t0_wall + (t_ns - t0_bag) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0 and stop.event.wait(delay):
                    break
                if clock_hz > 0 and t_ns >= next_clock:
                    clock_pub.publish(Clock(clock=seconds_to_stamp(t_ns * 1e-9)))
                    next_clock = t_ns + int(1e9 / clock_hz)
                pub = pubs.get(topic)
                if pub is not None:
                    pub.publish(data)
                    sent += 1
                if watch and time.monotonic() >= next_check:
                    next_check = time.monotonic() + CHECK_EVERY_S
                    if not subscribed():
                        left = True
                        break
            if not loop:
                break
        time.sleep(0.5)  # let the last messages leave before the participant goes away
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if left:
        raise NoSubscriberError(f"{bag}: every subscriber left after {sent} of {len(messages)} messages (the node "
                                "stopped?); expected it to listen to the end")
    if not quiet:
        how = f" (stopped by {signal.Signals(stop.signum).name})" if stop.signum else ""
        print(f"replayed {sent} messages from {bag}{how}")
    return sent


def main(argv: Sequence[str] | None = None) -> int:
    ap = OneLineParser(prog="moto-vib replay", description=__doc__)
    ap.add_argument("bag")
    ap.add_argument("--rate", type=RATE, default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--loop", action="store_true", help="play again from the start (stamps jump back)")
    ap.add_argument("--topics", nargs="+", help="only these topics")
    ap.add_argument("--clock-hz", type=CLOCK_HZ, default=100.0, help="/clock rate (0 = no /clock)")
    ap.add_argument("--wait-for-subscribers", type=WAIT_S, default=5.0,
                    help="wait up to this long [s] for a subscriber, an error if none comes (0: play to nobody)")
    ap.add_argument("--start", type=OFFSET_S, default=0.0, help="begin this long [s] after the bag's first message")
    ap.add_argument("--duration", type=DURATION_S, default=None, help="play this long [s] of the bag")
    ap.add_argument("--namespace", type=_namespace, default="",
                    help="publish under this namespace (a node started with __ns:=/bike1 listens there)")
    args = ap.parse_args(argv)
    try:
        replay(args.bag, args.rate, args.loop, args.topics, args.clock_hz, args.wait_for_subscribers,
               namespace=args.namespace, start_s=args.start, duration_s=args.duration)
    except ImportError as exc:
        from moto_vib_ros.ros.entry import ros_missing

        return ros_missing("moto-vib replay", exc)
    except (BagError, ValueError, NoSubscriberError) as exc:
        print(error_line("moto-vib replay", exc), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
