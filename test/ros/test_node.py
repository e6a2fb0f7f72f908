"""End to end with real processes: replay -> node -> recording (ROS 2 Jazzy from the PyPI wheels)."""

# Over 400 lines: every test of the real node and replay processes, sharing their publisher scripts and DDS helpers.
from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal as sps

from moto_vib_ros import topics as T
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import road_state_space
from moto_vib_ros.model import load_model, package_share
from moto_vib_ros.recording.bagio import read_messages
from moto_vib_ros.recording.dataset import load_bag
from moto_vib_ros.recording.recover import recover_bag
from moto_vib_ros.synthetic.sample_bags import T0_S, write_input_bag

from support.ros_helpers import probe_node, process_ros_env, requires_ros, ros_env, start_node, stop_node

pytestmark = requires_ros
NATIVE_BAG = package_share() / "bags" / "iso8608_class_c"  # the bundled SYNTHETIC sample ride


def _synthetic_ride(path, duration=30.0, seed=11):
    """SYNTHETIC: random road at 500 Hz both wheels; IMUs and force from the model at 250 Hz + noise."""
    rng = np.random.default_rng(seed)
    model = load_model()
    fs = 500.0
    t = np.arange(0, duration, 1 / fs)
    road = sps.lfilter([1.0], [1.0, -0.995], rng.standard_normal((t.size, 2)), axis=0) * 3e-4
    res = simulate(road_state_space(model), t, road, outputs=["acc.seat", "acc.head", "seat_force"])
    sub = slice(None, None, 2)
    streams = {
        T.ROAD_FRONT: (T0_S + t, road[:, 0]),
        T.ROAD_REAR: (T0_S + t, road[:, 1]),
        T.IMU_SEAT: (T0_S + t[sub], res["acc.seat"][sub] + model.gravity + rng.normal(0, 0.03, t[sub].size)),
        T.IMU_HEAD: (T0_S + t[sub], res["acc.head"][sub] + model.gravity + rng.normal(0, 0.03, t[sub].size)),
        T.SEAT_FORCE: (T0_S + t[sub], res["seat_force"][sub] + 595.0 + rng.normal(0, 2.0, t[sub].size)),
    }
    return write_input_bag(path, streams, "SYNTHETIC test ride")


# Long: one ride through replay, node and recorder, every stage's output checked in its order.
def test_replay_node_recording_end_to_end(tmp_path):
    bag = _synthetic_ride(tmp_path / "ride")
    env = ros_env(1)
    rec = tmp_path / "recorded"
    node = start_node(rec, env, "use_sim_time:=true", "spectrum_window_s:=4.0", "input_reliability:=reliable")
    try:
        rp = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(bag), "--rate", "1.0"],
                            env=env, capture_output=True, text=True, timeout=120, check=False)
        assert rp.returncode == 0, rp.stderr
        time.sleep(1.0)
    finally:
        out = stop_node(node)
    assert "recorded" in out, out
    assert node.returncode == 0 and "Traceback" not in out, out  # SIGINT ends the input thread's wait cleanly
    ride = load_bag(rec)
    assert ride.synthetic  # recorded from the SYNTHETIC sample bag: the recording says so too
    s = ride.streams
    front, rear = s[T.ROAD_FRONT], s[T.ROAD_REAR]
    # The bag's clock is the ride's (use_sim_time): it starts at the first sample and lasts the ride,
    # nothing logged at time 0 before the first /clock.
    meta = yaml.safe_load((rec / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    start_s = meta["starting_time"]["nanoseconds_since_epoch"] * 1e-9
    assert abs(start_s - front.t[0]) < 1.0 and meta["duration"]["nanoseconds"] * 1e-9 < 40.0
    assert front.t.size >= 0.99 * 15000, "the node lost more than 1 % of the road samples"
    # The node's predictions equal the batch model on the inputs it received (the recorded ones).
    common = np.intersect1d(front.t, rear.t)
    u = np.column_stack([front.v[np.searchsorted(front.t, common)], rear.v[np.searchsorted(rear.t, common)]])
    assert common.size == front.t.size
    model = load_model()
    ref = simulate(road_state_space(model), common, u, outputs=["acc.seat", "acc.head", "seat_force"])
    for topic, col in ((T.PRED_SEAT_ACCEL, "acc.seat"), (T.PRED_HEAD_ACCEL, "acc.head"),
                       (T.PRED_SEAT_FORCE, "seat_force")):
        pred = s[topic]
        np.testing.assert_allclose(pred.t, common, atol=1e-6)
        rel = np.max(np.abs(pred.v - ref[col])) / np.max(np.abs(ref[col]))
        assert rel < 1e-6, f"{topic}: {rel:.2e}; node output:\n{out}"
    # The running model-side STH converges to the analytic STH where coherence > 0.9.
    rows = ride.spectra[T.SPECTRUM_TOPICS[("sth", "model")]][-1][1]
    f, mag, _, coh = rows
    ok = coh > 0.9
    assert ok.sum() >= 12
    analytic = rider_responses(model, f[ok]).sth.magnitude
    assert np.max(np.abs(mag[ok] / analytic - 1)) < 0.05
    # Dashboard-only topics are published, not recorded (functions of the recorded ones).
    assert not set(T.DASHBOARD_ONLY_TOPICS) & set(s) and not set(T.DASHBOARD_ONLY_TOPICS) & set(ride.vector3)
    # Residuals, NRMSE, diagnostics recorded; nothing non-finite anywhere.
    for topic in (T.RESID_SEAT_ACCEL, T.RESID_HEAD_ACCEL, T.RESID_SEAT_FORCE):
        assert s[topic].t.size > 1000 and np.all(np.isfinite(s[topic].v))
    assert np.all(np.isfinite(ride.vector3[T.RESID_NRMSE][1]))
    assert ride.vector3[T.RESID_NRMSE][1][-1, 1] < 0.1  # the model is the plant here: head NRMSE ~ noise
    diags = [m for _, _, _, m in read_messages(rec, [T.DIAGNOSTICS])]
    assert len(diags) >= 10
    names = {st.name for st in diags[-1].status}
    assert {"moto_vib: model", "moto_vib: recorder", f"moto_vib: input {T.ROAD_FRONT}"} <= names
    assert any(n.startswith("moto_vib: exposure (measured seat") for n in names)
    by_name = {st.name: st for st in diags[-1].status}
    for topic in (T.IMU_SEAT, T.IMU_HEAD):  # a ride that keeps the contract raises no contract finding
        assert "expected" not in by_name[f"moto_vib: input {topic}"].message, by_name[f"moto_vib: input {topic}"]
    # The live ISO 2631-1 exposure equals the offline figure of the same samples within 1 %
    # (the last publication covers the seat samples up to its stamp).
    from moto_vib_ros.dsp.iso2631 import summarise, weighted_acceleration

    t_pub, live = ride.vector3[T.EXPOSURE_TOPICS["measured"]]
    seat = s[T.IMU_SEAT]
    upto = seat.t <= t_pub[-1]
    aw, _ = weighted_acceleration(seat.t[upto], seat.v[upto] - model.gravity)
    offline = summarise(seat.t[upto], aw)
    assert live[-1, 1] == pytest.approx(offline.a8, rel=0.01)
    assert live[-1, 2] == pytest.approx(offline.vdv, rel=0.01)


def _road_publisher(name: str, depth: int) -> str:
    """The start of a script that publishes /road/front once the node has subscribed (reliable, ``depth``)."""
    return textwrap.dedent(f"""
        import math, sys, time, rclpy
        from geometry_msgs.msg import PointStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        rclpy.init()
        node = rclpy.create_node("{name}")
        qos = QoSProfile(depth={depth}, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(PointStamped, "/road/front", qos)
        while pub.get_subscription_count() == 0:
            time.sleep(0.05)
        time.sleep(0.5)
    """)


PUBLISHER = _road_publisher("bad_input_publisher", 100) + textwrap.dedent("""
    def send(t, z):
        m = PointStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9)) % 1000000000
        m.point.z = z
        pub.publish(m)
    t = 1000.0
    k = 0
    print("publishing", flush=True)
    while True:
        k += 1
        t += 0.002
        z = 1e-3 * math.sin(k * 0.05)
        r = k % 50
        if r == 7: z = float("nan")
        elif r == 13: z = 15.0            # 15 mm sent as metres
        elif r == 21: send(t, z)          # a duplicate stamp follows
        elif r == 33: send(t - 0.01, z)   # out of order
        if k % 3000 == 0: t -= 20.0       # a looped replay: stamps jump back
        send(t, z)
        time.sleep(0.002)
""")


def test_bad_input_then_sigkill_loses_at_most_one_second(tmp_path):
    env = ros_env(2)
    rec = tmp_path / "killed"
    node = start_node(rec, env, "record_flush_period_s:=0.5", "record_split_duration_s:=3.0",
                      "realtime_priority:=1")  # granted (root) or refused: either way the node goes on
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert pub.stdout.readline().strip() == "publishing"
        time.sleep(8.0)
        assert node.poll() is None, "the node died on bad input"
        killed_at = time.time_ns()
        stop_node(node, signal.SIGKILL)
    finally:
        pub.kill()
        pub.wait()
    report = recover_bag(rec)
    assert report["message_count"] > 1000
    meta = yaml.safe_load((rec / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(meta["files"]) >= 2  # rotated during the run
    last = max(t for _, _, t, _ in read_messages(rec, [T.ROAD_FRONT]))
    assert killed_at - last <= 1_000_000_000, f"lost {(killed_at - last) / 1e9:.2f} s of input"
    ride = load_bag(rec)
    for topic in (T.PRED_SEAT_ACCEL, T.PRED_HEAD_ACCEL, T.PRED_SEAT_FORCE):
        assert np.all(np.isfinite(ride.streams[topic].v)) and np.max(np.abs(ride.streams[topic].v)) < 100
    diag = [m for _, _, _, m in read_messages(rec, [T.DIAGNOSTICS])][-1]
    road = next(st for st in diag.status if st.name == f"moto_vib: input {T.ROAD_FRONT}")
    kv = {v.key: v.value for v in road.values}
    for key in ("rejected.non_finite", "rejected.out_of_range", "rejected.duplicate_stamp", "rejected.out_of_order"):
        assert int(kv.get(key, 0)) > 0, (key, kv)
    assert road.level == 1  # WARN: a stream with rejections
    model_kv = {v.key: v.value for v in next(st for st in diag.status if st.name == "moto_vib: model").values}
    assert model_kv["scheduling"] == "SCHED_FIFO 1" or model_kv["scheduling"].startswith("normal (SCHED_FIFO 1 refused")
    assert model_kv["stepping"] in ("compiled", "numpy"), model_kv  # the paper's model: modal steps


@pytest.mark.parametrize("context_first", [False, True])
def test_the_input_thread_ends_whichever_closes_first(tmp_path, context_first):
    # SIGINT shuts the context down before main() closes the node; a normal end closes the node first.
    import rclpy

    from moto_vib_ros.ros.node import MotoVibNode

    env = ros_env(5 + int(context_first))
    ctx_args = ["moto_vib_test", "--ros-args", "-p", f"record_dir:={tmp_path / 'bag'}"]
    with process_ros_env(env):
        try:
            rclpy.init(args=ctx_args)
            node = MotoVibNode()
            time.sleep(0.3)  # the input thread is now blocked in its wait set
            assert node._thread.is_alive()
            if context_first:
                rclpy.shutdown()
            node.close()
            assert not node._thread.is_alive()
            node.destroy_node()
            if not context_first:
                rclpy.shutdown()  # the on-shutdown wake must not touch the destroyed guard condition
        finally:
            if rclpy.ok():
                rclpy.shutdown()
    assert (tmp_path / "bag" / "metadata.yaml").exists() and node.recorder is not None and node.recorder.closed


def test_namespace_read_only_parameters_and_latched_spectra(tmp_path):
    """Two bikes on one network: __ns:=/bike1 moves every topic but /diagnostics, __node:=bikeA names the
    node and its input helper apart; `ros2 param set` is
    refused (read-only), and a dashboard that subscribes after the ride still gets the last spectrum."""
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    bag = _synthetic_ride(tmp_path / "ride", duration=10.0)
    env = ros_env(7)
    rec = tmp_path / "recorded"
    args = [sys.executable, "-m", "moto_vib_ros.ros.node", "--ros-args", "-r", "__ns:=/bike1", "-r", "__node:=bikeA",
            "-p", f"record_dir:={rec}", "-p", "use_sim_time:=true", "-p", "spectrum_window_s:=4.0",
            "-p", "input_reliability:=reliable"]
    node = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with probe_node(env, "namespace_probe") as probe:
            deadline = time.monotonic() + 30
            while not (rec / "metadata.yaml").exists() and time.monotonic() < deadline and node.poll() is None:
                time.sleep(0.1)
            rp = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(bag), "--rate", "1",
                                 "--namespace", "/bike1"], env=env, capture_output=True, text=True, timeout=120,
                                check=False)
            assert rp.returncode == 0, rp.stderr
            graph = dict(probe.get_topic_names_and_types())
            # a renamed node and its input helper keep distinct names (the remap applies to the node, not both)
            names = [n for n in probe.get_node_names_and_namespaces() if n[1] == "/bike1"]
            assert sorted(names) == [("bikeA", "/bike1"), ("bikeA_inputs", "/bike1")], names
            assert "/bike1/moto_vib/predicted/seat_accel" in graph and "/bike1/road/front" in graph
            assert "/moto_vib/predicted/seat_accel" not in graph and "/diagnostics" in graph
            # read-only: refused with a reason, not accepted and ignored
            client = probe.create_client(SetParameters, "/bike1/bikeA/set_parameters")
            assert client.wait_for_service(timeout_sec=10)
            request = SetParameters.Request(parameters=[Parameter(name="spectrum_bins", value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER, integer_value=30))])
            future = client.call_async(request)
            rclpy.spin_until_future_complete(probe, future, timeout_sec=10)
            result = future.result().results[0]
            assert not result.successful and "read-only" in result.reason, result.reason
            # a late subscriber (after the ride ended) gets the latest spectrum at once
            got = []
            qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
            probe.create_subscription(Float64MultiArray, "/bike1/moto_vib/sth/model", got.append, qos)
            deadline = time.monotonic() + 10
            while not got and time.monotonic() < deadline:
                rclpy.spin_once(probe, timeout_sec=0.1)
            assert len(got) == 1 and len(got[0].data) > 0
    finally:
        out = stop_node(node)
    assert node.returncode == 0 and "Traceback" not in out, out
    ride = load_bag(rec)  # the bag keeps the contract's names, whatever the namespace
    assert ride.streams[T.ROAD_FRONT].t.size > 4000 and T.PRED_SEAT_ACCEL in ride.streams


def test_foxglove_client_receives_the_live_node_without_ros(tmp_path):
    """The node's read-only Foxglove server (foxglove_port): a WebSocket client, with no ROS, receives
    and decodes inputs and predictions while a ride is replayed."""
    pytest.importorskip("foxglove")
    import socket
    import threading

    from support.foxglove_client import collect

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    bag = _synthetic_ride(tmp_path / "ride", duration=10.0)
    env = ros_env(8)
    node = start_node(tmp_path / "recorded", env, "use_sim_time:=true", f"foxglove_port:={port}")
    replay = threading.Thread(target=subprocess.run, args=([sys.executable, "-m", "moto_vib_ros", "replay",
                                                            str(bag), "--rate", "1"],),
                              kwargs={"env": env, "capture_output": True, "timeout": 120})
    try:
        replay.start()
        s = collect(port, [T.IMU_SEAT, T.PRED_SEAT_ACCEL], seconds=30, want=200)
    finally:
        replay.join()
        out = stop_node(node)
    assert node.returncode == 0 and "Traceback" not in out, out
    assert s.server_info["capabilities"] == []
    assert s.channels[T.PRED_SEAT_ACCEL]["schemaName"] == "geometry_msgs/msg/AccelStamped"
    seat = [m.linear_acceleration.z for _, m in s.messages[T.IMU_SEAT]]
    pred = [m.accel.linear.z for _, m in s.messages[T.PRED_SEAT_ACCEL]]
    assert len(seat) >= 200 and len(pred) >= 200
    assert 8.0 < np.mean(seat) < 11.6 and np.all(np.isfinite(pred)) and np.std(pred) > 0  # specific force; dynamic


FLOOD = _road_publisher("flood_publisher", 1000) + textwrap.dedent("""
    n_flood = int(sys.argv[1])
    m = PointStamped()
    sent = 0
    def send(k, z):
        global sent
        t = 1000.0 + k * 1e-4  # 10 kHz of stamps
        m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9)) % 1000000000
        m.point.z = z
        pub.publish(m)
        sent += 1
    send(0, 0.0)  # one sample first: the node takes it and knows where the numbering starts
    time.sleep(0.5)
    t0 = time.perf_counter()
    for k in range(1, n_flood + 1):
        send(k, float("nan") if k % 100 == 0 else 1e-3)
    print(f"sent {sent} in {time.perf_counter() - t0:.3f} s", flush=True)
    time.sleep(3.0)
""")


def test_every_message_of_a_flood_is_accounted_for(tmp_path):
    """A ~10 k msg/s flood into a 10-deep input queue: accepted + rejected + lost (DDS sequence gaps) = sent."""
    env = ros_env(7)
    rec = tmp_path / "flood"
    node = start_node(rec, env, "input_queue_depth:=10", "input_reliability:=reliable", "diagnostics_period_s:=0.5")
    n_flood = 30000
    pub = subprocess.Popen([sys.executable, "-c", FLOOD, str(n_flood)], env=env, stdout=subprocess.PIPE, text=True)
    try:
        line = pub.stdout.readline().strip()
        assert line.startswith(f"sent {n_flood + 1} in"), line
        pub.wait(timeout=30)
        time.sleep(1.0)
    finally:
        pub.kill()
        out = stop_node(node)
    diag = [m for _, _, _, m in read_messages(rec, [T.DIAGNOSTICS])][-1]
    road = next(st for st in diag.status if st.name == f"moto_vib: input {T.ROAD_FRONT}")
    kv = {v.key: int(v.value) for v in road.values if v.key != "rate_hz"}
    rejected = sum(v for k, v in kv.items() if k.startswith("rejected."))
    print(line, kv)
    assert "lost_not_counted_for" not in kv and "publisher_restarts" not in kv, (kv, out)
    assert kv["lost"] > 0, kv  # the queue did overflow: the count is exercised
    assert kv["accepted"] + rejected + kv["lost"] == n_flood + 1, kv
    assert kv["rejected.non_finite"] <= n_flood // 100


BURST = _road_publisher("burst_publisher", 6000) + textwrap.dedent("""
    n = int(sys.argv[1])
    m = PointStamped()
    for k in range(n):  # 1 kHz of stamps sent as fast as possible: samples wait, the node steps blocks
        t = 1000.0 + k * 1e-3 + 2e-5 * math.sin(7.0 * k)  # wall-clock-like jitter: every step length new
        m.header.stamp.sec, m.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9)) % 1000000000
        m.point.z = 1e-3 * math.sin(2 * math.pi * 2.0 * k * 1e-3) + 4e-4 * math.sin(2 * math.pi * 11.0 * k * 1e-3)
        pub.publish(m)
    print("sent", flush=True)
    # ends once the node holds every sample and its /diagnostics count them taken (not after a fixed wait,
    # which a busy machine outlasts)
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.duration import Duration
    pub.wait_for_all_acked(Duration(seconds=60))
    taken = [0]
    def on_diagnostics(msg):
        for st in msg.status:
            if st.name == "moto_vib: input /road/front":
                taken[0] = max([taken[0]] + [int(v.value) for v in st.values if v.key == "accepted"])
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    deadline = time.monotonic() + 60.0
    while taken[0] < n and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.2)
    print("taken", taken[0], flush=True)
""")


def test_a_burst_stepped_in_blocks_equals_the_batch_model(tmp_path):
    """6000 road samples sent at once into a deep queue (reliable, no rear publisher): the node takes
    them in blocks and steps them together; its recorded predictions equal simulate() on the recorded
    inputs (rear = front, eq. 2) to 1e-6 of their range, and no input is lost."""
    env = ros_env(9)
    rec = tmp_path / "burst"
    node = start_node(rec, env, "input_queue_depth:=6000", "input_reliability:=reliable")
    pub = subprocess.Popen([sys.executable, "-c", BURST, "6000"], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert pub.stdout.readline().strip() == "sent"
        taken = pub.stdout.readline().strip()
        pub.wait(timeout=150)
    finally:
        pub.kill()
        out = stop_node(node)
    assert taken == "taken 6000", (taken, out)
    s = load_bag(rec).streams
    front = s[T.ROAD_FRONT]
    assert front.t.size == 6000, out
    ref = simulate(road_state_space(load_model()), front.t, np.column_stack([front.v, front.v]),
                   outputs=["acc.seat", "acc.head", "seat_force"])
    for topic, col in ((T.PRED_SEAT_ACCEL, "acc.seat"), (T.PRED_HEAD_ACCEL, "acc.head"),
                       (T.PRED_SEAT_FORCE, "seat_force")):
        pred = s[topic]
        np.testing.assert_allclose(pred.t, front.t, atol=1e-6)
        rng_ = np.ptp(ref[col])
        assert np.max(np.abs(pred.v - ref[col])) < 1e-6 * rng_, topic


PROBE = textwrap.dedent("""
    import json, signal, sys, time, rclpy
    from geometry_msgs.msg import AccelStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    n = rclpy.create_node("probe")
    log = []
    def got(m):
        log.append((time.time_ns(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    n.create_subscription(AccelStamped, "/moto_vib/predicted/head_accel", got, qos)
    stop = []
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    print("ready", flush=True)
    while not stop:
        rclpy.spin_once(n, timeout_sec=0.05)
    json.dump(log[-20000:], open(sys.argv[1], "w"))
""")


def _parent(proc_dir: Path) -> int:
    try:
        return int((proc_dir / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return -1


def test_sigkill_of_node_and_recorder_during_a_rate_4_replay_loses_under_one_second(tmp_path):
    """2 cores, `replay --rate 4` of the sample ride under use_sim_time: the newest input stamp the node had
    processed when node and recorder were SIGKILLed (its newest head prediction a probe had received, which
    carries the /road/front stamp it was made from), against the newest /road/front in the recovered bag.
    Inputs still waiting in DDS because a slow machine's node lags a 4x replay are not the recording's loss."""
    env = ros_env(9)
    rec = tmp_path / "killed4"
    probe = subprocess.Popen([sys.executable, "-c", PROBE, str(tmp_path / "probe.json")], env=env,
                             stdout=subprocess.PIPE, text=True)
    assert probe.stdout.readline().strip() == "ready"
    node = start_node(rec, env, "use_sim_time:=true")
    replay = subprocess.Popen([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--rate", "4"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(10.0)
        recorder = [int(d.name) for d in Path("/proc").iterdir() if d.name.isdigit() and _parent(d) == node.pid]
        assert recorder, "the recorder process was not found"
        killed_at = time.time_ns()
        for pid in (node.pid, *recorder):
            os.kill(pid, signal.SIGKILL)
        node.wait(timeout=10)
    finally:
        replay.kill()
        replay.wait()
        probe.send_signal(signal.SIGTERM)
        probe.communicate(timeout=30)
    seen = max(s for w, s in json.loads((tmp_path / "probe.json").read_text()) if w <= killed_at)
    report = recover_bag(rec)
    last = max(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
               for _, _, _, m in read_messages(rec, [T.ROAD_FRONT]))
    print(f"SIGKILL at rate 4: {report['message_count']} messages salvaged, {(seen - last) / 1e9:.3f} s of stamp "
          "time lost")
    assert seen - last <= 1_000_000_000, f"lost {(seen - last) / 1e9:.3f} s of stamp time"


@pytest.mark.parametrize("spin", ["rclpy_spin", "spin_until_shutdown"])
def test_the_executor_ends_when_the_context_is_shut_down_without_a_wake_up(spin):
    # rclpy's SIGINT thread wakes the executors, then shuts the contexts down: an executor that checks
    # in between sees an ok context and waits again. Here the context is shut down without any wake-up
    # (the C handle alone, as rclpy::shutdown_contexts does); rclpy's own spin() is the control.
    import threading

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from moto_vib_ros.ros.node import spin_until_shutdown

    env = ros_env(7)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("spin_probe", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    def run():
        try:
            executor.spin() if spin == "rclpy_spin" else spin_until_shutdown(executor, ctx, wait_s=0.2)
        except ExternalShutdownException:
            pass

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    time.sleep(0.5)  # the executor is now blocked in its wait set
    ctx.handle.shutdown()
    thread.join(timeout=2.0)
    ended = not thread.is_alive()
    executor.wake()  # the control's thread, still waiting, sees the shut context now
    thread.join(timeout=2.0)
    node.destroy_node()
    executor.shutdown()
    assert ended == (spin == "spin_until_shutdown"), f"{spin}: ended {ended}"
    assert not thread.is_alive()


def test_replay_of_an_unknown_topic_is_refused_and_a_signal_stops_it_cleanly(tmp_path):
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--topics", "/nope"],
                         capture_output=True, text=True, check=False, timeout=60, env=ros_env(41))
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert "no topic /nope; the bag's topics are /imu/head, /imu/seat" in run.stderr
    for sig in (signal.SIGTERM, signal.SIGINT):
        rp = subprocess.Popen([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--loop",
                               "--wait-for-subscribers", "0"], env=ros_env(42), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
        time.sleep(4.0)  # well into the publishing
        rp.send_signal(sig)
        out, err = rp.communicate(timeout=30)
        assert rp.returncode == 0 and "Traceback" not in err and "RCLError" not in err, err
        summary = out.strip().splitlines()
        assert len(summary) == 1 and summary[0].endswith(f"(stopped by {signal.Signals(sig).name})"), out
        assert int(summary[0].split()[1]) > 100  # some messages were published before the stop


LIMITED = ("import os, resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "  # kept across exec
           "resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000)); "
           "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")


@requires_ros
def test_a_recording_that_meets_a_full_disk_ends_with_one_line_and_the_way_back(tmp_path):
    env = ros_env(12)
    rec = tmp_path / "full"
    # a file-size limit stands for a full device: the recorder's writes fail with EFBIG part-way
    node = subprocess.Popen([sys.executable, "-c", LIMITED, "-m", "moto_vib_ros.ros.node", "--ros-args", "-p",
                             f"record_dir:={rec}", "-p", "use_sim_time:=true"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 30
    while not (rec / "metadata.yaml").exists() and time.monotonic() < deadline and node.poll() is None:
        time.sleep(0.1)
    try:
        rp = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--rate", "4"],
                            env=env, capture_output=True, text=True, timeout=120, check=False)
        assert rp.returncode == 0, rp.stderr
    finally:
        out = stop_node(node)
    assert "Traceback" not in out, out
    assert node.returncode == 1, out
    last = out.strip().splitlines()[-1]
    assert "moto_vib_node: error: recording failed:" in last and "File too large" in last, out
    assert f"run 'moto-vib recover {rec}'" in last and "recorded" not in last


@requires_ros
def test_a_head_imu_in_g_is_a_warn_in_diagnostics_while_the_ride_runs(tmp_path):
    """The bundled SYNTHETIC ride with its head IMU rewritten in g: /diagnostics names it within a window."""
    ride = load_bag(NATIVE_BAG)
    streams = {k: (s.t.copy(), s.v.copy()) for k, s in ride.streams.items()}
    t, v = streams[T.IMU_HEAD]
    streams[T.IMU_HEAD] = (t, v / 9.80665)
    bag = write_input_bag(tmp_path / "in_g", streams, "SYNTHETIC bundled ride, head IMU in g")
    env = ros_env(13)
    rec = tmp_path / "recorded"
    node = start_node(rec, env, "use_sim_time:=true", "diagnostics_period_s:=0.5")
    try:
        # the first 20 s: four of the contract watch's 5 s windows of the head IMU
        rp = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(bag), "--rate", "2",
                             "--duration", "20"], env=env, capture_output=True, text=True, timeout=120, check=False)
        assert rp.returncode == 0, rp.stderr
        time.sleep(3.5)  # past stale_after_s (2 s): the last status is stale, the check reads the live ones
    finally:
        out = stop_node(node)
    assert node.returncode == 0 and "Traceback" not in out, out
    # each input's statuses while it streamed (after the replay ends its inputs go stale, as they should)
    msgs = [{st.name: st for st in m.status} for _, _, _, m in read_messages(rec, [T.DIAGNOSTICS])]
    heads = [d[f"moto_vib: input {T.IMU_HEAD}"] for d in msgs if f"moto_vib: input {T.IMU_HEAD}" in d]
    seats = [d[f"moto_vib: input {T.IMU_SEAT}"] for d in msgs if f"moto_vib: input {T.IMU_SEAT}" in d]
    live = [st for st in heads if not st.message.startswith("stale")]
    assert live and live[-1].level == 1 and "as an IMU in g" in live[-1].message, live[-1:] or heads[-1:]
    assert seats and not any("expected" in st.message for st in seats), [st.message for st in seats]


LISTENER = textwrap.dedent("""
    import rclpy
    from geometry_msgs.msg import PointStamped
    rclpy.init()
    n = rclpy.create_node("listener")
    got = []

    def first(msg):  # says when the replay's messages reach it
        if not got:
            got.append(msg)
            print("got", flush=True)

    n.create_subscription(PointStamped, "/road/front", first, 10)
    print("ready", flush=True)
    while True:
        rclpy.spin_once(n, timeout_sec=0.05)
""")


def test_replay_to_nobody_is_an_error_and_a_part_of_the_ride_plays_as_asked(tmp_path):
    """ros2 bag play's ways: nobody listening within the wait, or every listener gone, is one line and exit 2
    (a ride played to nobody is never reported as played); --start and --duration play that part."""
    env = ros_env(43)
    run = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--wait-for-subscribers",
                          "1"], capture_output=True, text=True, check=False, timeout=60, env=env)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "nobody subscribed to its topics within 1 s" in run.stderr and "--wait-for-subscribers 0" in run.stderr
    listener = subprocess.Popen([sys.executable, "-c", LISTENER], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert listener.stdout.readline().strip() == "ready"
        rp = subprocess.Popen([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG),
                               "--wait-for-subscribers", "20"], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
        ready, _, _ = select.select([listener.stdout], [], [], 30.0)  # discovery: the first message arrives
        assert ready and listener.stdout.readline().strip() == "got"
        time.sleep(1.0)  # a second of playing to it
        listener.kill()
        out, err = rp.communicate(timeout=60)
    finally:
        listener.kill()
        listener.wait()
    assert rp.returncode == 2 and "every subscriber left after" in err and len(err.strip().splitlines()) == 1, err
    assert int(err.split("every subscriber left after ")[1].split()[0]) > 100 and out == ""
    # a part of the ride: 2 s from 3 s after the first message, recorded by the node
    native = load_bag(NATIVE_BAG).streams[T.ROAD_FRONT].t
    bag0 = min(s.t[0] for s in load_bag(NATIVE_BAG).streams.values())
    rec = tmp_path / "part"
    node = start_node(rec, env, "use_sim_time:=true")
    try:
        rp = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--start", "3",
                             "--duration", "2", "--wait-for-subscribers", "20"], env=env, capture_output=True,
                            text=True, timeout=60, check=False)
        assert rp.returncode == 0, rp.stderr
    finally:
        stop_node(node)
    got = load_bag(rec).streams[T.ROAD_FRONT].t
    want = native[(native >= bag0 + 3.0) & (native < bag0 + 5.0)]
    assert got.size == want.size and got[0] == pytest.approx(want[0], abs=1e-9), (got.size, want.size)
    bad = subprocess.run([sys.executable, "-m", "moto_vib_ros", "replay", str(NATIVE_BAG), "--start", "1e6"],
                         capture_output=True, text=True, check=False, timeout=60, env=env)
    assert bad.returncode == 2 and "no messages from 1e+06 s; expected a part of the ride, which lasts" in bad.stderr
