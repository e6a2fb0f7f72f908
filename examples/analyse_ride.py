"""Example: a lab script analysing a ride bag with moto_vib_ros, no ROS needed.

    python examples/analyse_ride.py bags/iso8608_class_c [--model my_model.yaml]

Loads the bag into time-aligned arrays by header.stamp, prints rates and gaps, runs the model on the
recorded road input, compares predicted and measured seat acceleration, and prints the measured STH
against the model and the rider's ISO 2631-1 exposure.
"""

from __future__ import annotations

import argparse

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.analysis.exposure import exposure_of_bag
from moto_vib_ros.analysis.validate import validate
from moto_vib_ros.dynamics.frequency import rider_responses
from moto_vib_ros.dynamics.nonlinear import simulate_model
from moto_vib_ros.model import load_model
from moto_vib_ros.model.realisation import InputTransform
from moto_vib_ros.recording.dataset import load_bag


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag")
    ap.add_argument("--model")
    args = ap.parse_args()
    model = load_model(args.model)
    ride = load_bag(args.bag)
    for topic, info in ride.report().items():
        print(f"{topic:24s} {info['samples']:7d} samples at {info['rate_hz']:7.1f} Hz, {info['gaps']} gaps")

    front = ride.streams[T.ROAD_FRONT]
    rear = ride.streams.get(T.ROAD_REAR)
    inputs = InputTransform(model)  # the model's input effects: stamp offsets, wheelbase delay
    t = inputs.true_times(T.ROAD_FRONT, front.t)
    speed = ride.streams.get(T.SPEED)
    v = float(np.median(speed.v)) if speed is not None and speed.v.size else None
    # a measured rear road, or the front through the model's input stage (delayed by its wheelbase, or as the paper)
    u = np.column_stack([front.v, np.interp(t, inputs.true_times(T.ROAD_REAR, rear.t), rear.v)]) if rear else front.v
    pred = simulate_model(model, t, u, outputs=["acc.seat"], speed_m_s=v)
    if T.IMU_SEAT in ride.streams:
        seat = ride.streams[T.IMU_SEAT]
        meas = np.interp(pred.t, inputs.true_times(T.IMU_SEAT, seat.t), seat.v, left=np.nan, right=np.nan)
        meas -= model.gravity
        ok = np.isfinite(meas)
        nrmse = np.sqrt(np.mean((meas[ok] - pred["acc.seat"][ok]) ** 2)) / np.std(meas[ok])
        print(f"seat acceleration: measured rms {np.std(meas[ok]):.3f} m/s^2, predicted rms "
              f"{np.std(pred['acc.seat'][ok]):.3f} m/s^2, NRMSE {nrmse:.3f}")

    res = validate(args.bag, model)
    if "sth" in res["quantities"]:
        e = res["quantities"]["sth"]
        f = np.array(e["freq_hz"])
        i = int(np.argmax(e["measured_magnitude"]))
        print(f"measured STH peak {e['measured_magnitude'][i]:.3f} at {f[i]:.2f} Hz; model "
              f"{np.abs(rider_responses(model, [f[i]]).sth.value[0]):.3f}; eps {e['eps_model_vs_measured']:.4f}")
    if T.IMU_SEAT in ride.streams:
        ex, _ = exposure_of_bag(args.bag, gravity=model.gravity)
        print(f"ISO 2631-1: a_w {ex['offline']['aw_rms']:.3f} m/s^2, VDV {ex['offline']['vdv']:.3f} m/s^1.75, "
              f"time to the EU action value {ex['offline']['time_to_action_a8_s'] / 3600:.2f} h")


if __name__ == "__main__":
    main()
