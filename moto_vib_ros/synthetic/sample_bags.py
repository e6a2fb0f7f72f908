"""SYNTHETIC sample bags, made deterministically (``moto-vib make-samples --out bags``).

Every bag made here is synthetic: its metadata ``custom_data`` says so, every frame_id is
``synthetic_*``, and the README labels it. The "measured" signals come from a reference plant that
integrates differently from the node (the model at 4 kHz, then anti-aliased decimation to each
sensor's rate) with sensor noise added:

* ``rig_sine_sweep`` - the paper's rig test: a logarithmic sine sweep 0.1-20 Hz, 15 mm, both wheels
  driven by the same displacement (eq. 2); seat/head IMUs and seat force pad.
* ``iso8608_class_c`` - a random ISO 8608 class C road ridden at 23.56 km/h. Only the front profile
  is in the bag (``/road/front``, plus ``/vehicle/speed``); the plant's rear wheel meets the same
  profile a wheelbase (1.23 m) later, as on a real road. The model as published ignores this, so the
  bag carries an effect the model lacks.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import signal

from moto_vib_ros import topics as T
from moto_vib_ros.cli_args import OneLineParser, error_line
from moto_vib_ros.dynamics.simulate import simulate
from moto_vib_ros.dynamics.statespace import road_state_space
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.model import Model, ModelConfigError, load_model
from moto_vib_ros.progress import LazyBar
from moto_vib_ros.recording.contract_bag import frame_id, write_contract_bag

PLANT_RATE_HZ = 4000.0
SAMPLE_NAMES = ("rig_sine_sweep", "iso8608_class_c")
T0_S = 1_750_000_000.0  # bag start time [s since epoch]; arbitrary, fixed for determinism
ACCEL_NOISE = 0.03  # m/s^2 rms, a good MEMS accelerometer
FORCE_NOISE = 2.0  # N rms
ROAD_NOISE = 0.2e-3  # m rms, a laser profilometer
HONDA_WAVE_WHEELBASE_M = 1.23
PAPER_SPEED_M_S = 23.56 / 3.6


def log_sweep(t: np.ndarray, f0: float, f1: float, duration: float, amplitude: float) -> np.ndarray:
    """Exponential (log) sine sweep from ``f0`` to ``f1`` Hz over ``duration`` s."""
    k = np.log(f1 / f0) / duration
    phase = 2 * np.pi * f0 * (np.exp(k * np.clip(t, 0, None)) - 1) / k
    return amplitude * np.sin(phase) * (t >= 0)


def iso8608_multisine(rng: np.random.Generator, road_class: str, speed: float, f_lo: float = 0.2,
                      f_hi: float = 30.0, n: int = 400):
    """Road profile as a sum of harmonics with random phases, PSD per ISO 8608 (w = 2).

    ``Gd(n) = Gd(n0) (n / n0)^-2``, ``n0 = 0.1 cycle/m``; class geometric means ``Gd(n0)`` [m^3]:
    A 16e-6, B 64e-6, C 256e-6, D 1024e-6, E 4096e-6. Returns ``z(x)`` (x in m) and its spatial freqs.
    """
    gd0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}[road_class]
    n_sp = np.geomspace(f_lo / speed, f_hi / speed, n)  # spatial frequencies [cycle/m]
    dn = np.gradient(n_sp)
    amps = np.sqrt(2 * gd0 * (n_sp / 0.1) ** -2 * dn)
    phases = rng.uniform(0, 2 * np.pi, n)

    def z(x: np.ndarray) -> np.ndarray:
        out = np.zeros_like(x)
        for i0 in range(0, n, 50):  # chunks keep the (len(x), 50) temporaries small
            sl = slice(i0, i0 + 50)
            out += np.sin(2 * np.pi * np.multiply.outer(x, n_sp[sl]) + phases[sl]) @ amps[sl]
        return out

    return z, n_sp


def _plant_measurements(model: Model, t_fine: np.ndarray, road_front: np.ndarray, road_rear: np.ndarray,
                        warmup: int) -> dict[str, np.ndarray]:
    """SYNTHETIC plant at ``PLANT_RATE_HZ``: seat/head specific force and seat force (with weight)."""
    ss = road_state_space(model)
    # lfilter on every machine, numba or not: the committed sample bags are regenerated to 1e-12
    res = simulate(ss, t_fine, np.column_stack([road_front, road_rear]),
                   outputs=[f"acc.{model.seat}", f"acc.{model.head}", "seat_force"], engine="lfilter")
    g = model.gravity
    rider_mass = sum(model.masses[model.node_index(r)] for r in model.rider)
    return {
        T.IMU_SEAT: res[f"acc.{model.seat}"][warmup:] + g,
        T.IMU_HEAD: res[f"acc.{model.head}"][warmup:] + g,
        T.SEAT_FORCE: res["seat_force"][warmup:] + rider_mass * g,
    }


def _decimate(x: np.ndarray, fine_rate: float, rate: float) -> np.ndarray:
    factor = round(fine_rate / rate)
    if abs(fine_rate / factor - rate) > 1e-9:
        raise MotoVibError(f"sensor rate {rate} Hz must divide the plant rate {fine_rate} Hz")
    return signal.resample_poly(x, 1, factor)  # FIR anti-alias filter, zero phase


def _header(t: float, frame: str):
    ty = T.typestore().types
    ns = round(t * 1e9)
    return ty["std_msgs/msg/Header"](stamp=ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                     frame_id=frame)


def message_for(topic: str, t: float, value: float):
    """A rosbags message carrying ``value`` where the topic contract puts it."""
    ty = T.typestore().types
    msgtype = T.INPUT_TYPES[topic]
    frame = _frame(topic)
    vec = ty["geometry_msgs/msg/Vector3"]
    if msgtype == "geometry_msgs/msg/PointStamped":
        return ty[msgtype](header=_header(t, frame), point=ty["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=value))
    if msgtype == "sensor_msgs/msg/Imu":
        zero9 = np.zeros(9)
        return ty[msgtype](
            header=_header(t, frame),
            orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array([-1.0, *zero9[1:]]),  # -1: no orientation estimate (REP 145)
            angular_velocity=vec(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=zero9,
            linear_acceleration=vec(x=0.0, y=0.0, z=value),
            linear_acceleration_covariance=np.diag([0.0, 0.0, ACCEL_NOISE**2]).ravel(),
        )
    if msgtype == "geometry_msgs/msg/WrenchStamped":
        return ty[msgtype](header=_header(t, frame), wrench=ty["geometry_msgs/msg/Wrench"](
            force=vec(x=0.0, y=0.0, z=value), torque=vec(x=0.0, y=0.0, z=0.0)))
    if msgtype == "geometry_msgs/msg/TwistStamped":
        return ty[msgtype](header=_header(t, frame), twist=ty["geometry_msgs/msg/Twist"](
            linear=vec(x=value, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)))
    raise ValueError(f"no message layout for {topic}")


def _frame(topic: str) -> str:
    return frame_id(topic, "synthetic_")


def write_input_bag(path: str | Path, streams: dict[str, tuple[np.ndarray, np.ndarray]],
                    description: str) -> Path:
    """Write ``{topic: (t [s], value)}`` as a SYNTHETIC rosbag2 MCAP bag of contract messages, time-ordered."""
    return write_contract_bag(path, streams, {"synthetic": "true", "description": description}, "synthetic_",
                              ACCEL_NOISE**2)


def make_rig_sweep(out: Path, model: Model, seed: int = 1, duration: float = 100.0) -> Path:
    rng = np.random.default_rng(seed)
    warm = 5.0
    t_fine = np.arange(-warm, duration, 1 / PLANT_RATE_HZ)
    road = log_sweep(t_fine, 0.1, 20.0, duration, 0.015)
    meas = _plant_measurements(model, t_fine, road, road, round(warm * PLANT_RATE_HZ))
    t_fine = t_fine[round(warm * PLANT_RATE_HZ):]
    road_rate, imu_rate, force_rate = 250.0, 500.0, 250.0
    streams = {}
    for topic, rate in ((T.ROAD_FRONT, road_rate), (T.ROAD_REAR, road_rate)):
        ts = np.arange(0, duration, 1 / rate)
        streams[topic] = (T0_S + ts, log_sweep(ts, 0.1, 20.0, duration, 0.015) + rng.normal(0, 0.05e-3, ts.size))
    for topic, rate, noise in ((T.IMU_SEAT, imu_rate, ACCEL_NOISE), (T.IMU_HEAD, imu_rate, ACCEL_NOISE),
                               (T.SEAT_FORCE, force_rate, FORCE_NOISE)):
        v = _decimate(meas[topic], PLANT_RATE_HZ, rate)
        ts = t_fine[:: round(PLANT_RATE_HZ / rate)][: v.size]
        streams[topic] = (T0_S + ts, v + rng.normal(0, noise, v.size))
    return write_input_bag(out / "rig_sine_sweep", streams,
                           "SYNTHETIC rig test: log sine sweep 0.1-20 Hz, 15 mm, both wheels (paper eq. 2)")


def make_iso_road(out: Path, model: Model, seed: int = 2, duration: float = 90.0) -> Path:
    rng = np.random.default_rng(seed)
    v = PAPER_SPEED_M_S
    delay = HONDA_WAVE_WHEELBASE_M / v
    z_of_x, _ = iso8608_multisine(rng, "C", v)
    warm = 5.0
    t_fine = np.arange(-warm, duration, 1 / PLANT_RATE_HZ)
    front = z_of_x(v * t_fine)
    rear = z_of_x(v * (t_fine - delay))  # the rear wheel meets the same road a wheelbase later
    meas = _plant_measurements(model, t_fine, front, rear, round(warm * PLANT_RATE_HZ))
    t_fine = t_fine[round(warm * PLANT_RATE_HZ):]
    streams = {}
    ts = np.arange(0, duration, 1 / 200.0)
    streams[T.ROAD_FRONT] = (T0_S + ts, z_of_x(v * ts) + rng.normal(0, ROAD_NOISE, ts.size))
    ts = np.arange(0, duration, 0.1)
    streams[T.SPEED] = (T0_S + ts, np.full(ts.size, v))
    for topic, rate, noise in ((T.IMU_SEAT, 400.0, ACCEL_NOISE), (T.IMU_HEAD, 400.0, ACCEL_NOISE),
                               (T.SEAT_FORCE, 250.0, FORCE_NOISE)):
        x = _decimate(meas[topic], PLANT_RATE_HZ, rate)
        ts = t_fine[:: round(PLANT_RATE_HZ / rate)][: x.size]
        streams[topic] = (T0_S + ts, x + rng.normal(0, noise, x.size))
    return write_input_bag(out / "iso8608_class_c", streams,
                           "SYNTHETIC ride: ISO 8608 class C road at 23.56 km/h; front profile only; the plant's "
                           "rear wheel is delayed by the wheelbase (1.23 m)")


def main(argv: Sequence[str] | None = None) -> int:
    ap = OneLineParser(prog="moto-vib make-samples", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="bags", help="folder for the sample bags (default bags)")
    ap.add_argument("--model", help="plant model YAML (default: the paper's model)")
    ap.add_argument("--force", action="store_true", help="replace sample bags that exist already")
    args = ap.parse_args(argv)
    out = Path(args.out)
    try:
        model = load_model(args.model)
    except ModelConfigError as exc:
        print(error_line("moto-vib", exc), file=sys.stderr)
        return 2
    existing = [out / name for name in SAMPLE_NAMES if (out / name).exists()]
    if existing and not args.force:
        print(f"moto-vib: error: {', '.join(map(str, existing))} exist already; expected a new --out folder, or "
              "--force to replace them", file=sys.stderr)
        return 2
    for path in existing:
        shutil.rmtree(path)
    out.mkdir(parents=True, exist_ok=True)
    makers = (make_rig_sweep, make_iso_road)
    with LazyBar(total=len(makers), desc="make-samples", unit="bag", disable=None) as bar:
        bar.update(0, "rig_sine_sweep")
        for maker in makers:
            p = maker(out, model)
            size = sum(f.stat().st_size for f in p.iterdir())
            bar.update(1, p.name)
            tqdm_write(f"wrote {p} ({size / 2**20:.1f} MiB) - SYNTHETIC")
    return 0


def tqdm_write(line: str) -> None:
    """A line on stdout that does not break a progress bar on the terminal."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stdout)


if __name__ == "__main__":
    sys.exit(main())
