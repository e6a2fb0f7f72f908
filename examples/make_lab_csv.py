"""Write a bag's input streams as a lab's loggers would: three CSV files in a lab's units (SYNTHETIC when
the bag is; the bundled sample bags are).

    python examples/make_lab_csv.py bags/iso8608_class_c out/lab

* ``profiler.csv`` - ``time_ms, road_front_mm, speed_kmh`` at the road profile's rate (comma separated);
* ``imu.csv`` - ``time_ms, seat_az_g, helmet_az_g``: the body IMUs in g, gravity included;
* ``pad.csv`` - ``t_s; pad_force_kN``: the seat force pad in kN (semicolon separated, as some loggers do).

Times are relative to the first road sample; the mappings in ``examples/lab_mapping/`` put them back on
a clock (``start: 2025-06-14T10:00:00Z``) and in SI units: ``moto-vib import`` reads them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.recording.dataset import load_bag

G = 9.80665  # m/s^2 per g (ISO 80000-3)


def write_lab_csv(bag: str | Path, out: str | Path) -> list[Path]:
    ride = load_bag(bag)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    road = ride.streams[T.ROAD_FRONT]
    speed = np.interp(road.t, ride.streams[T.SPEED].t, ride.streams[T.SPEED].v)
    t0 = road.t[0]
    files = [out / "profiler.csv", out / "imu.csv", out / "pad.csv"]
    rows = ["time_ms,road_front_mm,speed_kmh"] + [f"{(t - t0) * 1e3:.6f},{z * 1e3:.12g},{v * 3.6:.12g}"
                                                  for t, z, v in zip(road.t, road.v, speed, strict=True)]
    files[0].write_text("\n".join(rows) + "\n")
    seat, head = ride.streams[T.IMU_SEAT], ride.streams[T.IMU_HEAD]
    head_v = np.interp(seat.t, head.t, head.v)  # one logger, one clock: the head IMU on the seat IMU's stamps
    rows = ["time_ms,seat_az_g,helmet_az_g"] + [f"{(t - t0) * 1e3:.6f},{a / G:.15g},{b / G:.15g}"
                                                for t, a, b in zip(seat.t, seat.v, head_v, strict=True)]
    files[1].write_text("\n".join(rows) + "\n")
    force = ride.streams[T.SEAT_FORCE]
    rows = ["t_s;pad_force_kN"] + [f"{t - t0:.9f};{f / 1e3:.15g}" for t, f in zip(force.t, force.v, strict=True)]
    files[2].write_text("\n".join(rows) + "\n")
    return files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag")
    ap.add_argument("out", help="folder for profiler.csv, imu.csv, pad.csv")
    args = ap.parse_args()
    for f in write_lab_csv(args.bag, args.out):
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
