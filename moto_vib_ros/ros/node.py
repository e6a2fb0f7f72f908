"""The live ROS 2 node: a thin adapter between topics and :class:`~moto_vib_ros.live.pipeline.LivePipeline`.

Run: ``ros2 run moto_vib_ros moto_vib_node --ros-args --params-file config/moto_vib_node.yaml`` (or the
``moto_vib_node`` console script with the PyPI wheels). Inputs are received raw, recorded byte for
byte, then deserialized for the pipeline; every publication is recorded too.
"""

# Over 400 lines: rclpy's wiring of every topic, QoS, timer and the recorder, kept in the one ROS module.
from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message

from moto_vib_ros import topics as T
from moto_vib_ros.cli_args import error_line
from moto_vib_ros.dsp.conditioning import LatencyHistogram, RecentValues
from moto_vib_ros.live.accounting import SequenceGaps
from moto_vib_ros.live.contract_watch import ContractWatch
from moto_vib_ros.live.foxglove_server import FoxgloveForwarder
from moto_vib_ros.live.health import StreamHealth, model_health
from moto_vib_ros.live.parameters import NODE_PARAMETERS
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.live.publications import PublicationBlock
from moto_vib_ros.recording.cdr import CdrError, decode_scalar, header_stamp_ns
from moto_vib_ros.recording.recorder_process import RecorderProcess
from moto_vib_ros.ros.rosconv import (
    INPUT_CLASSES,
    OUTPUT_CLASSES,
    diagnostics_message,
    input_value,
    publication_block_bytes,
    publication_bytes,
    stamp_to_seconds,
)

# Driving samples taken and stepped as one block at most: at 5 kHz 12.8 ms of stamps, and the first of
# them waits for the whole block's processing before its prediction is published (README, block stepping).
BLOCK_MAX = 64
WAIT_MAX_S = 0.05  # longest idle wait: stale-input, diagnostics and recorder deadlines are checked this often
POLL_REFRESH_S = 0.2  # how often the set of polled topics (those with a publisher) is renewed
SPIN_WAIT_S = 0.5  # the executor's longest wait: how late a shutdown without a wake-up is seen
SHUTDOWN_GRACE_S = 150.0  # closing beyond this is a hang (input thread 5 s + recorder up to 2 x 60 s)
LATENCY_WINDOW = 5000  # the samples /diagnostics' latency p50/p99 are taken over
MAX_STAMP_LATENCY_S = 60.0  # input stamp -> publish beyond this: the stamp is not on this machine's clock


def _declare(node: Node) -> dict[str, Any]:
    """Declare every parameter of :data:`~moto_vib_ros.live.parameters.NODE_PARAMETERS`; their values."""
    values: dict[str, Any] = {}
    for spec in NODE_PARAMETERS:
        desc = spec.description + (f" (one of {', '.join(spec.choices)})" if spec.choices else "")
        # read-only: every parameter shapes the pipeline at start; a run-time `ros2 param set` is refused
        # instead of being accepted and doing nothing
        common = {"description": desc, "read_only": True}
        if isinstance(spec.default, bool) or isinstance(spec.default, str):
            descriptor = ParameterDescriptor(**common)
        elif isinstance(spec.default, int):
            descriptor = ParameterDescriptor(**common, integer_range=[
                IntegerRange(from_value=int(spec.low or 0), to_value=int(spec.high or 0), step=1)])
        else:
            descriptor = ParameterDescriptor(**common, floating_point_range=[
                FloatingPointRange(from_value=float(spec.low or 0.0), to_value=float(spec.high or 0.0))])
        values[spec.name] = node.declare_parameter(spec.name, spec.default, descriptor).value
    return values


class MotoVibNode(Node):
    """Subscribes to the input contract, publishes predictions, residuals, spectra and diagnostics."""

    # the node's wiring (parameters, publishers, subscriptions, timers), one of each per line: long
    def __init__(self) -> None:
        super().__init__("moto_vib")
        p = self.params = _declare(self)
        cfg = PipelineConfig.from_parameters(p)
        self.pipeline = LivePipeline(cfg)
        self.recorder: RecorderProcess | None = None
        self.record_error = ""
        all_topics = topics_all()
        if p["record"]:
            path = p["record_dir"] or f"moto_vib_{time.strftime('%Y%m%d_%H%M%S')}"
            topics = {t: m for t, m in all_topics.items() if t not in T.DASHBOARD_ONLY_TOPICS}
            # A process of its own: MCAP writing costs more Python time per sample than the model.
            self.recorder = RecorderProcess(path, topics, split_duration_s=p["record_split_duration_s"],
                                            split_size_bytes=p["record_split_size_mb"] * 2**20,
                                            flush_period_s=p["record_flush_period_s"])
        self.foxglove: FoxgloveForwarder | None = None
        self.foxglove_errors = 0
        if p["foxglove_port"] > 0:
            self._wire_name = {t: self.resolve_topic_name(T.ros_name(t)) for t in all_topics}
            wire = {self._wire_name[t]: m for t, m in all_topics.items()}
            self.foxglove = FoxgloveForwarder(wire, host=p["foxglove_host"], port=p["foxglove_port"],
                                              name=self.get_fully_qualified_name())
        in_qos = qos_profile_sensor_data if p["input_reliability"] == "sensor_data" else QoSProfile(
            depth=p["input_queue_depth"], reliability=ReliabilityPolicy.RELIABLE)
        in_qos = QoSProfile(depth=p["input_queue_depth"], history=HistoryPolicy.KEEP_LAST,
                            reliability=in_qos.reliability, durability=in_qos.durability)
        # Inputs live on a helper node that no executor spins: the input thread takes their messages
        # directly. rclpy's executor rebuilds its wait set for every message (~1-2 ms here), which
        # caps a node near 500-1500 messages/s; polling the queues lifts that to what processing costs.
        # Named from this node's own name: a global __node:=X remap would otherwise name both nodes X.
        self._input_node = rclpy.create_node(
            f"{self.get_name()}_inputs", namespace=self.get_namespace(), context=self.context,
            cli_args=["--ros-args", "-r", f"__node:={self.get_name()}_inputs"], start_parameter_services=False)
        self._subs: dict[str, tuple[Any, type]] = {}
        for topic, cls in INPUT_CLASSES.items():
            sub = self._input_node.create_subscription(cls, T.ros_name(topic), _never_called, in_qos, raw=True)
            self._subs[topic] = (sub, cls)
        # KEEP_LAST drops unacknowledged samples once the history is full: 2000 is 2 s at 1 kHz.
        out_qos = QoSProfile(depth=p["output_queue_depth"], reliability=ReliabilityPolicy.RELIABLE)
        # A dashboard that joins late gets the latest spectrum and peak at once (transient local, depth 1).
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pubs: dict[str, Any] = {}
        for topic, msgtype in T.OUTPUT_TYPES.items():
            if topic == T.DIAGNOSTICS:
                continue
            kind = next(k for k, c in OUTPUT_CLASSES.items() if _type_name(c) == msgtype)
            qos = latched if topic in T.LATCHED_TOPICS else out_qos
            self._pubs[topic] = self.create_publisher(OUTPUT_CLASSES[kind], T.ros_name(topic), qos)
        # The sample path publishes pre-serialized bytes straight to rcl (rclpy's publish() only adds checks).
        self._publish_raw = {topic: pub.handle.publish_raw for topic, pub in self._pubs.items()}
        self._clock_handle = self.get_clock().handle
        self._diag_pub = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS, 10)
        self._latency = RecentValues(LATENCY_WINDOW)  # receive -> last publication [s]
        self._stamp_latency = RecentValues(LATENCY_WINDOW)  # input stamp -> publication, wall clock [s]
        self._stamp_latency_all = LatencyHistogram()
        self._last_wall: dict[str, float] = {}
        self._started = time.monotonic()
        self._health = StreamHealth()
        self._watch = ContractWatch()  # each IMU and the force pad against the topic contract, from its samples
        self._gaps = SequenceGaps()  # samples lost before they were taken, from DDS sequence numbers
        self.internal_errors = 0
        self.scheduling = "normal"
        self._secondary_checked = False  # whether the secondary driving input has publishers, asked once
        self._stop = threading.Event()
        self._wake = GuardCondition(None, None, context=self.context)  # ends the input thread's wait
        self.context.on_shutdown(self._end_wait)
        self._thread = threading.Thread(target=self._input_loop, name="moto_vib_inputs", daemon=True)
        # A full collection walks every object rclpy, numpy and scipy made (~90 k): a 35-45 ms stall with
        # samples waiting, every few seconds. What exists now lives as long as the node; later garbage is
        # still collected.
        gc.collect()
        gc.freeze()
        self._thread.start()
        self.get_logger().info(f"moto_vib: mode {cfg.mode}, model {self.pipeline.model.name}, recording to "
                               f"{self.recorder.path if self.recorder else 'off'}")

    def _now_ns(self) -> int:
        return self._clock_handle.get_now().nanoseconds  # rcl's clock (sim time aware), no Time object

    def _record(self, topic: str, data: bytes, t_ns: int) -> None:
        """Record one message (contract name) and forward it to Foxglove clients (the name on the graph)."""
        self._record_many(topic, [data], t_ns)

    def _set_realtime_priority(self) -> None:
        """SCHED_FIFO for this thread only: other processes on the machine no longer preempt the samples."""
        prio = self.params["realtime_priority"]
        if prio <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))  # 0: the calling thread
            self.scheduling = f"SCHED_FIFO {prio}"
        except (OSError, AttributeError) as exc:
            self.scheduling = f"normal (SCHED_FIFO {prio} refused: {exc})"
            self.get_logger().warning(f"realtime_priority {prio}: not permitted ({exc}); expected CAP_SYS_NICE or an "
                                      "rtprio limit (ulimit -r); running with normal scheduling")

    # Long: the wait set, the round-robin take and the diagnostics share one loop's state.
    def _input_loop(self) -> None:
        """The one thread that touches the pipeline: inputs round-robin, then diagnostics when due.

        Idle, it blocks in an rcl wait set over every input and the stop guard, so a message is taken
        as soon as it arrives (a sleeping poll added up to its period to every latency).
        """
        self._set_realtime_priority()
        subs = list(self._subs.items())
        primary = self.pipeline.primary_topic
        by_pointer = {entry[0].handle.pointer: (topic, entry) for topic, entry in subs}
        polled = subs  # topics with a publisher, or with a message since the last refresh
        took: set[str] = set()
        publishers: dict[str, int] = {}  # publisher count per input, as of the last refresh
        period = self.params["diagnostics_period_s"]
        now = time.monotonic()
        next_diag, next_refresh = now + period, now
        wait_set = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self.context.handle)
        with ExitStack() as held:
            # Held for the thread's life: close() joins this thread before the subscriptions are destroyed.
            for _, (sub, _cls) in subs:
                held.enter_context(sub.handle)
            held.enter_context(self._wake.handle)
            # Ends at SIGINT too: after the context's shutdown no rcl call can publish, and none may block.
            while not self._stop.is_set() and self.context.ok():
                got = 0
                try:
                    for topic, (sub, cls) in polled:
                        block = []  # every waiting sample, at most BLOCK_MAX: no stream falls behind another
                        for _ in range(BLOCK_MAX):
                            taken = sub.handle.take_message(sub.msg_type, True)
                            if taken is None:
                                break
                            self._gaps.observe(topic, taken[1].get("publication_sequence_number"),
                                               publishers.get(topic, 1))
                            block.append(taken[0])
                        if not block:
                            continue
                        if topic == primary:  # the driving samples are stepped as one block
                            self._on_block(topic, cls, block)
                        else:
                            for data in block:
                                self._on_input(topic, cls, data)
                        got += len(block)
                        took.add(topic)
                    now = time.monotonic()
                    if now >= next_refresh:  # an empty take costs ~2 us; most of the 8 topics have no publisher
                        publishers = {t: h[0].get_publisher_count() for t, h in subs}
                        polled = [(t, h) for t, h in subs if t in took or publishers[t] > 0]
                        took.clear()
                        next_refresh = now + POLL_REFRESH_S
                    if now >= next_diag:
                        self._publish_diagnostics()
                        next_diag = now + period
                    if not got:
                        self._idle_work()
                        ready = self._wait(wait_set, subs, min(next_diag, next_refresh) - now)
                        new = [by_pointer[p] for p in ready if p in by_pointer]
                        polled = polled + [e for e in new if e not in polled]  # a publisher we had not seen
                except Exception as exc:  # noqa: BLE001 - the context is shutting down, or rmw failed
                    if self._stop.is_set() or not self.context.ok():
                        return
                    self.get_logger().warning(f"input loop: {exc}", throttle_duration_sec=5.0)
                    time.sleep(WAIT_MAX_S)

    def _idle_work(self) -> None:
        """What waits for a moment without input: the recorder's batch hand-over."""
        if self.recorder is not None:
            try:
                self.recorder.flush_if_due()
            except Exception as exc:  # noqa: BLE001 - reported in /diagnostics
                self.record_error = str(exc)

    def _wait(self, wait_set: Any, subs: list[tuple[str, tuple[Any, type]]], timeout_s: float) -> list[int]:
        """Block until an input has a message, the stop guard fires, or ``timeout_s``; the ready inputs."""
        if self.recorder is not None:
            timeout_s = min(timeout_s, self.recorder.seconds_until_due())
        timeout_ns = int(1e9 * min(max(timeout_s, 0.0), WAIT_MAX_S))
        with self.context.handle:
            wait_set.clear_entities()
            for _, (sub, _cls) in subs:
                wait_set.add_subscription(sub.handle)
            wait_set.add_guard_condition(self._wake.handle)
            wait_set.wait(timeout_ns)
        return wait_set.get_ready_entities("subscription")

    def _on_input(self, topic: str, cls: type, data: bytes) -> None:
        t_wall = time.perf_counter()
        self._last_wall[topic] = time.monotonic()
        # Before the first /clock (use_sim_time) the node's time is 0: the sample's own stamp is the best
        # log time then (a bag logged at 0 claimed to start in 1970 and last 55 years).
        t_ns = self._now_ns() or header_stamp_ns(data)
        self._record(topic, data, t_ns)  # byte for byte, before anything can fail
        try:
            stamp, value = _decode(topic, cls, data)
            if topic == self.pipeline.primary_topic:
                self._check_secondary()
            pubs = self.pipeline.push(topic, stamp, value)
            self._watch.add(topic, stamp, value)
            self._publish(pubs, t_ns)
            if pubs:
                self._latency.append(time.perf_counter() - t_wall)
                # Meaningful when inputs are stamped with this machine's wall clock (live sensors); a stamp
                # from another clock (sim time, a logger's) says nothing about latency and is left out.
                lag = time.time() - stamp
                if 0 < lag < MAX_STAMP_LATENCY_S:
                    self._stamp_latency.append(lag)
                    self._stamp_latency_all.add(lag)
        except Exception as exc:  # noqa: BLE001 - a bad message is counted, never fatal
            self.internal_errors += 1
            self.get_logger().warning(f"{topic}: message not processed ({exc})", throttle_duration_sec=5.0)

    def _on_block(self, topic: str, cls: type, block: list[bytes]) -> None:
        """:meth:`_on_input` for the waiting samples of the driving input: each recorded and decoded, then
        stepped together (:meth:`~moto_vib_ros.live.pipeline.LivePipeline.push_block`)."""
        if len(block) == 1:
            self._on_input(topic, cls, block[0])
            return
        t_wall = time.perf_counter()
        self._last_wall[topic] = time.monotonic()
        stamps: list[float] = []
        values: list[float] = []
        t_ns = self._now_ns() or header_stamp_ns(block[-1])  # one log time for the block (taken within ~1 ms)
        self._record_many(topic, block, t_ns)  # byte for byte, before anything can fail
        for data in block:
            try:
                stamp, value = _decode(topic, cls, data)
            except Exception as exc:  # noqa: BLE001 - a bad message is counted, never fatal
                self.internal_errors += 1
                self.get_logger().warning(f"{topic}: message not processed ({exc})", throttle_duration_sec=5.0)
                continue
            stamps.append(stamp)
            values.append(value)
        try:
            self._check_secondary()
            pubs = self.pipeline.push_block(topic, stamps, values)
            self._watch.add_block(topic, stamps, values)
            self._publish(pubs, t_ns)
            if pubs:
                done = time.perf_counter() - t_wall
                self._latency.extend(np.full(len(stamps), done))  # each sample waited for the whole block
                lag = time.time() - np.asarray(stamps)
                lag = lag[(lag > 0) & (lag < MAX_STAMP_LATENCY_S)]
                self._stamp_latency.extend(lag)
                self._stamp_latency_all.add_many(lag)
        except Exception as exc:  # noqa: BLE001 - a bad message is counted, never fatal
            self.internal_errors += 1
            self.get_logger().warning(f"{topic}: block not processed ({exc})", throttle_duration_sec=5.0)

    def _check_secondary(self) -> None:
        """Once, at the first driving sample: nobody publishes the secondary input, so none is waited for."""
        if not self._secondary_checked:
            self._secondary_checked = True
            sec = self.pipeline.secondary_topic
            if sec is not None and self._subs[sec][0].get_publisher_count() == 0:
                self.pipeline.secondary_absent()

    def _record_many(self, topic: str, datas: list[bytes], t_ns: int) -> None:
        """Record messages of one topic logged at ``t_ns`` and forward them to Foxglove clients."""
        if self.recorder is not None and topic not in T.DASHBOARD_ONLY_TOPICS:
            try:
                self.recorder.write_many(topic, t_ns, datas)
            except Exception as exc:  # noqa: BLE001 - a full disk must not stop the node
                self.record_error = str(exc)
        if self.foxglove is not None:
            for data in datas:
                try:
                    self.foxglove.forward(self._wire_name[topic], data, t_ns)
                except Exception:  # noqa: BLE001 - a dashboard must not stop the node; counted in /diagnostics
                    self.foxglove_errors += 1

    def _publish(self, pubs: list[Any], t_ns: int) -> None:
        """Send and record the pipeline's publications (a block: one message per stamp, encoded at once)."""
        for pub in pubs:
            if isinstance(pub, PublicationBlock):
                if not pub.stamps.size:
                    continue
                send = self._publish_raw[pub.topic]
                outs = publication_block_bytes(pub)
                for out in outs:
                    send(out)
                self._record_many(pub.topic, outs, t_ns)
                continue
            out = publication_bytes(pub)
            self._publish_raw[pub.topic](out)
            self._record(pub.topic, out, t_ns)

    def node_diagnostics(self, pipeline_diag: dict[str, Any]) -> dict[str, Any]:
        lat = self._latency.values() * 1e3
        stamp_lat = self._stamp_latency.values() * 1e3
        now = time.monotonic()
        after = self.params["stale_after_s"]
        stale = {t: now - w > after for t, w in self._last_wall.items()}
        # a topic someone publishes on that has sent nothing for a while (a dead IMU is not green)
        silent = {t: (t not in self._last_wall or now - self._last_wall[t] > after) and now - self._started > after
                  and sub.get_publisher_count() > 0 for t, (sub, _cls) in self._subs.items()}
        health = self._health.update(now, pipeline_diag["streams"], stale, silent, self.pipeline.primary_topic,
                                     self._gaps.lost, {k: f.message for k, f in self._watch.findings().items()})
        driving = health.get(self.pipeline.primary_topic)
        model = model_health(pipeline_diag["nrmse"], self.internal_errors, driving.level if driving else None)
        rec: dict[str, Any] = {"state": "off"}
        if self.recorder is not None:
            rec = {"state": "error" if self.record_error else "recording", "path": str(self.recorder.path),
                   "files": self.recorder.n_files, "messages": self.recorder.messages_written,
                   "messages_lost": self.recorder.messages_lost,
                   "backlog_ms": round(self.recorder.backlog_ns() / 1e6, 1),
                   "backlog_waits": self.recorder.backlog_waits,
                   "backlog_wait_s": round(self.recorder.backlog_wait_s, 3)}
            if self.record_error:
                rec["error"] = self.record_error
        fox: dict[str, Any] = {"state": "off"}
        if self.foxglove is not None:
            fox = {"state": "serving", "address": f"{self.foxglove.host}:{self.foxglove.port}",
                   "forwarded": self.foxglove.forwarded, "errors": self.foxglove_errors}
        return {
            "health": health,
            "model_health": model,
            "foxglove": fox,
            "latency_ms": {**_p50_p99("processing", lat),
                           **(_p50_p99("stamp_to_publish", stamp_lat) if stamp_lat.size else {}),
                           **self._since_start()} if lat.size else {},
            "stale": stale,
            "scheduling": self.scheduling,
            "recording": rec,
            "internal_errors": self.internal_errors,
            "lost": {t: self._gaps.as_dict(t) for t in pipeline_diag["streams"]},
        }

    def _since_start(self) -> dict[str, float]:
        h = self._stamp_latency_all
        if not h.n:
            return {}
        names = ("p50", "p99", "p999")
        return {f"stamp_to_publish_{name}_since_start": 1e3 * v
                for name, v in zip(names, h.percentiles([50, 99, 99.9]), strict=True)} | {
                "stamp_to_publish_max_since_start": 1e3 * h.max_s, "samples_since_start": float(h.n)}

    def _publish_diagnostics(self) -> None:
        if self._now_ns() == 0:
            return  # use_sim_time and no /clock yet: a status stamped 1970 says nothing, and skews the bag
        try:
            pipeline_diag = self.pipeline.diagnostics()
            msg = diagnostics_message(self.get_clock().now().to_msg(), pipeline_diag,
                                      self.node_diagnostics(pipeline_diag), self.get_fully_qualified_name().lstrip("/"))
            self._diag_pub.publish(msg)
            self._record(T.DIAGNOSTICS, serialize_message(msg), self._now_ns())
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warning(f"diagnostics failed ({exc})", throttle_duration_sec=5.0)

    def _end_wait(self) -> None:
        """Wake the input thread (at close, or when the context shuts down first, e.g. on SIGINT)."""
        try:
            self._wake.trigger()
        except _rclpy.InvalidHandle:  # close() destroyed it already
            pass

    def close(self) -> None:
        self._stop.set()
        self._end_wait()
        self._thread.join(timeout=5.0)
        if self.recorder is not None:
            self.recorder.close()
        if self.foxglove is not None:
            self.foxglove.close()
        self._input_node.destroy_node()
        self._wake.destroy()


def _decode(topic: str, cls: type, data: bytes) -> tuple[float, float]:
    """(stamp [s], the contract scalar) of an input message's CDR bytes."""
    try:
        return decode_scalar(T.INPUT_TYPES[topic], data)
    except CdrError:  # not the plain layout (e.g. big-endian): let the type support decide
        msg = deserialize_message(data, cls)
        return stamp_to_seconds(msg.header.stamp), input_value(topic, msg)


def _p50_p99(name: str, values_ms: np.ndarray) -> dict[str, float]:
    p50, p99 = np.percentile(values_ms, [50, 99])  # one partition for both
    return {f"{name}_p50": float(p50), f"{name}_p99": float(p99)}


def _never_called(_msg: Any) -> None:
    """Input subscriptions are read by the input thread, never by an executor."""


def _executor() -> Any:
    """SingleThreadedExecutor; MOTO_VIB_EXECUTOR=events opts in to rclpy's experimental C++ events
    executor (less overhead per callback, but here it did not stop on SIGINT with use_sim_time)."""
    if os.environ.get("MOTO_VIB_EXECUTOR") == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def spin_until_shutdown(executor: Any, context: Any, wait_s: float = SPIN_WAIT_S) -> None:
    """Run the executor's callbacks until ``context`` is shut down, waiting at most ``wait_s`` [s] at a time.

    rclpy's SIGINT handler wakes the executors, *then* shuts the contexts down (signal_handler.cpp): an
    executor woken in between finds the context still ok, and ``spin()`` waits again with no timeout,
    for ever when nothing else arrives (seen as a hung quick start on a 2-core machine).
    """
    while context.ok():
        executor.spin_once(timeout_sec=wait_s)


def topics_all() -> dict[str, str]:
    """Every topic the node reads or writes (contract names) and its message type."""
    return {topic: _type_name(cls) for topic, cls in INPUT_CLASSES.items()} | dict(T.OUTPUT_TYPES)


def _type_name(cls: type) -> str:
    module = cls.__module__.split(".")[0]
    return f"{module}/msg/{cls.__name__}"


def main(argv: list[str] | None = None) -> int:
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1`: every thread's stack, if it hangs
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = MotoVibNode()
        executor = _executor()
        executor.add_node(node)
        spin_until_shutdown(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - a bad parameter or model ends with one clear line
        print(error_line("moto_vib_node", exc), file=sys.stderr)
        return 2
    finally:
        # Closing never hangs: past the grace, every thread's stack goes to stderr and the process exits 1
        # (the recorder child still closes its bag when the socket closes).
        faulthandler.dump_traceback_later(SHUTDOWN_GRACE_S, exit=True)
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        faulthandler.cancel_dump_traceback_later()
    if node is not None and node.recorder is not None:
        rec = node.recorder
        if rec.error or node.record_error:  # a full disk or a lost child: what stands, and the way back
            print(error_line("moto_vib_node", f"recording failed: {rec.error or node.record_error}; "
                             f"{rec.messages_written} messages were written, {rec.messages_lost} lost; "
                             f"run 'moto-vib recover {Path(rec.path)}'"), file=sys.stderr)
            return 1
        print(f"moto_vib_node: recorded {rec.messages_written} messages to {Path(rec.path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
