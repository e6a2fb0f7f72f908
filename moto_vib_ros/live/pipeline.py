"""The live node's science without ROS: samples in, publications out.

:class:`LivePipeline` takes ``push(topic, stamp_s, value)`` for every input sample (the scalar the
topic contract names) and returns the :class:`Publication` list to send. The ROS node only converts
messages to these calls and back, so all of this is testable in plain Python, and a bag replayed
through it offline gives what the node gives live.

A sample passes, in turn: its input gate (:class:`~moto_vib_ros.dsp.conditioning.InputGate`: the contract's
limits, gaps, time jumps), the driving inputs' synchroniser (the second waits ``sync_timeout_s``), the
integrator (:class:`~.stepping.RideStepping`, regime by regime), the compared sensors' models
(:class:`~.sensor_chain.LiveSensorChain`), the comparator (:class:`~.comparator.Comparator`: residuals and
running NRMSE) and the monitors (:mod:`.monitors`: running STH/AM, ISO 2631-1 exposure); :meth:`diagnostics`
reports each.

Modes (parameter ``mode``):

* ``road`` - the full model driven by ``/road/front`` (and ``/road/rear``; the front value at the same
  instant when rear is absent, as the paper does, eq. 2);
* ``imu_seat`` - the rider chain driven by the measured seat acceleration;
* ``imu_axles`` - the motorcycle driven by the measured axle accelerations.
"""

# Over 400 lines: the gates, the synchroniser and the stepping, which share the driving samples' queue.
from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.dsp.conditioning import InputGate, RunningMean, Verdict, topic_limits
from moto_vib_ros.dynamics.simulate import StreamingSimulator
from moto_vib_ros.dynamics.statespace import MODES, StateSpace, driving_nodes
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.live.comparator import Comparator
from moto_vib_ros.live.monitors import ExposureMonitor, SpectraMonitor
from moto_vib_ros.live.parameters import pipeline_fields, pipeline_values
from moto_vib_ros.live.publications import Publication, PublicationBlock
from moto_vib_ros.live.sensor_chain import LiveSensorChain
from moto_vib_ros.live.stepping import RideStepping, Stepper
from moto_vib_ros.model import Model, load_model
from moto_vib_ros.model.realisation import InputTransform, linear_part
from moto_vib_ros.model.rear_wheel import RearContact
from moto_vib_ros.model.regimes import regimes

BLOCK_MIN_STEPS = 24  # fewer waiting driving samples step one by one: the block step's fixed cost is ~20 steps
BLOCK_MIN_STEPS_COMPILED = 12  # the same with the compiled loop (measured: blocks of 12 cost as much either way)


def _from_parameters(cls: type, values: Mapping[str, Any]) -> Any:
    """From node parameter values (by their ROS names), each checked against its declaration."""
    return cls(**pipeline_values(values))


def _validate(self: Any) -> None:
    """What the parameters' own ranges do not say: the mode's name and a spectrum band under Nyquist."""
    if self.mode not in MODES:
        raise MotoVibError(f"mode: got {self.mode!r}, expected one of {MODES}")
    if not (0 < self.spectrum_f_min_hz < self.spectrum_f_max_hz < self.spectrum_rate_hz / 2):
        raise MotoVibError("spectrum band: expected 0 < f_min < f_max < spectrum_rate_hz / 2")
    if self.publish_decimation < 1:
        raise MotoVibError(f"publish_decimation: got {self.publish_decimation}, expected >= 1")


# The live pipeline's parameters: its share of the node's table (defaults, ranges and descriptions there),
# one field per parameter the table marks ``pipeline``, made from it so that the two cannot disagree.
PipelineConfig = dataclasses.make_dataclass(
    "PipelineConfig", pipeline_fields(),
    namespace={"__module__": __name__, "__doc__": "Parameters of the live pipeline: the ``pipeline`` ones of "
                          ":data:`~moto_vib_ros.live.parameters.NODE_PARAMETERS` (made from that table).",
               "from_parameters": classmethod(_from_parameters), "validate": _validate})


@dataclass
class _Driver:
    """The driving input streams and their synchronisation state."""

    primary: str
    secondary: str | None
    queue: deque = field(default_factory=deque)  # primary samples waiting for the secondary
    sec_hist: deque = field(default_factory=lambda: deque(maxlen=4096))
    sec_seen: bool = False
    sec_absent: bool = False  # decided once no secondary sample came within sync_timeout_s


class LivePipeline:
    """Stream samples through the model; see the module docstring."""

    def __init__(self, config: PipelineConfig | None = None, model: Model | None = None) -> None:
        self.config = cfg = config or PipelineConfig()
        cfg.validate()
        self.model = model or load_model(cfg.model_path)
        self.gravity = g = self.model.gravity
        first = regimes(self.model)[0].model  # the nodes and the input stage are those of every regime
        lin = linear_part(first)  # the effects' linear share (rider mass scale); the rest below
        self.inputs = InputTransform(first)  # stamp offsets, wheelbase delay: the input stage
        topics = list(T.INPUT_TYPES)
        self._offsets, self._gains, self._drifts = (self.inputs.offsets(topics), self.inputs.gains(topics),
                                                    self.inputs.drifts(topics))
        self._delay_rear = cfg.mode == "road" and self.inputs.delays_rear
        self._rear_delay = self.inputs.rear_delay_function()
        self._wheelbase = self.inputs.rear_wheelbase()
        self.rear_contact = RearContact()  # the front's recent profile, for the rear tyre
        driven = driving_nodes(lin, cfg.mode)
        if cfg.mode == "imu_seat" and len(driven) > 1:
            raise MotoVibError(f"imu_seat mode: the model joins the rider to {', '.join(driven[1:])} across the seat, "
                               "and this mode measures the seat's motion only; expected mode road for this model")
        primary, secondary = {"road": (T.ROAD_FRONT, T.ROAD_REAR), "imu_seat": (T.IMU_SEAT, None),
                              "imu_axles": (T.IMU_FRONT_AXLE, T.IMU_REAR_AXLE)}[cfg.mode]
        self.driver = _Driver(primary, secondary)
        self.sensors = LiveSensorChain.of(self.inputs, primary, secondary)  # the model's sensor low-pass filters
        self.measured_topics = {T.IMU_SEAT: "seat", T.IMU_HEAD: "head", T.SEAT_FORCE: "force"}
        if lin.seat in driven:
            del self.measured_topics[T.IMU_SEAT]  # the seat drives the model: nothing to compare it with
        self.stepping = RideStepping(self.model, cfg.mode, [f"acc.{self.model.seat}", f"acc.{self.model.head}",
                                                            "seat_force"])  # regime by regime
        self.gates = {t: InputGate(t, *topic_limits(t, g), gap_s=1e9 if t == T.SPEED else cfg.gap_s)
                      for t in (T.ROAD_FRONT, T.ROAD_REAR, T.SPEED, T.SEAT_FORCE, T.IMU_SEAT, T.IMU_HEAD,
                                T.IMU_FRONT_AXLE, T.IMU_REAR_AXLE)}
        self.means = {t: RunningMean(cfg.mean_tau_s) for t in (T.IMU_SEAT, T.IMU_HEAD, T.SEAT_FORCE)}
        self.counters: dict[str, int] = dict.fromkeys(
            ("resets", "gap_restarts", "secondary_stale", "predictions", "unmatched_measurements", "nan_suppressed"), 0)
        self.comparator = Comparator(cfg.mean_tau_s, cfg.nrmse_tau_s, cfg.mode != "road", self.counters)
        self.spectra = SpectraMonitor(cfg.spectrum_rate_hz, cfg.spectrum_f_min_hz, cfg.spectrum_f_max_hz,
                                      cfg.spectrum_bins, cfg.spectrum_window_s, cfg.spectrum_forgetting_s,
                                      cfg.spectrum_period_s, cfg.gap_s)
        self.exposure_monitor = ExposureMonitor(cfg.daily_exposure_h, cfg.exposure_period_s)
        self.exposure = self.exposure_monitor.sides  # "measured", "predicted"
        self.speed: float | None = None
        self.latest_stamp = -math.inf
        self._n_pred = 0
        self._emit_blocks = False  # push_block's predictions come back as PublicationBlock

    # -- input ------------------------------------------------------------------------------------
    def push(self, topic: str, stamp: float, value: float) -> list[Publication]:
        """Feed one sample; returns what to publish. Never raises on bad data."""
        if topic not in self.gates:
            return []
        out: list[Publication] = []
        self._accept(topic, stamp, value, out)
        self._publish_monitors(out)
        return out

    def push_block(self, topic: str, stamps: Sequence[float], values: Sequence[float]
                   ) -> list[Publication | PublicationBlock]:
        """Feed several samples of one topic in arrival order (every one waiting in a live node's queue).

        The driving input's samples are gated one by one, then the model steps them together
        (:meth:`~moto_vib_ros.dynamics.simulate.StreamingSimulator.step_block`), the spectra resample
        them together, and the predictions come back as one :class:`PublicationBlock` per topic. The
        values equal :meth:`push`'s sample by sample (to rounding); spectra, exposure and NRMSE are
        published at the block's end, and the secondary input's sync timeout counts from the block's
        newest sample. Other topics go through :meth:`push`. Never raises on bad data.
        """
        if topic != self.driver.primary or topic not in self.gates:
            return [q for s, v in zip(stamps, values, strict=True) for q in self.push(topic, s, v)]
        out: list[Publication | PublicationBlock] = []
        self._emit_blocks = True
        try:
            for s, v in zip(stamps, values, strict=True):
                self._accept(topic, s, v, out, drain=False)  # type: ignore[arg-type]
            self._drain_driver(out)  # type: ignore[arg-type]
        finally:
            self._emit_blocks = False
        self._publish_monitors(out)  # type: ignore[arg-type]
        return out

    def _publish_monitors(self, out: list[Publication]) -> None:
        self.spectra.maybe_publish(self.latest_stamp, out)
        self.exposure_monitor.maybe_publish(self.latest_stamp, out)

    def _accept(self, topic: str, stamp: float, value: float, out: list[Publication], drain: bool = True) -> None:
        """Gate one sample and route it; ``drain=False`` leaves driving samples queued for one block step."""
        gate = self.gates[topic]
        if self._offsets or self._gains or self._drifts:  # the input stage's sensor effects: true time and value
            rate, since = self._drifts.get(topic, (0.0, 0.0))
            stamp = (stamp - self._offsets.get(topic, 0.0) + rate * since) / (1.0 + rate)
            value = value / self._gains.get(topic, 1.0)
        verdict = gate.check(stamp, value)
        if verdict is Verdict.REJECT:
            return
        d = self.driver
        if not drain and verdict is not Verdict.ACCEPT:  # what came before a gap or a jump: stepped and
            self._drain_driver(out)  # published (spectra, exposure) before the restart, as sample by sample
            self._publish_monitors(out)
        if verdict is Verdict.TIME_JUMP:
            self._reset_all()
            self.latest_stamp = stamp
        self.latest_stamp = max(self.latest_stamp, stamp)
        self.stepping.saw(stamp)  # a timed effect's moments count from the ride's first sample, as offline
        if topic == T.SPEED:
            self.speed = value
            return
        if topic == d.primary:
            if verdict is Verdict.GAP:
                self._restart_integration()
            d.queue.append((stamp, self._drive_value(topic, value)))
            if drain:
                self._drain_driver(out)
        elif topic == d.secondary:
            if verdict is Verdict.GAP:
                d.sec_hist.clear()
            d.sec_seen = True
            d.sec_hist.append((stamp, self._drive_value(topic, value)))
            self._drain_driver(out)
        if topic in self.measured_topics:
            self._measured(topic, stamp, value, verdict, out)

    @property
    def primary_topic(self) -> str:
        """The driving input whose samples set the model's steps (``/road/front``, ``/imu/seat``, ...)."""
        return self.driver.primary

    @property
    def secondary_topic(self) -> str | None:
        """The second driving input (``/road/rear``, ``/imu/rear_axle``), None in ``imu_seat`` mode."""
        return self.driver.secondary

    def secondary_absent(self) -> None:
        """Nobody publishes the secondary driving input (``/road/rear``, ``/imu/rear_axle``): drive without
        waiting ``sync_timeout_s`` for it (rear = front, as the paper does); a sample that comes later is used."""
        d = self.driver
        if d.secondary is not None and not d.sec_seen:
            d.sec_absent = True

    def _drive_value(self, topic: str, value: float) -> float:
        return value if topic in (T.ROAD_FRONT, T.ROAD_REAR) else value - self.gravity  # specific force -> accel

    def _secondary_at(self, t: float) -> tuple[float | None, bool]:
        """(value, ready): the secondary input at ``t``; not ready while it may still arrive."""
        d = self.driver
        if d.secondary is None:
            return None, True
        newest = d.queue[-1][0] if d.queue else t  # the primary has run this far ahead
        if not d.sec_seen:  # absent (the paper's case: rear = front) once the primary ran sync_timeout ahead
            if not d.sec_absent and d.queue and newest - d.queue[0][0] > self.config.sync_timeout_s:
                d.sec_absent = True
            return None, d.sec_absent
        if not d.sec_hist:
            return None, True
        hist = d.sec_hist
        if hist[-1][0] >= t:
            while len(hist) >= 2 and hist[1][0] <= t:
                hist.popleft()
            (t0, v0) = hist[0]
            if t0 >= t or len(hist) == 1:
                return v0, True
            t1, v1 = hist[1]
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0), True
        if newest - hist[-1][0] > self.config.sync_timeout_s:
            self.counters["secondary_stale"] += 1
            return hist[-1][1], True
        return None, False

    def _drain_driver(self, out: list[Publication]) -> None:
        d = self.driver
        ts: list[float] = []
        vps: list[float] = []
        vss: list[float] = []
        while d.queue:
            t, vp = d.queue[0]
            vs, ready = self._secondary_at(t)
            if not ready:
                break
            d.queue.popleft()
            if vs is None and self._delay_rear:
                vs = self._delayed_front(t, vp)
            ts.append(t)
            vps.append(vp)
            vss.append(vp if vs is None else vs)
        st = self.stepper
        least = BLOCK_MIN_STEPS_COMPILED if isinstance(st, StreamingSimulator) and st.compiled else BLOCK_MIN_STEPS
        if isinstance(st, StreamingSimulator) and len(ts) >= least:
            if st.time is None:
                self._step(ts[0], vps[0], vss[0], out)
                del ts[0], vps[0], vss[0]
            t = np.array(ts)
            start = st.time
            if t.size >= least and start is not None and t[0] > start and (np.diff(t) > 0).all():
                self._step_block(t, np.array(vps), np.array(vss), out)
                return
        for t, vp, vs in zip(ts, vps, vss, strict=True):
            self._step(t, vp, vs, out)

    @property
    def stepper(self) -> Stepper:
        return self.stepping.stepper

    @property
    def ss(self) -> StateSpace:
        return self.stepping.state_space

    def _delayed_front(self, t: float, front: float) -> float:
        """The rear road: the front's profile a wheelbase of travel behind (or ``delay_s`` earlier)."""
        return self.rear_contact.push(t, front, self.speed, self._wheelbase, self._rear_delay(self.speed) or 0.0)

    def _step(self, t: float, vp: float, vs: float, out: list[Publication]) -> None:
        u = [vp] if self.driver.secondary is None else [vp, vs]
        if self.stepper.time is None:
            self.stepping.begin(t)
            y = self.stepper.reset(t, u)
        elif t <= self.stepper.time:
            return
        else:
            y = self.stepper.step(t, u)
        seat, head, force = float(y[0]), float(y[1]), float(y[2])
        if not (math.isfinite(seat) and math.isfinite(head) and math.isfinite(force)):
            self.counters["nan_suppressed"] += 1  # cannot happen for a stable model; never publish it
            self._restart_integration()
            return
        if (change := self.stepping.next_change) is not None and t >= change:
            self.stepping.switch(t, u)
        self.counters["predictions"] += 1
        self.comparator.predicted(t, *self.sensors.predictions(t, (seat, head, force)))  # as the sensors read them
        self._n_pred += 1
        if self._n_pred % self.config.publish_decimation == 0:
            out.append(Publication(T.PRED_SEAT_ACCEL, t, "accel", seat))
            out.append(Publication(T.PRED_HEAD_ACCEL, t, "accel", head))
            out.append(Publication(T.PRED_SEAT_FORCE, t, "force", force))
        for name, v in (("pred_seat", seat), ("pred_head", head), ("pred_force", force)):
            self.spectra.feed(name, t, v)
        if self.config.mode == "imu_seat":
            self.spectra.feed("meas_seat", t, vp)
            self.exposure["measured"].push(t, vp)
        else:
            self.exposure["predicted"].push(t, seat)
        self.comparator.match(out)

    def _step_block(self, t: np.ndarray, vp: np.ndarray, vs: np.ndarray, out: list[Publication],
                    to_change: bool = False) -> None:
        """:meth:`_step` for increasing stamps after the stepper's time, all at once (a linear model)."""
        assert isinstance(self.stepper, StreamingSimulator)
        u = vp[:, None] if self.driver.secondary is None else np.column_stack([vp, vs])
        if not to_change and (change := self.stepping.next_change) is not None and t[-1] >= change:
            k = int(np.searchsorted(t, change)) + 1  # to the change's first sample, then the rest
            self._step_block(t[:k], vp[:k], vs[:k], out, to_change=True)
            if self.stepper.time == t[k - 1]:  # not restarted by a non-finite output
                self.stepping.switch(float(t[k - 1]), u[k - 1])
            if isinstance(self.stepper, StreamingSimulator) and k < t.size:
                self._step_block(t[k:], vp[k:], vs[k:], out)
            else:  # the next regime has element laws: their loop steps one sample at a time
                for i in range(k, t.size):
                    self._step(float(t[i]), float(vp[i]), float(vs[i]), out)
            return
        y = self.stepper.step_block(t, u)
        if not np.isfinite(y).all():
            self.counters["nan_suppressed"] += 1  # cannot happen for a stable model; never publish it
            self._restart_integration()
            return
        seat, head, force = y[:, 0], y[:, 1], y[:, 2]
        n = t.size
        self.counters["predictions"] += n
        tl, seat_l = t.tolist(), seat.tolist()
        read = self.sensors.prediction_block(t, (seat, head, force))  # as the compared sensors read them
        self.comparator.predicted_many(list(zip(tl, *(v.tolist() for v in read), strict=True)))
        dec = self.config.publish_decimation
        first = (-self._n_pred - 1) % dec  # the samples whose running count is a multiple of dec
        self._n_pred += n
        preds = ((T.PRED_SEAT_ACCEL, "accel", seat), (T.PRED_HEAD_ACCEL, "accel", head),
                 (T.PRED_SEAT_FORCE, "force", force))
        if self._emit_blocks:
            out.extend([PublicationBlock(tp, t[first::dec], kind, v[first::dec])  # type: ignore[misc]
                        for tp, kind, v in preds])
        else:
            for k in range(first, n, dec):
                out.extend([Publication(tp, tl[k], kind, float(v[k])) for tp, kind, v in preds])
        for name, v in (("pred_seat", seat), ("pred_head", head), ("pred_force", force)):
            self.spectra.feed_block(name, t, v)
        if self.config.mode == "imu_seat":
            self.spectra.feed_block("meas_seat", t, vp)
            self.exposure["measured"].push_many(tl, vp.tolist())
        else:
            self.exposure["predicted"].push_many(tl, seat_l)
        self.comparator.match(out)

    # -- measurements and residuals ----------------------------------------------------------------
    def _measured(self, topic: str, stamp: float, value: float, verdict: Verdict, out: list[Publication]) -> None:
        key = self.measured_topics[topic]
        if key == "seat":
            self.exposure["measured"].push(stamp, value - self.gravity)
        if verdict is Verdict.GAP:
            self.spectra.gap(f"meas_{key}")
        mean = self.means[topic].update(stamp, value)
        dyn = value - mean
        self.spectra.feed(f"meas_{key}", stamp, dyn)
        self.comparator.measured(stamp, key, self.sensors.measurement(key, stamp, dyn))
        self.comparator.match(out)

    # -- resets ------------------------------------------------------------------------------------
    def _restart_integration(self) -> None:
        """After a gap: start again from rest at the next driving sample."""
        self.counters["gap_restarts"] += 1
        self.stepping.restart()
        self.rear_contact.clear()
        self.comparator.restart()
        self.sensors.reset_predicted()
        self.spectra.restart_model()

    def _reset_all(self) -> None:
        """A confirmed time jump (a looped replay, a clock step): every stream starts over; long-run
        spectra stay."""
        self.counters["resets"] += 1
        self.stepping.new_ride()
        self.rear_contact.clear()
        self.comparator.reset()
        self.sensors.reset()
        d = self.driver
        d.queue.clear()
        d.sec_hist.clear()
        for gate in self.gates.values():
            gate.restart()
        self.spectra.reset()
        for m in self.means.values():
            m.reset()
        self.exposure_monitor.restart_stream()

    # -- diagnostics -------------------------------------------------------------------------------
    def diagnostics(self) -> dict[str, Any]:
        streams = {}
        for topic, gate in self.gates.items():
            st = gate.stats
            if st.accepted == 0 and not st.rejected:
                continue
            streams[topic] = {
                "rate_hz": round(st.rate_hz(), 3),
                "accepted": st.accepted,
                "rejected": dict(st.rejected),
                "events": dict(st.events),
                "last_stamp": st.last_stamp,
            }
        return {
            "mode": self.config.mode,
            "model": self.model.name,
            "effects": [e.name for e in self.model.effects],
            **self.stepping.diagnostics(),
            "stepping": ("feedback" if not isinstance(st := self.stepper, StreamingSimulator)  # element laws' loop
                         else "compiled" if st.compiled else "numpy"),
            "streams": streams,
            "counters": dict(self.counters),
            "pending_driver_samples": len(self.driver.queue), "pending_measurements": len(self.comparator.pending),
            "spectrum_averages": self.spectra.averages(),
            "nrmse": {k: v.value for k, v in self.comparator.nrmse.items()},
            "speed_m_s": self.speed,
            "exposure": self.exposure_monitor.diagnostics(),
        }
