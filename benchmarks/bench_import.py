"""Benchmark: ``moto-vib import`` of a one-hour, 1 kHz, 6-column lab CSV against ``pandas.read_csv`` alone.

The file is SYNTHETIC (seeded noise; a lab logger's layout: ``time_s`` and five channels in mm, g, N and
km/h, 3.6 M rows, about 175 MB), written once into ``--cache``. Measured in the same run, each in a
child process of its own (wall time best of ``--repeats``, peak resident memory of that process):

* baseline: ``pandas.read_csv(file)`` (the C parser; a table of floats and nothing else);
* ``read_table``: the import's parse of the wanted columns (pyarrow's CSV reader when installed);
* ``import_files``: the whole import, a rosbag2 MCAP bag of 18 M contract messages (zstd chunks);
* the floor under it: zstd at the import's level and threads of that bag's chunks alone (each chunk read and
  decompressed first, untimed): what writing these messages compressed costs whatever lays them out.

    python benchmarks/bench_import.py [--minutes 60] [--repeats 2] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

MAPPING = """time: {column: time_s, unit: s}
topics:
  /road/front: {column: road_front_mm, unit: mm}
  /imu/seat: {column: seat_az_g, unit: g, gravity_included: true}
  /imu/head: {column: head_az_g, unit: g, gravity_included: true}
  /seat/force: {column: pad_force_N, unit: N}
  /vehicle/speed: {column: speed_kmh, unit: km/h}
"""
COLUMNS = ["time_s", "road_front_mm", "seat_az_g", "head_az_g", "pad_force_N", "speed_kmh"]
RATE_HZ = 1000.0

CHILD = """
import json, resource, shutil, sys, time
what, path, mapping, out = sys.argv[1:5]
extra = {{}}
t0 = time.perf_counter()
if what == "pandas":
    import pandas as pd
    pd.read_csv(path)
elif what == "read_table":
    from moto_vib_ros.recording.lab_formats import read_table
    read_table(path, {columns!r})
elif what == "floor":  # only the compression is timed
    from pathlib import Path
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    from moto_vib_ros.recording.mcap_blocks import _zstd
    from moto_vib_ros.recording.salvage import _decompress
    spent, raw = 0.0, 0
    for f in sorted(Path(out).glob("*.mcap")):
        with open(f, "rb") as fh:
            for rec in StreamReader(fh, emit_chunks=True).records:
                if isinstance(rec, Chunk) and rec.compression == "zstd":
                    data = _decompress(rec.compression, rec.data, rec.uncompressed_size, True)
                    raw += len(data)
                    t1 = time.perf_counter()
                    _zstd().compress(data)
                    spent += time.perf_counter() - t1
    extra["raw_gb"] = raw / 1e9
else:
    from moto_vib_ros.recording.lab_import import import_files, load_mapping
    shutil.rmtree(out, ignore_errors=True)
    import_files([path], [load_mapping(mapping)], out)
wall = spent if what == "floor" else time.perf_counter() - t0
print(json.dumps({{"wall_s": wall, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, **extra}}))
"""


def make_file(path: Path, minutes: float) -> None:
    """The SYNTHETIC lab CSV, written in blocks of 10^5 rows."""
    rng = np.random.default_rng(11)
    n = int(minutes * 60 * RATE_HZ)
    tmp = path.with_suffix(".part")
    with open(tmp, "w") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        for a in range(0, n, 100_000):
            k = min(100_000, n - a)
            block = np.column_stack([np.arange(a, a + k) / RATE_HZ, rng.normal(0, 3, k), rng.normal(1, 0.1, k),
                                     rng.normal(1, 0.1, k), rng.normal(800, 50, k), 40 + rng.normal(0, 1, k)])
            np.savetxt(fh, block, fmt=["%.3f", "%.4f", "%.6f", "%.6f", "%.3f", "%.3f"], delimiter=",")
    tmp.rename(path)


def measure(what: str, path: Path, mapping: Path, out: Path, repeats: int) -> dict[str, float]:
    runs = []
    for _ in range(repeats):
        done = subprocess.run([sys.executable, "-c", CHILD.format(columns=COLUMNS), what, str(path), str(mapping),
                               str(out)], capture_output=True, text=True, check=True)
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return {**runs[0], "wall_s": min(r["wall_s"] for r in runs), "peak_mb": max(r["peak_mb"] for r in runs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "moto_vib_bench")
    args = ap.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    path = args.cache / f"lab_{args.minutes:g}min_1khz.csv"
    if not path.exists():
        make_file(path, args.minutes)
    mapping = args.cache / "lab_mapping.yaml"
    mapping.write_text(MAPPING)
    out = args.cache / "lab_import_bag"
    print(f"{path.name}: {int(args.minutes * 60 * RATE_HZ):,} rows, {os.path.getsize(path) / 1e6:.0f} MB (SYNTHETIC)")
    base = measure("pandas", path, mapping, out, args.repeats)
    print(f"  pandas.read_csv   {base['wall_s']:6.2f} s  peak {base['peak_mb']:6.0f} MB  (baseline)")
    for what in ("read_table", "import"):
        r = measure(what, path, mapping, out, args.repeats)
        print(f"  {what:<17} {r['wall_s']:6.2f} s  peak {r['peak_mb']:6.0f} MB  "
              f"{r['wall_s'] / base['wall_s']:5.2f}x pandas.read_csv")
    size = sum(f.stat().st_size for f in out.iterdir())
    print(f"  bag: {size / 1e6:.0f} MB")
    floor = measure("floor", path, mapping, out, 1)
    print(f"  zstd of its chunks {floor['wall_s']:6.2f} s  = {floor['wall_s'] / base['wall_s']:5.2f}x pandas.read_csv "
          f"({floor['raw_gb']:.2f} GB of records: the floor of writing them compressed; the import "
          f"{r['wall_s'] / floor['wall_s']:.2f}x that floor)")


if __name__ == "__main__":
    main()
