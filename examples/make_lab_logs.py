"""Write a bag's input streams as a lab's loggers would, in a lab's units (SYNTHETIC when the bag is;
the bundled sample bags are), as CSV (default), TDMS or MDF 4 files.

    python examples/make_lab_logs.py bags/iso8608_class_c out/lab
    python examples/make_lab_logs.py bags/iso8608_class_c out/lab_tdms --format tdms
    python examples/make_lab_logs.py bags/iso8608_class_c out/lab_mdf --format mdf

CSV and TDMS: three loggers, three files (TDMS: the same columns as channels of a group ``logger``):

* ``profiler`` - ``time_ms, road_front_mm, speed_kmh`` at the road profile's rate (comma separated);
* ``imu`` - ``time_ms, seat_az_g, helmet_az_g``: the body IMUs in g, gravity included;
* ``pad`` - ``t_s; pad_force_kN``: the seat force pad in kN (semicolon separated, as some loggers do).

Times are relative to the first road sample; the mappings in ``examples/lab_mapping/`` put them back on
a clock (``start: 2025-06-14T10:00:00Z``) and in SI units: ``moto-vib import`` reads them.

MDF: one file ``ride.mf4`` with the three loggers as three channel groups, each with its own master
channel ``time`` (s from the start) and the file's start time 2025-06-14T10:00:00Z;
``examples/lab_mapping/mdf_ride.yaml`` takes all five channels at their three rates.
"""

from __future__ import annotations

import argparse
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from moto_vib_ros import topics as T
from moto_vib_ros.recording.dataset import load_bag

G = 9.80665  # m/s^2 per g (ISO 80000-3)
START = datetime(2025, 6, 14, 10, 0, 0, tzinfo=timezone.utc)


def lab_columns(bag: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """Per logger, its columns in the lab's units (times relative to the first road sample)."""
    ride = load_bag(bag)
    road = ride.streams[T.ROAD_FRONT]
    t0 = road.t[0]
    seat, head, force = ride.streams[T.IMU_SEAT], ride.streams[T.IMU_HEAD], ride.streams[T.SEAT_FORCE]
    return {
        "profiler": {"time_ms": (road.t - t0) * 1e3, "road_front_mm": road.v * 1e3,
                     "speed_kmh": np.interp(road.t, ride.streams[T.SPEED].t, ride.streams[T.SPEED].v) * 3.6},
        # one logger, one clock: the head IMU on the seat IMU's stamps
        "imu": {"time_ms": (seat.t - t0) * 1e3, "seat_az_g": seat.v / G,
                "helmet_az_g": np.interp(seat.t, head.t, head.v) / G},
        "pad": {"t_s": force.t - t0, "pad_force_kN": force.v / 1e3},
    }


def write_lab_csv(bag: str | Path, out: str | Path) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    formats = {"time_ms": "{:.6f}", "t_s": "{:.9f}", "road_front_mm": "{:.12g}", "speed_kmh": "{:.12g}"}
    files = []
    for logger, cols in lab_columns(bag).items():
        sep = ";" if logger == "pad" else ","
        fmt = [formats.get(name, "{:.15g}") for name in cols]
        rows = [sep.join(cols)] + [sep.join(f.format(x) for f, x in zip(fmt, row, strict=True))
                                   for row in zip(*cols.values(), strict=True)]
        files.append(out / f"{logger}.csv")
        files[-1].write_text("\n".join(rows) + "\n")
    return files


def write_lab_tdms(bag: str | Path, out: str | Path) -> list[Path]:
    from nptdms import ChannelObject, TdmsWriter

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for logger, cols in lab_columns(bag).items():
        files.append(out / f"{logger}.tdms")
        with TdmsWriter(str(files[-1])) as w:
            w.write_segment([ChannelObject("logger", name, values) for name, values in cols.items()])
    return files


def write_lab_mdf(bag: str | Path, out: str | Path) -> list[Path]:
    from asammdf import MDF, Signal

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mdf = MDF(version="4.10")
    mdf.header.start_time = START
    units = {"road_front_mm": "mm", "speed_kmh": "km/h", "seat_az_g": "g", "helmet_az_g": "g", "pad_force_kN": "kN"}
    for logger, cols in lab_columns(bag).items():
        names = list(cols)
        t = cols[names[0]] * (1e-3 if names[0] == "time_ms" else 1.0)  # the master channel in s
        mdf.append([Signal(cols[n], t, name=n, unit=units[n]) for n in names[1:]], comment=logger)
    path = out / "ride.mf4"
    mdf.save(str(path), overwrite=False)
    mdf.close()
    return [path]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag")
    ap.add_argument("out", help="folder for the logger files")
    ap.add_argument("--format", choices=("csv", "tdms", "mdf"), default="csv")
    args = ap.parse_args()
    writer = {"csv": write_lab_csv, "tdms": write_lab_tdms, "mdf": write_lab_mdf}[args.format]
    for f in writer(args.bag, args.out):
        print(f"wrote {f}")


if __name__ == "__main__":
    main()
