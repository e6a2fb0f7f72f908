"""The node's parameters, declared once: name, default, range or choices, description, and whether the
live pipeline takes it. The ROS node declares them from this table, :class:`~.pipeline.PipelineConfig`
is built from it, and ``config/moto_vib_node.yaml`` is tested against it."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from moto_vib_ros.dynamics.statespace import MODES
from moto_vib_ros.errors import MotoVibError


@dataclass(frozen=True)
class NodeParameter:
    """One ROS parameter: ``default`` sets its type; numbers have ``low``/``high``, texts may have ``choices``.
    ``pipeline``: the :class:`~.pipeline.PipelineConfig` field it sets (None: the node's own)."""

    name: str
    default: bool | int | float | str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    pipeline: str | None = None

    def check(self, value: Any) -> Any:
        """``value`` if it has this parameter's type and lies in its range or choices, else a ValueError."""
        kind = type(self.default)
        ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise MotoVibError(f"parameter {self.name}: got {value!r}, expected a value of type {kind.__name__}")
        if self.low is not None and self.high is not None and not (self.low <= value <= self.high):
            raise MotoVibError(f"parameter {self.name}: got {value!r}, expected {self.low:g} to {self.high:g}")
        if self.choices and value not in self.choices:
            raise MotoVibError(f"parameter {self.name}: got {value!r}, expected one of {', '.join(self.choices)}")
        return value


def _p(name: str, default: bool | int | float | str, description: str, low: float | None = None,
       high: float | None = None, choices: tuple[str, ...] = (), pipeline: bool = False) -> NodeParameter:
    return NodeParameter(name, default, description, low, high, choices, name if pipeline else None)


NODE_PARAMETERS: tuple[NodeParameter, ...] = (
    _p("mode", "road", "input mode", choices=MODES, pipeline=True),
    NodeParameter("model", "", "model YAML path ('' = the paper's model)", pipeline="model_path"),
    _p("record", True, "record every input and output to an MCAP bag"),
    _p("record_dir", "", "bag directory to create ('' = ./moto_vib_<date>_<time>)"),
    _p("record_split_duration_s", 60.0, "new bag file after this much time (0 = never) [s]", 0.0, 86400.0),
    _p("record_split_size_mb", 256, "new bag file after this size [MiB]", 1, 100000),
    _p("record_flush_period_s", 0.5, "flush recorded data to disk at least this often [s]", 0.05, 1.0),
    _p("input_reliability", "sensor_data", "QoS of input subscriptions", choices=("sensor_data", "reliable")),
    _p("input_queue_depth", 1000, "input subscription queue depth", 1, 100000),
    _p("output_queue_depth", 2000,
       "output history depth: how many messages a reliable subscriber may fall behind before it loses some",
       1, 100000),
    _p("realtime_priority", 0, "SCHED_FIFO priority of the input thread (0 = normal scheduling)", 0, 99),
    _p("spectrum_rate_hz", 200.0, "grid rate of the running spectra [Hz]", 50.0, 2000.0, pipeline=True),
    _p("spectrum_f_min_hz", 0.5, "lowest spectrum bin [Hz]", 0.05, 10.0, pipeline=True),
    _p("spectrum_f_max_hz", 20.0, "highest spectrum bin [Hz]", 1.0, 200.0, pipeline=True),
    _p("spectrum_bins", 24, "number of log-spaced spectrum bins", 4, 200, pipeline=True),
    _p("spectrum_window_s", 8.0, "Welch block length [s]", 1.0, 120.0, pipeline=True),
    _p("spectrum_forgetting_s", 60.0, "time constant of the exponential forgetting [s]", 1.0, 3600.0,
       pipeline=True),
    _p("spectrum_period_s", 1.0, "spectrum publication period (stamp time) [s]", 0.05, 60.0, pipeline=True),
    _p("nrmse_tau_s", 10.0, "time constant of the running NRMSE [s]", 0.5, 600.0, pipeline=True),
    _p("mean_tau_s", 10.0, "time constant of the running mean removed from measured signals [s]", 0.5, 600.0,
       pipeline=True),
    _p("gap_s", 0.5, "a stamp step longer than this restarts integration [s]", 0.001, 60.0, pipeline=True),
    _p("sync_timeout_s", 0.25, "wait this long (stamp time) for the second driving input [s]", 0.0, 10.0,
       pipeline=True),
    _p("publish_decimation", 1, "publish every n-th prediction", 1, 1000, pipeline=True),
    _p("diagnostics_period_s", 1.0, "/diagnostics period [s]", 0.1, 60.0),
    _p("stale_after_s", 2.0, "an input silent this long (wall time) is reported stale [s]", 0.1, 60.0),
    _p("exposure_period_s", 1.0, "ISO 2631-1 exposure publication period (stamp time) [s]", 0.1, 60.0,
       pipeline=True),
    _p("daily_exposure_h", 8.0, "daily exposure time for A(8) and the daily VDV [h]", 0.01, 24.0, pipeline=True),
    _p("foxglove_port", 0, "Foxglove WebSocket server port, read-only (0 = off; needs the [foxglove] extra)",
       0, 65535),
    _p("foxglove_host", "127.0.0.1",
       "address the Foxglove server binds; anything but 127.0.0.1 shows the rider's data to that network"),
)
BY_NAME = {p.name: p for p in NODE_PARAMETERS}


def pipeline_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """The :class:`~.pipeline.PipelineConfig` keyword arguments from node parameter values (checked)."""
    out: dict[str, Any] = {}
    for p in NODE_PARAMETERS:
        if p.pipeline is None or p.name not in values:
            continue
        v = p.check(values[p.name])
        out[p.pipeline] = (v or None) if p.pipeline == "model_path" else v
    return out


def pipeline_fields() -> list[tuple[str, Any, Any]]:
    """``(field, type, dataclasses.field)`` of every parameter the live pipeline takes, in the table's order:
    the fields :class:`~.pipeline.PipelineConfig` is made of (the model's path None for the paper's model)."""
    out: list[tuple[str, Any, Any]] = []
    for p in NODE_PARAMETERS:
        if p.pipeline == "model_path":
            out.append((p.pipeline, "str | None", dataclasses.field(default=None)))
        elif p.pipeline is not None:
            out.append((p.pipeline, type(p.default).__name__, dataclasses.field(default=p.default)))
    return out
