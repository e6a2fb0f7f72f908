"""Benchmark: the DDS floor of the live node's contract at one input sample: take one message and publish
one (what the take-loop relay of bench_node.py does) against take one and publish three (the node's
predicted seat acceleration, head acceleration and seat force per input sample).

No science runs here: the ratio is the least CPU the node can cost against the relay while it publishes
every prediction, whatever its sample path does. One process holds the stand-in sensor publisher, the
taker and a sink node that drains the outputs; all three are in both rows.

    python benchmarks/bench_publish_cost.py [--samples 20000]
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    args = ap.parse_args()
    import rclpy
    from geometry_msgs.msg import AccelStamped, PointStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from moto_vib_ros.recording.cdr import encode

    rclpy.init()
    node = rclpy.create_node("bench_publish_cost")
    sink = rclpy.create_node("bench_publish_cost_sink")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(AccelStamped, f"/bench_publish_cost/out{i}", qos) for i in range(3)]
    subs = [sink.create_subscription(AccelStamped, f"/bench_publish_cost/out{i}", lambda m: None, qos, raw=True)
            for i in range(3)]
    sensor = node.create_publisher(PointStamped, "/bench_publish_cost/in", qos)
    taker = node.create_subscription(PointStamped, "/bench_publish_cost/in", lambda m: None, qos, raw=True)
    time.sleep(1.0)  # discovery
    per = {}
    for k in (1, 3, 1, 3):  # alternating rounds: the machine drifts
        t = os.times()
        c0 = t.user + t.system
        for i in range(args.samples):
            sensor.publish(PointStamped())
            with taker.handle:
                taker.handle.take_message(taker.msg_type, True)
            for p in pubs[:k]:
                p.publish(encode("geometry_msgs/msg/AccelStamped", "", i, (0.0,) * 6))
            if i % 64 == 0:
                for s in subs:
                    with s.handle:
                        while s.handle.take_message(s.msg_type, True) is not None:
                            pass
        t = os.times()
        us = (t.user + t.system - c0) / args.samples * 1e6
        per.setdefault(k, []).append(us)
        print(f"take 1, publish {k}: {us:6.1f} us CPU per input sample")
    ratio = min(per[3]) / min(per[1])
    print(f"publish 3 / publish 1 (best rounds): {ratio:.2f}x (the node's floor against the relay, before science)")
    rclpy.shutdown()


if __name__ == "__main__":
    main()
