"""The node's health as /diagnostics shows it: a level and a message per input stream and for the model,
windowed so a warning clears after a clean period instead of lasting the session.

Levels follow diagnostic_msgs/DiagnosticStatus: OK 0, WARN 1, ERROR 2, STALE 3. Plain Python: the
ROS adapter only turns the result into messages.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

OK, WARN, ERROR, STALE = 0, 1, 2, 3
WINDOW_S = 10.0  # rejections or events within this long (wall time) keep a stream at WARN
NRMSE_WARN = 0.5  # a running NRMSE above this: the model does not explain that measurement


@dataclass(frozen=True)
class Health:
    level: int
    message: str


class StreamHealth:
    """Windowed health of every input stream: call :meth:`update` once per diagnostics period."""

    def __init__(self, window_s: float = WINDOW_S) -> None:
        self.window_s = window_s
        # topic -> (wall s, rejected, events, lost)
        self._history: dict[str, deque[tuple[float, int, int, int]]] = {}

    def update(self, now: float, streams: Mapping[str, Mapping[str, Any]], stale: Mapping[str, bool],
               silent: Mapping[str, bool], driving: str, lost: Mapping[str, int] | None = None,
               contract: Mapping[str, str] | None = None) -> dict[str, Health]:
        """Per topic: STALE if it has a publisher and no sample for a while (ERROR for the driving input),
        WARN if samples were rejected or lost before the node took them (``lost``: sequence gaps) or
        events (gap, time jump) happened within the window, or if its samples depart from the topic
        contract (``contract``: the standing finding, :class:`~moto_vib_ros.live.contract_watch.ContractWatch`),
        else OK."""
        out: dict[str, Health] = {}
        for topic in sorted(set(streams) | {t for t, s in silent.items() if s}):
            s = streams.get(topic)
            if s is None or silent.get(topic, False):
                level = ERROR if topic == driving else STALE
                out[topic] = Health(level, "publisher present, no sample received" if s is None else
                                    "stale: no sample recently")
                continue
            rejected, events = sum(s["rejected"].values()), sum(s["events"].values())
            n_lost = (lost or {}).get(topic, 0)
            hist = self._history.setdefault(topic, deque())
            hist.append((now, rejected, events, n_lost))
            while len(hist) > 1 and hist[1][0] <= now - self.window_s:
                hist.popleft()
            then = hist[0]
            new_rej, new_ev, new_lost = rejected - then[1], events - then[2], n_lost - then[3]
            if stale.get(topic, False):
                out[topic] = Health(ERROR if topic == driving else STALE, "stale: no sample recently")
            elif new_rej or new_ev or new_lost:
                what = [f"{new_rej} rejected"] if new_rej else []
                what += [f"{new_lost} lost before the node took them"] if new_lost else []
                what += [f"{new_ev} events"] if new_ev else []
                out[topic] = Health(WARN, f"{', '.join(what)} in the last {self.window_s:g} s")
            else:
                out[topic] = Health(OK, "ok")
            finding = (contract or {}).get(topic)
            if finding and out[topic].level in (OK, WARN):
                kept = [] if out[topic].level == OK else [out[topic].message]
                out[topic] = Health(WARN, "; ".join([finding, *kept]))
        return out


def model_health(nrmse: Mapping[str, float], internal_errors: int, driving_level: int | None) -> Health:
    """The model's status: ERROR without its driving input, WARN when a running NRMSE shows the model does
    not explain a measurement (or messages failed), else OK."""
    if driving_level in (ERROR, STALE):
        return Health(ERROR, "no driving input: nothing is predicted")
    high = {k: v for k, v in nrmse.items() if v > NRMSE_WARN}
    if high:
        worst = ", ".join(f"{k} {v:.2f}" for k, v in sorted(high.items()))
        return Health(WARN, f"running NRMSE {worst} > {NRMSE_WARN}: the model does not explain the measurement "
                            "(moto-vib diagnose finds what it lacks)")
    if internal_errors:
        return Health(WARN, f"{internal_errors} messages could not be processed")
    return Health(OK, "running")
