"""The live pipeline's residual on a recorded ride, as a test reads it: every sample pushed in stamp order."""

from __future__ import annotations

import numpy as np
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.recording.dataset import load_bag


def live_head_nrmse(bag, model, mode: str, rate_hz: float) -> float:
    """The live head residual's NRMSE in the band (0.5-20 Hz), past the model's start from rest (the first
    fifth of the matched samples); ``rate_hz``: the head IMU's rate."""
    ride = load_bag(bag)
    events = sorted((float(ti), tp, float(vi)) for tp, st in ride.streams.items()
                    for ti, vi in zip(st.t, st.v, strict=True))
    pipe, meas, resid = LivePipeline(PipelineConfig(mode=mode), model), {}, {}
    for ti, tp, vi in events:
        for pub in pipe.push(tp, ti, vi):
            if pub.topic in (T.MEAS_HEAD_ACCEL, T.RESID_HEAD_ACCEL):
                (meas if pub.topic == T.MEAS_HEAD_ACCEL else resid)[pub.stamp] = float(pub.value)
    stamps = sorted(set(meas) & set(resid))[len(resid) // 5:]
    sos = signal.butter(4, (0.5, 20.0), btype="bandpass", fs=rate_hz, output="sos")
    r = signal.sosfiltfilt(sos, np.array([resid[s] for s in stamps]))
    m = signal.sosfiltfilt(sos, np.array([meas[s] for s in stamps]))
    return float(np.sqrt(np.mean(r**2) / np.mean(m**2)))
