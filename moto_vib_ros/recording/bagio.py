"""rosbag2 bags (metadata.yaml v9 + MCAP, profile ros2, cdr) without a ROS install.

* :class:`BagRecorder` - writes a rosbag2 MCAP directory that survives a SIGKILL: chunks are closed
  and flushed to the OS at least every ``flush_period_s`` (default 0.5 s), files rotate by duration or
  size, and ``metadata.yaml`` is rewritten at every rotation. (rosbags' own writer keeps up to 1 MiB
  in memory and writes the summary and metadata only at close.)
* the lock a bag's writer holds (:func:`lock_bag`), which ``moto-vib recover``
  (:mod:`moto_vib_ros.recording.recover`) honours;
* :func:`read_messages` / :func:`message_counts` - read any rosbag2 bag with ``rosbags``.
"""

# Over 400 lines: the recorder, the reader and their one MCAP layout, which must agree byte for byte.
from __future__ import annotations

import os
import time
from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from moto_vib_ros import topics as T
from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.outputs import LockHeld, hold_lock
from moto_vib_ros.progress import READ_STEP, reading_bar
from moto_vib_ros.recording.mcap_append import add_messages
from moto_vib_ros.recording.mcap_blocks import BlockPart, block_path_works, write_chunk

TYPESTORE = T.typestore()
BAG_VERSION = 9
WRITER_LOCK = ".writer.lock"  # flock held by the bag's writer (a recorder, recover) while it writes


class BagError(MotoVibError):
    """A bag that cannot be read or written, naming the path and what is wrong."""


def lock_bag(bag: Path, what: str) -> int:
    """Take the bag's writer lock (``flock`` on ``BAG/.writer.lock``, freed by the kernel when the holder
    dies, even by SIGKILL); the descriptor to :func:`unlock_bag`. Refused while a live writer holds it."""
    try:
        return hold_lock(bag / WRITER_LOCK, f"pid {os.getpid()}")
    except LockHeld as held:
        raise BagError(f"{bag}: is being written by {held.holder or 'a live process'}; expected a bag no live "
                       f"writer holds (stop the recording first, then {what})") from None


def unlock_bag(bag: Path, fd: int) -> None:
    (bag / WRITER_LOCK).unlink(missing_ok=True)
    os.close(fd)


def deserialize(data: bytes, msgtype: str) -> Any:
    return TYPESTORE.deserialize_cdr(data, msgtype)


@dataclass
class _FileStats:
    path: str
    start_ns: int | None = None
    end_ns: int = 0
    counts: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, topic: str, t_ns: int) -> None:
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = max(self.end_ns, t_ns)
        self.counts[topic] += 1


def _type_hash(msgtype: str) -> str:
    """The RIHS01 hash of a Jazzy type; empty for a type this type store does not know (a lab's own)."""
    try:
        return TYPESTORE.hash_rihs01(msgtype)
    except Exception:  # noqa: BLE001 - rosbags raises KeyError or TypesysError for an unknown type
        return ""


def _metadata(files: list[_FileStats], topics: dict[str, str], custom: dict[str, str] | None = None
              ) -> dict[str, Any]:
    starts = [f.start_ns for f in files if f.start_ns is not None]
    start = min(starts) if starts else 0
    end = max((f.end_ns for f in files), default=0)
    totals: dict[str, int] = defaultdict(int)
    for f in files:
        for topic, n in f.counts.items():
            totals[topic] += n
    return {
        "rosbag2_bagfile_information": {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "relative_file_paths": [f.path for f in files],
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(totals.values()),
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": topic,
                        "type": msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": [],
                        "type_description_hash": _type_hash(msgtype),
                    },
                    "message_count": totals.get(topic, 0),
                }
                for topic, msgtype in topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": f.path,
                    "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                    "duration": {"nanoseconds": max(0, f.end_ns - (f.start_ns or 0))},
                    "message_count": sum(f.counts.values()),
                }
                for f in files
            ],
            "custom_data": {"writer": "moto_vib_ros", **(custom or {})},
            "ros_distro": "jazzy",
        }
    }


def _write_metadata(bag: Path, files: list[_FileStats], topics: dict[str, str],
                    custom: dict[str, str] | None = None) -> None:
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump(_metadata(files, topics, custom), sort_keys=False))
    tmp.replace(bag / "metadata.yaml")  # atomic: a reader never sees half a file


class BagRecorder:
    """Record serialized messages to a rosbag2 MCAP directory, crash-safe to ``flush_period_s``.

    Parameters
    ----------
    path : the bag directory (must not exist yet).
    split_duration_s : start a new file after this much message time (0 = never).
    split_size_bytes : start a new file after this many bytes (0 = never).
    compression : chunk compression, ``"zstd"`` (or True, the default), ``"lz4"`` or ``"none"`` (or False).
    flush_period_s : close the open chunk and flush to the OS at least this often, in wall time and in
        log time (a replay at rate 4 runs log time 4x faster than the wall).
    blocks : messages come in blocks of fixed-layout rows (:meth:`write_block`, a chunk each, laid out by
        numpy: an imported hour in seconds); :meth:`write` and :meth:`write_batch` are then not used.
    """

    def __init__(self, path: str | Path, split_duration_s: float = 60.0, split_size_bytes: int = 256 * 2**20,
                 flush_period_s: float = 0.5, compression: bool | str = True,
                 custom_data: dict[str, str] | None = None, blocks: bool = False) -> None:
        self.path = Path(path)
        kinds = {True: CompressionType.ZSTD, False: CompressionType.NONE, "zstd": CompressionType.ZSTD,
                 "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise BagError(f"{self.path}: compression {compression!r}; expected 'zstd', 'lz4' or 'none'")
        if self.path.exists():
            raise BagError(f"{self.path}: bag directory exists already; expected a new path")
        self.path.mkdir(parents=True)
        self._lock = lock_bag(self.path, "record")
        self.split_ns = int(split_duration_s * 1e9)
        self.split_size = int(split_size_bytes)
        self.flush_period = float(flush_period_s)
        self.compression = kinds[compression]
        self.topics: dict[str, str] = {}
        self.custom = dict(custom_data or {})
        self.files: list[_FileStats] = []
        self._writer: Writer | None = None
        self._stream: Any = None
        self._channels: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._unflushed_from_ns: int | None = None  # log time of the first message since the last flush
        self.newest_t_ns: int | None = None  # newest log time written (flushed within flush_period_s)
        self.messages_written = 0
        self.closed = False
        self._blocks = blocks and block_path_works()  # else message by message, the library's chunks
        self._open_file()

    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._stream = open(self.path / name, "wb")
        self._writer = Writer(self._stream, chunk_size=256 * 1024, compression=self.compression,
                              use_chunking=not self._blocks)
        self._writer.start(profile="ros2", library="moto_vib_ros")
        self._channels = {}
        self.files.append(_FileStats(name))
        for topic, msgtype in self.topics.items():
            self._register(topic, msgtype)
        _write_metadata(self.path, self.files, self.topics, self.custom)

    def _register(self, topic: str, msgtype: str) -> None:
        assert self._writer is not None
        msgdef, _ = TYPESTORE.generate_msgdef(msgtype)
        sid = self._writer.register_schema(name=msgtype, encoding="ros2msg", data=msgdef.encode())
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=sid, metadata={"offered_qos_profiles": ""})

    def add_topic(self, topic: str, msgtype: str) -> None:
        if topic in self.topics:
            if self.topics[topic] != msgtype:
                raise BagError(f"{self.path}: topic {topic} is {self.topics[topic]}, not {msgtype}")
            return
        if msgtype not in TYPESTORE.types:
            raise BagError(f"{self.path}: unknown message type {msgtype!r}")
        self.topics[topic] = msgtype
        self._register(topic, msgtype)
        _write_metadata(self.path, self.files, self.topics, self.custom)

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Write one serialized message received (or stamped) at ``t_ns``."""
        if self.closed or self._writer is None:
            raise BagError(f"{self.path}: recorder is closed")
        cur = self._file_for(t_ns)
        assert self._writer is not None
        self._writer.add_message(channel_id=self._channels[topic], log_time=t_ns, data=data, publish_time=t_ns)
        cur.add(topic, t_ns)
        self.messages_written += 1
        self.newest_t_ns = t_ns if self.newest_t_ns is None else max(self.newest_t_ns, t_ns)
        if self._unflushed_from_ns is None:
            self._unflushed_from_ns = t_ns
        self._flush_if_due(t_ns)

    def _file_for(self, t_ns: int) -> _FileStats:
        """The open file's stats, after starting a new file when a message logged at ``t_ns`` would pass
        the split duration or the open file has reached the split size."""
        cur = self.files[-1]
        if cur.start_ns is not None and (
            (self.split_ns and t_ns - cur.start_ns >= self.split_ns)
            or (self.split_size and self._stream.tell() >= self.split_size)
        ):
            self._close_file()
            self._open_file()
            cur = self.files[-1]
        return cur

    def _flush_if_due(self, t_ns: int) -> None:
        """Flush when ``flush_period_s`` has passed in wall time, or in log time up to ``t_ns``."""
        assert self._unflushed_from_ns is not None
        if (time.monotonic() - self._last_flush >= self.flush_period
                or t_ns - self._unflushed_from_ns >= self.flush_period * 1e9):
            self.flush()

    def write_batch(self, batch: Sequence[tuple[str, int, bytes]]) -> None:
        """:meth:`write` for many ``(topic, t_ns, data)`` in order, ~4x faster: files split at the same
        message by duration, by size at the first message of a batch that finds the file full (a file
        may pass ``split_size_bytes`` by one batch); the flush period is checked after the batch."""
        if self.closed or self._writer is None:
            raise BagError(f"{self.path}: recorder is closed")
        i, n = 0, len(batch)
        while i < n:
            cur = self._file_for(batch[i][1])
            start, end, j = cur.start_ns, cur.end_ns, i
            while j < n:  # the run of messages that stays in this file
                t = batch[j][1]
                if j > i and self.split_ns and start is not None and t - start >= self.split_ns:
                    break
                start = t if start is None or t < start else start
                end = t if t > end else end
                j += 1
            run = batch[i:j]
            topics = [m[0] for m in run]
            times = [m[1] for m in run]
            channels = self._channels
            assert self._writer is not None
            add_messages(self._writer, [channels[topic] for topic in topics], times, [m[2] for m in run])
            cur.start_ns, cur.end_ns = start, end
            for topic, k in Counter(topics).items():
                cur.counts[topic] += k
            self.messages_written += j - i
            newest = max(times)
            self.newest_t_ns = newest if self.newest_t_ns is None else max(self.newest_t_ns, newest)
            if self._unflushed_from_ns is None:
                self._unflushed_from_ns = times[0]
            i = j
        if self.newest_t_ns is not None and self._unflushed_from_ns is not None:
            self._flush_if_due(self.newest_t_ns)

    def mark(self, key: str, value: str) -> None:
        """Set ``custom_data[key]`` in ``metadata.yaml`` now (it stays through a crash)."""
        self.custom[key] = value
        _write_metadata(self.path, self.files, self.topics, self.custom)

    def write_block(self, parts: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> None:
        """Write ``(topic, stamps_ns, payloads)`` parts as one chunk: each part's log times ascending (int64
        ns), its messages one row each of an (n, size) uint8 array; equal times go in ``parts`` order."""
        if self.closed or self._writer is None:
            raise BagError(f"{self.path}: recorder is closed")
        parts = [p for p in parts if len(p[1])]
        if not parts:
            return
        first, last = min(int(p[1][0]) for p in parts), max(int(p[1][-1]) for p in parts)
        cur = self._file_for(first)
        if self._blocks:
            write_chunk(self._writer, [BlockPart(self._channels[topic], np.asarray(ns, np.int64), rows)
                                       for topic, ns, rows in parts], self.compression)
        else:
            msgs = sorted(((int(t), k, rows[i].tobytes()) for k, (_, ns, rows) in enumerate(parts)
                           for i, t in enumerate(ns)), key=lambda m: (m[0], m[1]))
            add_messages(self._writer, [self._channels[parts[k][0]] for _, k, _ in msgs], [m[0] for m in msgs],
                         [m[2] for m in msgs])
        cur.start_ns = first if cur.start_ns is None else min(cur.start_ns, first)
        cur.end_ns = max(cur.end_ns, last)
        for topic, ns, _ in parts:
            cur.counts[topic] += len(ns)
            self.messages_written += len(ns)
        self.newest_t_ns = last if self.newest_t_ns is None else max(self.newest_t_ns, last)

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (survives a SIGKILL of this process)."""
        if self._writer is not None:
            self._writer.flush()
        self._last_flush = time.monotonic()
        self._unflushed_from_ns = None

    def _close_file(self) -> None:
        if self._writer is not None:
            self._writer.finish()
            self._stream.close()
            self._writer = None

    def close(self) -> None:
        if self.closed:
            return
        self._close_file()
        _write_metadata(self.path, self.files, self.topics, self.custom)
        self.closed = True
        unlock_bag(self.path, self._lock)

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()



def _check_wanted(path: str | Path, wanted: set[str] | None, present: set[str]) -> None:
    """Refuse a topic asked for that the bag lacks: rosbags reads every connection when given none, so an
    unknown topic must not quietly mean all of them."""
    from moto_vib_ros.model.keys import did_you_mean

    absent = sorted((wanted or set()) - present)
    if absent:
        there = ", ".join(sorted(present)) or "none"
        raise BagError(f"{path}: no topic {absent[0]}{did_you_mean(absent[0], present)}; the bag's topics are {there}")


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, msgtype, log_time_ns, message) for every message of a rosbag2 bag, in time order."""
    from rosbags.highlevel import AnyReader

    bag = Path(path)
    if not (bag / "metadata.yaml").exists():
        raise BagError(f"{bag}: not a rosbag2 directory (no metadata.yaml); for a killed recording run "
                       f"'moto-vib recover {bag}'")
    wanted = set(topics) if topics is not None else None
    try:
        with AnyReader([bag], default_typestore=TYPESTORE) as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            _check_wanted(path, wanted, {c.topic for c in reader.connections})
            for conn, t_ns, raw in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, t_ns, reader.deserialize(raw, conn.msgtype)
    except Exception as exc:  # rosbags raises several types for damaged bags
        if isinstance(exc, BagError):
            raise
        raise BagError(f"{bag}: cannot read bag ({exc}); for a killed recording run 'moto-vib recover {bag}'"
                       ) from None


def check_bag_path(path: str | Path) -> Path:
    """``path`` if it can be a bag (a rosbag2 folder with metadata.yaml, or an .mcap file), else a BagError
    saying what is there and what to do."""
    bag = Path(path)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag; expected a rosbag2 folder (metadata.yaml + .mcap) or an .mcap file")
    if bag.is_dir() and not (bag / "metadata.yaml").exists():
        if any(bag.glob("*.mcap")):
            raise BagError(f"{bag}: no metadata.yaml beside its .mcap files (a recording that was killed?); "
                           f"run 'moto-vib recover {bag}'")
        raise BagError(f"{bag}: an empty folder or not a bag (no metadata.yaml, no .mcap); expected a rosbag2 folder")
    if not bag.is_dir() and not bag.is_file():  # a FIFO would block the reader, /dev/zero never ends
        raise BagError(f"{bag}: not a regular file (a pipe or device?); expected a rosbag2 folder or an .mcap file")
    if bag.is_dir():
        _check_listed_files(bag)
    return bag


def _check_listed_files(bag: Path) -> None:
    """Refuse a metadata.yaml whose file list leaves the bag's folder or names a file twice (read twice,
    every stamp would be doubled); a metadata.yaml that does not parse is left to the readers' 'damaged'."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        names = list(info["relative_file_paths"])
    except Exception:  # noqa: BLE001 - any unreadable metadata is reported by the reader that needs it
        return
    for name in names:
        if not isinstance(name, str) or Path(name).is_absolute() or ".." in Path(name).parts or "\\" in name:
            raise BagError(f"{bag}: metadata.yaml lists {str(name)[:80]!r}, outside the bag's folder; expected "
                           "file names inside it (run 'moto-vib recover' to rebuild the list)")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise BagError(f"{bag}: metadata.yaml lists {twice[0]!r} {names.count(twice[0])} times; expected each file "
                       "once (run 'moto-vib recover' to rebuild the list)")
    for name in names:
        f = bag / name
        if f.exists() and not f.is_file():
            raise BagError(f"{bag}: {name} is not a regular file (a pipe or device?); expected an .mcap file")


def bag_files(path: str | Path) -> tuple[list[Path], int]:
    """The MCAP files of a bag, in order (``metadata.yaml``'s list, or the file itself), and its message
    total as the metadata gives it (0 when unknown). Raises BagError or OSError when they are not there."""
    bag = check_bag_path(path)
    if bag.is_file():
        return [bag], 0
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    files = [bag / name for name in info["relative_file_paths"]]
    if not files or not all(f.is_file() and f.suffix == ".mcap" for f in files):
        raise BagError(f"{bag}: metadata.yaml names files that are not MCAP files on disk")
    return files, int(info.get("message_count") or 0)


def read_raw(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, msgtype, log_time_ns, cdr bytes) of every message, in time order (for replay).

    A missing, empty or damaged bag (zero-byte, truncated or corrupted MCAP, unreadable metadata) raises
    one :class:`BagError` naming it and the remedy, wherever in the file the damage is met."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    wanted = set(topics) if topics is not None else None
    path = check_bag_path(path)
    # A rosbag2 directory is read by its own reader (a quarter faster per message than AnyReader)
    opener = (lambda: Reader(path)) if (path / "metadata.yaml").exists() else (
        lambda: AnyReader([path], default_typestore=TYPESTORE))
    try:
        with opener() as reader:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            _check_wanted(path, wanted, {c.topic for c in reader.connections})
            with reading_bar(sum(c.msgcount for c in conns), f"reading {path.name}") as bar:
                for i, (conn, t_ns, raw) in enumerate(reader.messages(connections=conns), 1):
                    if i % READ_STEP == 0:
                        bar.update(READ_STEP)
                    yield conn.topic, conn.msgtype, t_ns, bytes(raw)
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags and mcap raise several types for damaged bags
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise BagError(f"{path}: damaged bag ({reason}); run 'moto-vib recover {path}' to salvage what it holds"
                       ) from None


def message_counts(path: str | Path) -> dict[str, int]:
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        counts: dict[str, int] = defaultdict(int)
        for c in reader.connections:
            counts[c.topic] += c.msgcount
    return dict(counts)


def read_custom_data(path: str | Path) -> dict[str, str]:
    """The bag's ``metadata.yaml`` ``custom_data`` (e.g. ``synthetic: 'true'``); empty if none."""
    meta = Path(path) / "metadata.yaml"
    try:
        info = yaml.safe_load(meta.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}
    data = (info.get("rosbag2_bagfile_information") or {}).get("custom_data") or {}
    return {str(k): str(v) for k, v in data.items()}
