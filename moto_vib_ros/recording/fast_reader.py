"""MCAP chunks decoded straight into per-topic arrays (the MCAP specification's records, read by hand).

The library readers hand out one message at a time (a few microseconds of Python each). Here a chunk
is decompressed once, its MessageIndex records give every message's offset per channel, and all the
messages of one channel and length are cut out of the chunk as one ``(n, length)`` byte array that
:func:`~moto_vib_ros.recording.cdr.decode_at` reads in a few numpy operations. Memory is the output
arrays and two batches of chunks (the file is memory-mapped, never read whole). Messages of other types (spectra,
diagnostics) come back as their bytes, for the caller to decode.

Anything this path does not expect - no summary section (a file cut short), no message index, an
unknown compression, a CRC that does not match - raises :class:`FastReadUnsupportedError`; the caller then
reads the bag with rosbags, whose errors (and ``moto-vib recover``) are the same as before. A chunk
whose CRC fails is never read silently: that fallback, too, ends in the damaged-bag message.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from moto_vib_ros.recording.cdr import SCALAR_INDEX, CdrError, decode_at, decode_scalar, field_at
from moto_vib_ros.recording.salvage import _U64, MAGIC, OP_CHUNK, Salvage, _Cursor, _decompress, _records

OP_FOOTER, OP_MESSAGE_INDEX, OP_DATA_END = 0x02, 0x07, 0x0F
_REC = struct.Struct("<BQ")
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary_start, summary_offset_start, summary_crc
MESSAGE_HEADER = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
BATCH_BYTES = 32 * 2**20  # decompressed chunks decoded together (numpy's per-call cost spread over many)


class FastReadUnsupportedError(Exception):
    """The file is not one this reader takes as it is; read it with the library reader instead."""


@dataclass
class TopicArrays:
    """One topic's messages in file order: stamps [s] and values of the scalar ones (``ok`` where decoded),
    log times [ns], or the raw bytes of every message of a non-scalar type."""

    msgtype: str
    stamps: list[np.ndarray] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)
    ok: list[np.ndarray] = field(default_factory=list)
    log_ns: list[np.ndarray] = field(default_factory=list)
    raw: list[tuple[int, bytes]] = field(default_factory=list)  # (log time ns, bytes) of non-scalar messages
    count: int = 0

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(stamps, values, ok, log_ns) in log-time order (chunks may overlap in time)."""
        if not self.stamps:
            z = np.zeros(0)
            return z, z, np.zeros(0, bool), np.zeros(0, np.int64)
        log = np.concatenate(self.log_ns)
        order = np.argsort(log, kind="stable")
        return (np.concatenate(self.stamps)[order], np.concatenate(self.values)[order],
                np.concatenate(self.ok)[order], log[order])


Scalar = Callable[[str, str], bool]


def _default_scalar(topic: str, msgtype: str) -> bool:
    return msgtype in SCALAR_INDEX


def read_arrays(files: Iterable[str | Path], topics: Iterable[str] | None = None,
                scalar: Scalar = _default_scalar, progress: Callable[[int], None] | None = None
                ) -> dict[str, TopicArrays]:
    """Every message of the MCAP ``files`` (one bag's, in order) on ``topics`` (all when None); those for
    which ``scalar(topic, msgtype)`` holds decoded to arrays, the others as bytes. ``progress(n)`` is
    told the messages of each decoded batch."""
    wanted = set(topics) if topics is not None else None
    out: dict[str, TopicArrays] = {}
    for f in files:
        with open(f, "rb") as fh:
            if os.fstat(fh.fileno()).st_size == 0:
                raise FastReadUnsupportedError(f"{f}: empty")
            # never closed by hand: the map goes when its last view does (an exception's frames hold views)
            buf = memoryview(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ))
        try:
            _read_file(buf, wanted, scalar, out, progress)
        except FastReadUnsupportedError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged stream (zstd, lz4, layout): the library path decides
            raise FastReadUnsupportedError(f"{f}: {type(exc).__name__}: {exc}") from None
    return out


def _read_file(buf: memoryview, wanted: set[str] | None, scalar: Scalar, out: dict[str, TopicArrays],
               progress: Callable[[int], None] | None = None) -> None:
    """One memory-mapped file, record by record from its start (memory: two batches of chunks), its
    definitions from the summary section at its end."""
    size = len(buf)
    if size < 8 + _FOOTER.size + 8 or bytes(buf[:8]) != MAGIC or bytes(buf[-8:]) != MAGIC:
        raise FastReadUnsupportedError("no MCAP magic at both ends (a file cut short)")
    op, _, summary_start, _, _ = _FOOTER.unpack_from(buf, size - 8 - _FOOTER.size)
    if op != OP_FOOTER or not 8 <= summary_start < size:
        raise FastReadUnsupportedError("no summary section")
    channels: dict[int, tuple[str, str]] = {}  # id -> (topic, message type)
    _definitions(buf[summary_start:size - 8 - _FOOTER.size], channels)
    for topic, msgtype in channels.values():
        if wanted is None or topic in wanted:
            out.setdefault(topic, TopicArrays(msgtype))
    pos, batch, waiting = 8, _Batch(), None
    # Chunks decompress (and have their CRC checked) on two threads, without the GIL, while the batch
    # before them is decoded here.
    with ThreadPoolExecutor(max_workers=2) as pool:
        while pos + 9 <= summary_start:
            op, length = _REC.unpack_from(buf, pos)
            start, end = pos + 9, pos + 9 + length
            if end > summary_start:
                raise FastReadUnsupportedError("a record runs past the data section")
            if op == OP_CHUNK:
                if batch.size >= BATCH_BYTES:
                    if waiting is not None:
                        waiting.decode(channels, wanted, scalar, out, progress)
                    waiting, batch = batch, _Batch()
                batch.add(pool.submit(_chunk_records, buf[start:end]), _U64.unpack_from(buf, start + 16)[0])
            elif op == OP_MESSAGE_INDEX and batch.raws:
                ch, n = struct.unpack_from("<HI", buf, start)
                batch.index(ch, np.frombuffer(buf, "<u8", count=n // 8, offset=start + 6).reshape(-1, 2))
            elif op == OP_DATA_END:
                break
            elif op == 0x05:
                raise FastReadUnsupportedError("a message outside a chunk")
            pos = end
        for b in (waiting, batch):
            if b is not None:
                b.decode(channels, wanted, scalar, out, progress)


def _definitions(buf: memoryview, channels: dict[int, tuple[str, str]]) -> None:
    """Channel id -> (topic, message type) from the summary section's Schema and Channel records."""
    found = Salvage()
    _records(buf, found)
    names = {sch.id: sch.name for sch in found.schemas}
    channels.update({ch.id: (ch.topic, names.get(ch.schema_id, "")) for ch in found.channels})
    if not channels:
        raise FastReadUnsupportedError("no channels in the summary")


def _chunk_records(body: memoryview) -> np.ndarray:
    """A chunk's records, decompressed (uncompressed ones: a view of the map) and checked against its CRC."""
    c = _Cursor(body)
    c.u64()
    c.u64()
    size, crc = c.u64(), c.u32()
    compression = c.string()
    length = c.u64()
    if compression not in ("", "zstd", "lz4"):
        raise FastReadUnsupportedError(f"chunk compression {compression!r}")
    data = c.buf[c.pos:c.pos + length]
    raw = data if compression == "" else _decompress(compression, data, size, complete=True)
    if len(raw) != size:
        raise FastReadUnsupportedError("a chunk's records are not the size its header gives")
    if crc and zlib.crc32(raw) != crc:
        raise FastReadUnsupportedError("a chunk failed its CRC")
    return np.frombuffer(raw, np.uint8)


class _Batch:
    """Decompressed chunks waiting to be decoded together, with their message offsets per channel."""

    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        self.raws: list[Future[np.ndarray]] = []
        self.offsets: dict[int, list[np.ndarray]] = {}
        self.size = 0
        self._base = 0  # where the newest chunk starts in the batch
        self._indexed = True

    def add(self, raw: Future[np.ndarray], size: int) -> None:
        """A chunk's records (decompressing) of ``size`` bytes; its message index comes next."""
        if not self._indexed:
            raise FastReadUnsupportedError("a chunk without message index")
        self.raws.append(raw)
        self._base = self.size
        self.size += size
        self._indexed = size == 0

    def index(self, channel: int, pairs: np.ndarray) -> None:
        shifted = pairs.astype(np.int64)
        shifted[:, 1] += self._base
        self.offsets.setdefault(channel, []).append(shifted)
        self._indexed = True

    def decode(self, channels: dict[int, tuple[str, str]], wanted: set[str] | None, scalar: Scalar,
               out: dict[str, TopicArrays], progress: Callable[[int], None] | None = None) -> None:
        if not self.raws:
            return
        if not self._indexed:
            raise FastReadUnsupportedError("a chunk without message index")
        raws = [f.result() for f in self.raws]
        raw = raws[0] if len(raws) == 1 else np.concatenate(raws)
        index = {ch: np.concatenate(p) for ch, p in self.offsets.items()}
        _messages(raw, index, channels, wanted, scalar, out)
        if progress is not None:
            progress(sum(p.shape[0] for p in index.values()))
        self._reset()


def _messages(raw: np.ndarray, index: dict[int, np.ndarray], channels: dict[int, tuple[str, str]],
              wanted: set[str] | None, scalar: Scalar, out: dict[str, TopicArrays]) -> None:
    for ch, pairs in index.items():
        topic, msgtype = channels[ch]
        if (wanted is not None and topic not in wanted) or not pairs.size:
            continue
        entry = out[topic]
        offsets = pairs[:, 1].astype(np.int64)
        # a record: opcode, u64 length, then channel u16, sequence u32, log time u64, publish time u64, data
        data_len = field_at(raw, "<u8", offsets + 1).astype(np.int64) - MESSAGE_HEADER
        starts = offsets + 9 + MESSAGE_HEADER
        log_ns = field_at(raw, "<u8", offsets + 15).astype(np.int64)
        entry.count += offsets.size
        if not (msgtype in SCALAR_INDEX and scalar(topic, msgtype)):
            entry.raw += [(int(t), raw[s:s + n].tobytes()) for t, s, n in zip(log_ns, starts, data_len, strict=True)]
            continue
        for n in np.unique(data_len):
            sel = data_len == n
            t, v, ok = decode_at(msgtype, raw, starts[sel], int(n))
            for i in np.flatnonzero(~ok):  # not the plain layout (e.g. big-endian): the one-by-one decoder
                try:
                    s0 = int(starts[sel][i])
                    t[i], v[i] = decode_scalar(msgtype, raw[s0:s0 + int(n)].tobytes())
                    ok[i] = True
                except CdrError:
                    pass
            entry.stamps.append(t)
            entry.values.append(v)
            entry.ok.append(ok)
            entry.log_ns.append(log_ns[sel])
