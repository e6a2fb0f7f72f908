"""Benchmark: reading a bag into per-topic arrays against rosbags' raw message iteration (goal: >= 5x).

The ride is the bundled sample's recipe (``moto_vib_ros.synthetic.sample_bags.make_iso_road``: ISO 8608
class C road, seat/head IMUs at 400 Hz, force at 250 Hz, road at 200 Hz; SYNTHETIC), ``--minutes``
long, written once into ``--cache`` and re-encoded there with zstd, lz4 and uncompressed chunks (the
message index on, as rosbag2 and the mcap library write it). Measured in the same run, per encoding,
best of ``--repeats``:

* baseline: rosbags' reader iterating every raw message (``Reader.messages()``, no decoding at all);
* ``fast_reader.read_arrays``: the MCAP chunks decoded straight into stamps and values;
* ``load_bag``: the whole offline load (value checks, time lines, sorting), what every command calls.

    python benchmarks/bench_read.py [--minutes 10] [--repeats 3] [--cache DIR]
"""

from __future__ import annotations

import argparse
import tracemalloc
from pathlib import Path

from timing import best_of

from moto_vib_ros.model import load_model
from moto_vib_ros.recording.bagio import BagRecorder, bag_files, read_raw
from moto_vib_ros.recording.dataset import load_bag
from moto_vib_ros.recording.fast_reader import read_arrays
from moto_vib_ros.synthetic.sample_bags import make_iso_road


def _rides(cache: Path, minutes: float) -> dict[str, Path]:
    source = cache / f"read_{minutes:g}min" / "iso8608_class_c"
    if not source.exists():
        make_iso_road(source.parent, load_model(), seed=7, duration=60.0 * minutes)
    out = {}
    for enc in ("zstd", "lz4", "none"):
        bag = source.parent / f"ride_{enc}"
        if not bag.exists():
            types = {}
            with BagRecorder(bag, split_duration_s=0, flush_period_s=1e9, compression=enc) as rec:
                for topic, msgtype, t_ns, data in read_raw(source):
                    if topic not in types:
                        rec.add_topic(topic, msgtype)
                        types[topic] = msgtype
                    rec.write(topic, t_ns, data)
        out[enc] = bag
    return out


def _raw_iteration(bag: Path) -> int:
    from rosbags.rosbag2 import Reader

    n = 0
    with Reader(bag) as reader:
        for _ in reader.messages():
            n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cache", type=Path, default=Path(__file__).parent / ".cache")
    args = ap.parse_args()
    rides = _rides(args.cache, args.minutes)
    print(f"SYNTHETIC ride, {args.minutes:g} min; best of {args.repeats}; times in s")
    print(f"{'chunks':6s} {'messages':>9s} {'MB':>6s} {'rosbags raw':>11s} {'read_arrays':>11s} {'ratio':>6s} "
          f"{'load_bag':>9s} {'ratio':>6s} {'peak MB':>8s}")
    for enc, bag in rides.items():
        files, _ = bag_files(bag)
        n = _raw_iteration(bag)
        mb = sum(f.stat().st_size for f in files) / 2**20
        base = best_of(lambda b=bag: _raw_iteration(b), args.repeats)
        fast = best_of(lambda f=files: read_arrays(f), args.repeats)
        full = best_of(lambda b=bag: load_bag(b), args.repeats)
        tracemalloc.start()
        arrays = read_arrays(files)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        assert sum(a.count for a in arrays.values()) == n
        print(f"{enc:6s} {n:9d} {mb:6.1f} {base:11.3f} {fast:11.3f} {base / fast:5.1f}x {full:9.3f} "
              f"{base / full:5.1f}x {peak:8.1f}")



if __name__ == "__main__":
    main()
