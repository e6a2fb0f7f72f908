"""Live-node benchmark: drops, latency (input stamp -> prediction received), CPU and memory.

Run: ``python benchmarks/bench_node.py [--seconds 60] [--rates 1000 5000] [--repeats 3]
[--publish-decimation 5] [--soak-minutes 0]``.
A load process publishes ``/road/front`` (SYNTHETIC sine road) stamped with the wall clock; this
process subscribes to ``/moto_vib/predicted/head_accel`` and measures ``receive time - stamp``.
Baselines, measured in the same run under the same load:

* ``take-loop relay`` - takes each input and republishes it, with the node's own input strategy
  (take until empty, then block in an rcl wait set); what rclpy, DDS and this machine cost without
  the science;
* ``executor relay`` - the same with a plain rclpy subscription callback (``rclpy.spin``).

The machine's steal time (CPU taken by the hypervisor, from /proc/stat) is printed per case: on a
shared 2-core VM it is often the largest term. DDS traffic stays on loopback.
"""

from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

LOAD = textwrap.dedent("""
    import math, struct, sys, time, rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from moto_vib_ros.recording.cdr import encode
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("bench_load")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PointStamped, "/road/front", qos)
    while pub.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(1.0)
    n_total = int(rate * seconds)
    t0 = time.monotonic()
    for k in range(n_total):
        due = t0 + k / rate
        while True:
            d = due - time.monotonic()
            if d <= 0:
                break
            time.sleep(min(d, 0.0005))
        # Pre-serialized CDR (struct-packed), published raw: the load costs little next to the node.
        z = 1e-3 * math.sin(2 * math.pi * 3.0 * k / rate)
        pub.publish(encode("geometry_msgs/msg/PointStamped", "", time.time_ns(), (0.0, 0.0, z)))
    print(n_total, flush=True)
    time.sleep(2.0)
""")

RELAY = textwrap.dedent("""
    import rclpy
    from geometry_msgs.msg import AccelStamped, PointStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    node = rclpy.create_node("bench_relay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(AccelStamped, "/moto_vib/predicted/head_accel", qos)
    def cb(m):
        out = AccelStamped(); out.header = m.header; out.accel.linear.z = m.point.z; pub.publish(out)
    node.create_subscription(PointStamped, "/road/front", cb, qos)
    try:
        rclpy.spin(node)
    except BaseException:
        pass
""")


TAKE_RELAY = textwrap.dedent("""
    import struct, rclpy
    from geometry_msgs.msg import AccelStamped, PointStamped
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from moto_vib_ros.recording.cdr import encode
    rclpy.init()
    node = rclpy.create_node("bench_take_relay")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(AccelStamped, "/moto_vib/predicted/head_accel", qos)
    sub = node.create_subscription(PointStamped, "/road/front", lambda m: None, qos, raw=True)
    wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    try:
        while rclpy.ok():
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:  # as the node's input thread: block in a wait set until a message arrives
                    wait_set.clear_entities()
                    wait_set.add_subscription(sub.handle)
                    wait_set.wait(50_000_000)
                    continue
            sec, nsec = struct.unpack_from("<iI", taken[0], 4)
            pub.publish(encode("geometry_msgs/msg/AccelStamped", "", sec * 1_000_000_000 + nsec, (0.0,) * 6))
    except BaseException:
        pass
""")


def _steal_and_total() -> tuple[int, int]:
    """Machine-wide (steal, total) CPU ticks from /proc/stat."""
    with open("/proc/stat") as fh:
        fields = [int(x) for x in fh.readline().split()[1:]]
    return fields[7] if len(fields) > 7 else 0, sum(fields[:8])


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(x) for x in fh.read().split()]
    except OSError:
        return []


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return 0.0
    return float("nan")


# Long: one case's processes (load, probe, node or relay), its sampling of CPU and steal, and its report.
def run_case(kind: str, rate: float, seconds: float, env: dict[str, str], tmp: Path,
             realtime_priority: int = 0, decimation: int = 1, record: bool = True) -> dict[str, float]:
    import rclpy
    from geometry_msgs.msg import AccelStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    if kind.startswith("node"):
        rec = tmp / f"bench_{int(rate)}_{time.time_ns()}"
        target = subprocess.Popen([sys.executable, "-m", "moto_vib_ros.ros.node", "--ros-args", "-p",
                                   f"record_dir:={rec}", "-p", "input_reliability:=reliable",
                                   "-p", f"realtime_priority:={realtime_priority}",
                                   "-p", f"publish_decimation:={decimation}",
                                   "-p", f"record:={'true' if record else 'false'}"],
                                  env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    else:
        target = subprocess.Popen([sys.executable, "-c", RELAY if kind == "relay" else TAKE_RELAY], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lat: list[float] = []
    stamps: list[int] = []
    rss: list[float] = []
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    sub_node = rclpy.create_node("bench_probe", context=ctx)

    def on_msg(data: bytes) -> None:  # raw: the stamp is read from the CDR bytes, no deserialization
        sec, nsec = struct.unpack_from("<iI", data, 4)
        stamp = sec * 1_000_000_000 + nsec
        stamps.append(stamp)
        lat.append(time.time_ns() - stamp)

    sub = sub_node.create_subscription(AccelStamped, "/moto_vib/predicted/head_accel", on_msg,
                                       QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    stop = threading.Event()

    def take_loop() -> None:
        # The probe takes messages directly (as the node does): an rclpy executor caps near 1.5 k/s here.
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, ctx.handle)
        while not stop.is_set():
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    wait_set.clear_entities()
                    wait_set.add_subscription(sub.handle)
                    wait_set.wait(50_000_000)
                    continue
            on_msg(taken[0])

    spin = threading.Thread(target=take_loop)
    spin.start()
    time.sleep(2.0)
    # the load starts once the probe is matched with the target's writer: predictions published before that
    # are lost to the probe (volatile), as 145-317 of a decimated node's were at start-up before this wait
    deadline = time.monotonic() + 30.0
    while sub.get_publisher_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    load = subprocess.Popen([sys.executable, "-c", LOAD, str(rate), str(seconds)], env=env,
                            stdout=subprocess.PIPE, text=True)
    cpu0, t0, steal0 = None, None, (0, 0)
    kids: list[int] = []

    def cpu_all() -> float:  # the target and its children (the node's recorder process)
        total = _cpu_seconds(target.pid)
        for k in kids:
            try:
                total += _cpu_seconds(k)
            except OSError:
                pass
        return total

    while load.poll() is None:
        if lat and cpu0 is None:
            kids = _children(target.pid)
            cpu0, t0, steal0 = cpu_all(), time.monotonic(), _steal_and_total()
        if cpu0 is not None:  # from the first output on, with the recorder process
            rss.append(_rss_mb(target.pid) + sum(_rss_mb(k) for k in kids))
        time.sleep(0.5)
    cpu1, t1, steal1 = cpu_all(), time.monotonic(), _steal_and_total()
    sent = int(load.stdout.read().strip() or 0)
    time.sleep(1.0)
    stop.set()
    spin.join()
    target.send_signal(2)
    try:
        target.wait(timeout=30)
    except subprocess.TimeoutExpired:
        target.kill()
    sub_node.destroy_node()
    rclpy.shutdown(context=ctx)
    node_lat: dict[str, float] = {}
    if kind.startswith("node") and record:
        from moto_vib_ros.recording.bagio import message_counts, read_messages

        node_lat["received_inputs"] = float(message_counts(rec).get("/road/front", 0))
        # the predictions the node published (its recording) that the probe did not receive: lost in between,
        # inside the run or after the probe's last one (a node still catching up when the probe stopped)
        published = {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                     for _, _, _, m in read_messages(rec, ["/moto_vib/predicted/head_accel"])}
        missed = np.array(sorted(published - set(stamps)), dtype=np.int64)
        first, last = (min(stamps), max(stamps)) if stamps else (0, 0)
        node_lat |= {"published": float(len(published)), "missed_before": float((missed < first).sum()),
                     "missed_inside": float(((missed >= first) & (missed <= last)).sum()),
                     "missed_after": float((missed > last).sum())}
        diags = [m for _, _, _, m in read_messages(rec, ["/diagnostics"])]
        for st in diags[-1].status if diags else []:
            if st.name == "moto_vib: model":
                node_lat |= {v.key.split(".", 1)[1]: float(v.value) for v in st.values
                            if v.key.startswith("latency")}
    a = np.array(lat) * 1e-6
    cpu = 100 * (cpu1 - (cpu0 or cpu1)) / max(1e-9, t1 - (t0 or t1))
    rss_a = np.array(rss)
    half = rss_a[len(rss_a) // 2 :]
    d_steal, d_total = steal1[0] - steal0[0], steal1[1] - steal0[1]
    # Every input has its prediction published, or every decimation-th one (the node counts from 1).
    expected = sent // decimation
    return {"sent": sent, "received": len(lat), "drops": expected - len(lat),
            "steal_percent": 100.0 * d_steal / d_total if d_total > 0 else float("nan"),
            "p50_ms": float(np.percentile(a, 50)) if a.size else float("nan"),
            "p99_ms": float(np.percentile(a, 99)) if a.size else float("nan"),
            "cpu_percent": cpu, **{f"node_{k}": v for k, v in node_lat.items()},
            "rss_mb_start": float(rss_a[0]) if rss_a.size else float("nan"),
            "rss_mb_end": float(rss_a[-1]) if rss_a.size else float("nan"),
            "rss_mb_slope_per_min": float(np.polyfit(np.arange(half.size) * 0.5 / 60, half, 1)[0])
            if half.size > 4 else 0.0}


def _print_case(label: str, r: dict[str, float]) -> None:
    print(f"{label:40s} {r['sent']:7d} {r['drops']:6d} {r['p50_ms']:8.3f} {r['p99_ms']:8.3f} "
          f"{r['cpu_percent']:6.1f} {r['steal_percent']:7.1f} {r['rss_mb_start']:6.1f}->{r['rss_mb_end']:<6.1f}",
          flush=True)


def _print_node_details(label: str, n: dict[str, float]) -> None:
    if "node_received_inputs" not in n:
        print(f"  {label}: not recording (drops from the probe's predictions only)")
        return
    print(f"  {label}: received {int(n['node_received_inputs'])} of {n['sent']} inputs (recorded); published "
          f"{int(n['node_published'])} predictions, of which the probe missed {int(n['node_missed_before'])} before "
          f"its first, {int(n['node_missed_inside'])} between and {int(n['node_missed_after'])} after its last")
    if "node_stamp_to_publish_p99_since_start" in n:
        print(f"    inside the node, input stamp -> publish, whole run: "
              f"p50 {n['node_stamp_to_publish_p50_since_start']:.3f} ms, "
              f"p99 {n['node_stamp_to_publish_p99_since_start']:.3f} ms, "
              f"p99.9 {n['node_stamp_to_publish_p999_since_start']:.3f} ms; processing p50 "
              f"{n['node_processing_p50']:.3f} ms, p99 {n['node_processing_p99']:.3f} ms (last 5000)")


# Long: the options, the rounds alternating the cases, and the ratios' table.
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[1000.0, 5000.0])
    ap.add_argument("--repeats", type=int, default=1,
                    help="run the cases this many times in turn; ratios are taken within each round, whose "
                         "cases are minutes apart (the machine's steal time changes over tens of minutes)")
    ap.add_argument("--soak-minutes", type=float, default=0.0, help="extra soak run at the first rate")
    ap.add_argument("--publish-decimation", type=int, default=0,
                    help="also run the node publishing every n-th prediction (its publish_decimation); drops "
                         "then count the expected sent/n predictions not received")
    ap.add_argument("--without-recording", action="store_true",
                    help="with --publish-decimation: also that node with record:=false (the input thread's cost "
                         "without the recorder process)")
    ap.add_argument("--realtime-priority", type=int, default=0,
                    help="also run the node with this SCHED_FIFO priority (its realtime_priority parameter)")
    args = ap.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(150 + os.getpid() % 50))
    os.environ.update(env)
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        print(f"# live-node benchmark, {args.seconds:g} s per case, {args.repeats} round(s); "
              "latency = receive time - input stamp")
        print(f"{'case':40s} {'sent':>7s} {'drops':>6s} {'p50 ms':>8s} {'p99 ms':>8s} {'CPU %':>6s} "
              f"{'steal %':>7s} {'RSS MB':>13s}")
        labels = {"take": "take-loop relay (baseline)", "relay": "executor relay (baseline)",
                  "node": "moto_vib node", "node_rt": f"moto_vib node, SCHED_FIFO {args.realtime_priority}",
                  "node_dec": f"moto_vib node, publish_decimation {args.publish_decimation}",
                  "node_dec_norec": f"moto_vib node, publish_decimation {args.publish_decimation}, no recording"}
        kinds = (("take", "relay", "node") + (("node_rt",) if args.realtime_priority > 0 else ())
                 + (("node_dec",) if args.publish_decimation > 1 else ())
                 + (("node_dec_norec",) if args.publish_decimation > 1 and args.without_recording else ()))
        for rate in args.rates:
            rounds = []
            for rep in range(args.repeats):
                res = {}
                for kind in kinds:
                    res[kind] = run_case(kind, rate, args.seconds, env, tmp,
                                         args.realtime_priority if kind == "node_rt" else 0,
                                         args.publish_decimation if kind.startswith("node_dec") else 1,
                                         record=kind != "node_dec_norec")
                    _print_case(f"{labels[kind]} @{rate:g} Hz" + (f" #{rep + 1}" if args.repeats > 1 else ""),
                                res[kind])
                for node_kind in kinds[2:]:
                    _print_node_details(f"{labels[node_kind]} @{rate:g} Hz", res[node_kind])
                rounds.append(res)
            for node_kind in kinds[2:]:
                for base in ("take", "relay"):
                    ratio = {q: [r[node_kind][q] / r[base][q] for r in rounds if r[base][q] > 0]
                             for q in ("p50_ms", "p99_ms", "cpu_percent")}
                    med = {q: float(np.median(v)) if v else float("nan") for q, v in ratio.items()}
                    print(f"  {labels[node_kind]} / {labels[base].split(' (')[0]} @{rate:g} Hz "
                          f"(median of {len(rounds)} round(s)): p50 {med['p50_ms']:.2f}x, "
                          f"p99 {med['p99_ms']:.2f}x, CPU {med['cpu_percent']:.2f}x")
        if args.soak_minutes > 0:
            r = run_case("node", args.rates[0], args.soak_minutes * 60, env, tmp)
            print(f"soak {args.soak_minutes:g} min @{args.rates[0]:g} Hz: drops {r['drops']}, "
                  f"p99 {r['p99_ms']:.3f} ms, steal {r['steal_percent']:.1f} %, "
                  f"RSS {r['rss_mb_start']:.1f} -> {r['rss_mb_end']:.1f} MB "
                  f"(second-half slope {r['rss_mb_slope_per_min']:+.3f} MB/min)")
            _print_node_details(f"soak @{args.rates[0]:g} Hz", r)


if __name__ == "__main__":
    main()
