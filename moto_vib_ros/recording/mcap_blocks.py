"""Fixed-layout messages into an MCAP file a chunk at a time, each chunk laid out by numpy.

An hour of a lab file at 1 kHz is 18 M contract messages; one Python call per message
(``Writer.add_message``, or :func:`.mcap_append.add_messages`) takes minutes. The contract's messages
have a fixed CDR layout per topic (:mod:`.cdr`), so a chunk's Message records are one byte array built
with array operations, compressed once and written with its message indexes exactly as the MCAP
specification lays them out. The :class:`mcap.writer.Writer` is unchunked (its schemas and channels
stand in the data section) and is handed the chunk indexes and statistics for its summary.
:func:`block_path_works` checks once, with the installed ``mcap``, that its reader reads such a file
back message for message as the library's own chunked writer wrote it; otherwise the caller writes
message by message.
"""

from __future__ import annotations

import functools
import io
import os
import struct
import zlib
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, Writer

_OPCODE_MESSAGE, _OPCODE_CHUNK, _OPCODE_MESSAGE_INDEX = 0x05, 0x06, 0x07
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel id, sequence, log time, publish time
_ZSTD_LEVEL = 1  # every level decodes alike; 1 is the fastest and near 3's size on these repetitive records


_pools: dict[int, ThreadPoolExecutor] = {}


def _crc_pool() -> ThreadPoolExecutor:
    """One per process: a forked child inherits a pool without its thread."""
    pool = _pools.get(os.getpid())
    if pool is None:
        pool = _pools[os.getpid()] = ThreadPoolExecutor(1, thread_name_prefix="moto_vib_crc")
    return pool


def _zstd() -> Any:
    """A compressor per chunk: one is not to be shared by threads, nor kept across a fork (its workers)."""
    import zstandard

    return zstandard.ZstdCompressor(level=_ZSTD_LEVEL, threads=-1)  # one worker per core


@dataclass(frozen=True)
class BlockPart:
    """One channel's messages of a chunk: ``times_ns`` (n,) log = publish time, ascending; ``payloads``
    (n, size) uint8, one serialized message per row."""

    channel_id: int
    times_ns: np.ndarray
    payloads: np.ndarray


def _records(parts: Sequence[BlockPart]) -> tuple[np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
    """The chunk's Message records in log-time order (ties in ``parts`` order), and per channel the
    (channel id, log times, record offsets) of its message index."""
    n0 = parts[0].times_ns.size
    if all(p.times_ns.size == n0 and np.array_equal(p.times_ns, parts[0].times_ns) for p in parts[1:]):
        return _records_of_rows(parts)
    times = np.concatenate([p.times_ns for p in parts])
    which = np.concatenate([np.full(p.times_ns.size, k, np.int64) for k, p in enumerate(parts)])
    order = np.argsort(times, kind="stable")  # runs already sorted: timsort merges them
    sizes = np.array([_MESSAGE_HEAD + p.payloads.shape[1] for p in parts], np.int64)
    rec_size = sizes[which[order]]
    starts = np.empty(order.size, np.int64)
    starts[0] = 0
    np.cumsum(rec_size[:-1], out=starts[1:])
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    buf = np.empty(int(starts[-1] + rec_size[-1]), np.uint8)
    index, first = [], 0
    for k, p in enumerate(parts):
        n, size = p.times_ns.size, int(sizes[k])
        at = starts[rank[first:first + n]]
        first += n
        rows = np.zeros(n, np.dtype([("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                                     ("pub", "<u8"), ("data", "u1", (size - _MESSAGE_HEAD,))]))
        rows["op"], rows["len"], rows["ch"] = _OPCODE_MESSAGE, size - 9, p.channel_id
        rows["log"] = rows["pub"] = p.times_ns
        rows["data"] = p.payloads
        buf[(at[:, None] + np.arange(size)).ravel()] = rows.view(np.uint8)
        index.append((p.channel_id, p.times_ns, at))
    return buf, index


def _message_dtype(k: int, payload: int) -> list[tuple[str, str] | tuple[str, str, tuple[int]]]:
    return [(f"op{k}", "u1"), (f"len{k}", "<u8"), (f"ch{k}", "<u2"), (f"seq{k}", "<u4"), (f"log{k}", "<u8"),
            (f"pub{k}", "<u8"), (f"data{k}", "u1", (payload,))]


def _records_of_rows(parts: Sequence[BlockPart]) -> tuple[np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
    """:func:`_records` when every part has the same times (one logger's rows): the order is row by row,
    each row the parts' records in turn, so the records are fields of one packed row type."""
    dtype = np.dtype([f for k, p in enumerate(parts) for f in _message_dtype(k, p.payloads.shape[1])])
    t = parts[0].times_ns
    rows = np.empty(t.size, dtype)
    index, at = [], 0
    for k, p in enumerate(parts):
        size = _MESSAGE_HEAD + p.payloads.shape[1]
        rows[f"op{k}"], rows[f"len{k}"], rows[f"ch{k}"], rows[f"seq{k}"] = _OPCODE_MESSAGE, size - 9, p.channel_id, 0
        rows[f"log{k}"] = rows[f"pub{k}"] = t
        rows[f"data{k}"] = p.payloads
        index.append((p.channel_id, t, at + np.arange(t.size, dtype=np.int64) * dtype.itemsize))
        at += size
    return rows.view(np.uint8), index


def _message_index(channel_id: int, times: np.ndarray, offsets: np.ndarray) -> bytes:
    entries = np.empty(times.size, np.dtype([("t", "<u8"), ("off", "<u8")]))
    entries["t"], entries["off"] = times, offsets
    return struct.pack("<BQHI", _OPCODE_MESSAGE_INDEX, 2 + 4 + 16 * times.size, channel_id,
                       16 * times.size) + entries.tobytes()


def write_chunk(writer: Writer, parts: Sequence[BlockPart], compression: CompressionType) -> None:
    """Write ``parts`` as one chunk (and its message indexes) to an unchunked ``writer`` that has started."""
    parts = [p for p in parts if p.times_ns.size]
    if not parts:
        return
    records, index = _records(parts)
    raw = records.data
    crc = _crc_pool().submit(zlib.crc32, raw)  # beside the compression: both release the GIL
    if compression == CompressionType.ZSTD:
        name, data = "zstd", _zstd().compress(raw)
    elif compression == CompressionType.LZ4:
        import lz4.frame

        name, data = "lz4", lz4.frame.compress(raw)
    else:
        name, data = "", bytes(raw)
    t0 = int(min(int(p.times_ns[0]) for p in parts))
    t1 = int(max(int(p.times_ns[-1]) for p in parts))
    writer._Writer__flush()  # type: ignore[attr-defined]  # the records the writer holds go first
    stream = writer._Writer__stream  # type: ignore[attr-defined]
    chunk_start = stream.tell()
    body = struct.pack("<QQQI", t0, t1, raw.nbytes, crc.result()) + struct.pack("<I", len(name)) + name.encode()
    head = struct.pack("<BQ", _OPCODE_CHUNK, len(body) + 8 + len(data)) + body + struct.pack("<Q", len(data))
    stream.write(head)
    stream.write(data)
    index_start = stream.tell()
    offsets, written = {}, 0
    for channel_id, times, at in index:
        offsets[channel_id] = index_start + written
        blob = _message_index(channel_id, times, at)
        stream.write(blob)
        written += len(blob)
    writer._Writer__chunk_indices.append(ChunkIndex(  # type: ignore[attr-defined]
        message_start_time=t0, message_end_time=t1, chunk_start_offset=chunk_start,
        chunk_length=len(head) + len(data), message_index_offsets=offsets, message_index_length=written,
        compression=name, compressed_size=len(data), uncompressed_size=raw.nbytes))
    stats = writer._Writer__statistics  # type: ignore[attr-defined]
    stats.message_start_time = t0 if stats.message_count == 0 else min(stats.message_start_time, t0)
    stats.message_end_time = max(stats.message_end_time, t1)
    for p in parts:
        stats.channel_message_counts[p.channel_id] += p.times_ns.size
        stats.message_count += p.times_ns.size
    stats.chunk_count += 1


@functools.cache
def block_path_works() -> bool:
    """Whether a file of :func:`write_chunk` chunks reads back, with the installed ``mcap``'s reader, as the
    same messages (channel, times, data, order) and statistics as the library's own chunked writer gives."""
    try:
        return _read(_file(blocks=True)) == _read(_file(blocks=False))
    except Exception:  # noqa: BLE001 - another mcap layout: the caller writes message by message
        return False


def _file(blocks: bool) -> bytes:
    """Two channels of different sizes: equal and interleaved times over two chunks, then a chunk of rows."""
    stream = io.BytesIO()
    w = Writer(stream, use_chunking=not blocks, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="check")
    sid = w.register_schema(name="s", encoding="ros2msg", data=b"float64 x")
    chans = [w.register_channel(topic=f"/t{i}", message_encoding="cdr", schema_id=sid) for i in range(2)]
    rng = np.random.default_rng(3)
    parts = [BlockPart(chans[k], np.sort(rng.integers(0, 50, 30 + k)) * 1000,
                       rng.integers(0, 255, (30 + k, 8 + 16 * k), dtype=np.uint8)) for k in range(2)]
    rows = np.arange(60_000, 80_000, 1000)  # a chunk of one logger's rows: every channel at every time
    chunks = [[BlockPart(p.channel_id, p.times_ns[h::2], p.payloads[h::2]) for p in parts] for h in (0, 1)]
    chunks.append([BlockPart(p.channel_id, rows, p.payloads[:rows.size]) for p in parts])
    if blocks:
        for chunk in chunks:
            write_chunk(w, chunk, CompressionType.ZSTD)
    else:
        for chunk in chunks:
            msgs = sorted(((int(t), k, bytes(d)) for k, p in enumerate(chunk)
                           for t, d in zip(p.times_ns, p.payloads, strict=True)), key=lambda m: (m[0], m[1]))
            for t, k, d in msgs:
                w.add_message(channel_id=chans[k], log_time=t, data=d, publish_time=t)
            w.flush()
    w.finish()
    return stream.getvalue()


def _read(data: bytes) -> tuple[list[tuple[str, int, bytes]], tuple[int, int, int, dict[int, int]]]:
    from mcap.reader import make_reader

    reader = make_reader(io.BytesIO(data))
    msgs = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in reader.iter_messages(log_time_order=True)]
    s = reader.get_summary().statistics
    return msgs, (s.message_count, s.message_start_time, s.message_end_time, dict(s.channel_message_counts))
