"""`diagnose` on SYNTHETIC rides whose sensors, not the body, differ from the model: a calibration error
(test/support/effect_plants.py makes the sensor read a multiple of what it senses, gravity or weight included).

The code under test is given only the bag and the paper's model. A sensor's gain acts on one stream and
so on every comparison that uses it (a seat IMU's on road -> seat, and, as the rider path's drive, on
seat -> head and seat -> force), which no change of the body does: it must be named as the sensor's
gain, within 2 % and inside its 95 % interval, with no physical effect beside it, and no comparison's
held-out error left worse than before.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.diagnose import diagnose
from moto_vib_ros.live.pipeline import LivePipeline, PipelineConfig
from moto_vib_ros.model import load_model, save_model
from moto_vib_ros.recording.dataset import load_bag

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant

DURATION_S = 50.0


def _rates(road: float, seat: float, head: float, force: float) -> dict[str, float]:
    return {T.ROAD_FRONT: road, T.ROAD_REAR: road, T.IMU_SEAT: seat, T.IMU_HEAD: head, T.SEAT_FORCE: force}


@pytest.mark.parametrize("topic,gain,rates,seed", [
    (T.IMU_SEAT, 1.08, _rates(400, 400, 400, 250), 61),  # reads 8 % high: the seat IMU of the road and rider paths
    (T.IMU_HEAD, 0.94, _rates(500, 400, 250, 200), 62),
    (T.SEAT_FORCE, 1.05, _rates(250, 500, 500, 500), 63),
])
def test_a_sensor_gain_is_found_as_the_sensor_not_as_physics(tmp_path, topic, gain, rates, seed):
    plant = Plant.paper()  # SYNTHETIC plant netlist of test/support/plants.py (its own M, C, K)
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    rear = shifted(front, 0.15)
    t = np.arange(0.0, DURATION_S, 1.0 / PLANT_RATE_HZ)
    bag = write_ride(tmp_path / "ride", plant, steady_state_plant(plant, front, rear, t), t, front, rear, rates, seed,
                     sensor_gains={topic: gain}, label="a sensor gain")
    run = diagnose(bag, load_model())
    res = run.to_dict()
    found = [(e["name"], e["parameters"], e["intervals"]) for e in res["effects"]]
    print(f"\nSENSOR GAIN {topic} x {gain}: {res['verdict']}; {found}; not reported {res['not_reported']}")
    assert [(e["name"], e["parameters"]["topic"]) for e in res["effects"]] == [("sensor_gain", topic)], res["effects"]
    eff = res["effects"][0]
    lo, hi = eff["intervals"]["gain"]
    assert lo <= gain <= hi and eff["parameters"]["gain"] == pytest.approx(gain, rel=0.02), eff
    before, after = res["error_before"]["by_comparison"], res["error_after"]["by_comparison"]
    assert all(after[k] <= before[k] * 1.02 for k in before), (before, after)
    assert res["verdict"] == "explained"
    # the augmented model, written and read back as a file, runs in the node's pipeline on the same ride and
    # divides the gain out of the stream: the live residual, regressed on the prediction (which the gain does
    # not change), loses (1 - 1/gain) of the measurement's share, (1 - 1/g)(1 + b) for b the paper model's
    save_model(run.final_model, tmp_path / "augmented_model.yaml")
    augmented = load_model(tmp_path / "augmented_model.yaml")
    got = [(e.name, e.target, round(e.gain, 6)) for e in augmented.effects]  # the JSON rounds to 6 digits
    assert got == [("sensor_gain", topic, eff["parameters"]["gain"])], got
    ride = load_bag(bag)
    events = sorted((float(ti), tp, float(vi)) for tp, st in ride.streams.items()
                    for ti, vi in zip(st.t, st.v, strict=True))
    meas_topic, resid_topic = {T.IMU_SEAT: (T.MEAS_SEAT_ACCEL, T.RESID_SEAT_ACCEL),
                               T.IMU_HEAD: (T.MEAS_HEAD_ACCEL, T.RESID_HEAD_ACCEL),
                               T.SEAT_FORCE: (T.MEAS_SEAT_FORCE, T.RESID_SEAT_FORCE)}[topic]

    def residual_share(model):
        pipe, meas, resid = LivePipeline(PipelineConfig(mode="road"), model), {}, {}
        for ti, tp, vi in events:
            for pub in pipe.push(tp, ti, vi):
                if pub.topic in (meas_topic, resid_topic):
                    (meas if pub.topic == meas_topic else resid)[pub.stamp] = float(pub.value)
        stamps = sorted(set(meas) & set(resid))[len(resid) // 5:]  # past the model's start from rest
        r = np.array([resid[s] for s in stamps])
        p = np.array([meas[s] for s in stamps]) - r  # the prediction at the measured stamp
        # in the model's band (0.5-20 Hz): above it the prediction carries the road sensor's noise
        sos = signal.butter(4, (0.5, 20.0), btype="bandpass", fs=rates[topic], output="sos")
        r, p = signal.sosfiltfilt(sos, r), signal.sosfiltfilt(sos, p)
        return float(r @ p / (p @ p))

    paper, fixed = residual_share(load_model()), residual_share(augmented)
    g = eff["parameters"]["gain"]
    assert paper - fixed == pytest.approx((1 - 1 / g) * (1 + paper), abs=1e-4), (paper, fixed)
    assert paper - fixed == pytest.approx((1 - 1 / gain) * (1 + paper), abs=0.01), (paper, fixed)  # the true gain
