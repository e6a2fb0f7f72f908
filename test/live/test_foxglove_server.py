"""The node's Foxglove WebSocket server: CDR forwarded with its ros2msg schema and decoded by a real
WebSocket client; read-only; bound to 127.0.0.1 by default (checked in the kernel's socket table)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

from moto_vib_ros import topics as T
from moto_vib_ros.live.foxglove_server import FoxgloveForwarder, FoxgloveServerError

from support.foxglove_client import collect
from support.messages import encode_input

TOPICS = {T.IMU_SEAT: "sensor_msgs/msg/Imu", T.ROAD_FRONT: "geometry_msgs/msg/PointStamped",
          T.SPECTRUM_TOPICS[("sth", "model")]: "std_msgs/msg/Float64MultiArray"}


def _feed(fw, stop, n=400):
    """Publish contract messages at ~200 Hz until ``stop`` (each value is its index, to check the order)."""
    i = 0
    while not stop.is_set() and i < n:
        t = 1750000000.0 + i / 200
        fw.forward(T.IMU_SEAT, encode_input(T.IMU_SEAT, t, 9.81 + i), int(t * 1e9))
        fw.forward(T.ROAD_FRONT, encode_input(T.ROAD_FRONT, t, 1e-3 * i), int(t * 1e9))
        i += 1
        time.sleep(0.005)


def _listening_address(port: int) -> str:
    """The local address of the TCP socket listening on ``port`` (from /proc/net/tcp, IPv4)."""
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if int(p, 16) == port and state == "0A":  # LISTEN
            return ".".join(str(int(addr[i:i + 2], 16)) for i in (6, 4, 2, 0))
    return ""


def test_clients_receive_and_decode_the_forwarded_cdr():
    fw = FoxgloveForwarder(TOPICS, port=0)
    stop = threading.Event()
    feeder = threading.Thread(target=_feed, args=(fw, stop))
    try:
        assert _listening_address(fw.port) == "127.0.0.1"
        feeder.start()
        s = collect(fw.port, [T.IMU_SEAT, T.ROAD_FRONT], seconds=10, want=20)
    finally:
        stop.set()
        feeder.join()
        fw.close()
    assert s.server_info["capabilities"] == []  # read-only: no clientPublish, parameters, services
    for topic, msgtype in TOPICS.items():
        ch = s.channels[topic]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == ("cdr", msgtype, "ros2msg")
        assert "MSG: std_msgs/Header" in ch["schema"] or msgtype.startswith("std_msgs/msg/Float64Multi")
    seat = s.messages[T.IMU_SEAT]
    road = s.messages[T.ROAD_FRONT]
    assert len(seat) >= 20 and len(road) >= 20
    values = [m.linear_acceleration.z - 9.81 for _, m in seat]
    first = round(values[0])
    assert values == pytest.approx(list(range(first, first + len(values))))  # every message, in order
    for log_ns, m in seat:  # the log time is the message's stamp here
        assert log_ns == m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    assert road[-1][1].point.z == pytest.approx(1e-3 * round(road[-1][1].point.z * 1e3))


def test_a_client_cannot_publish_through_it():
    fw = FoxgloveForwarder(TOPICS, port=0)
    try:
        advertise = {"op": "advertise", "channels": [{"id": 1, "topic": "/road/front", "encoding": "cdr",
                                                      "schemaName": "geometry_msgs/msg/PointStamped"}]}
        set_param = {"op": "setParameters", "parameters": [{"name": "mode", "value": "imu_seat"}]}
        s = collect(fw.port, [], seconds=2, extra=[advertise, set_param])
    finally:
        fw.close()
    assert s.server_info["capabilities"] == []
    # both refused with an error status
    errors = [r["message"] for r in s.replies if r.get("op") == "status" and r.get("level") == 2]
    assert any("clientPublish" in m for m in errors) and any("parameters" in m for m in errors), s.replies


def test_a_busy_port_is_one_clear_error():
    fw = FoxgloveForwarder(TOPICS, port=0)
    try:
        with pytest.raises(FoxgloveServerError, match=f"127.0.0.1:{fw.port}"):
            FoxgloveForwarder(TOPICS, port=fw.port)
    finally:
        fw.close()
