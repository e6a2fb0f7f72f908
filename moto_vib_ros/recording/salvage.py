"""Record-level salvage of a damaged MCAP file (the MCAP specification's record layout, read by hand).

A writer killed mid-chunk leaves a chunk whose compressed records stop part-way; a bit flip leaves a
chunk whose CRC no longer matches. The library readers give up on both. Here every record is read by
its length prefix: complete chunks are checked against their CRC (a mismatch drops that chunk's
messages and is counted), a partial chunk is decompressed as far as its data goes (zstd and lz4
decode a truncated frame block by block) and every complete message in it is kept.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from moto_vib_ros.errors import MotoVibError

MAGIC = b"\x89MCAP0\r\n"
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


@dataclass
class SalvagedSchema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class SalvagedChannel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class SalvagedMessage:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class Salvage:
    """What a file holds: schemas, channels and every message that could be read whole, and the damage."""

    schemas: list[SalvagedSchema] = field(default_factory=list)
    channels: list[SalvagedChannel] = field(default_factory=list)
    messages: list[SalvagedMessage] = field(default_factory=list)
    chunks: int = 0
    crc_errors: int = 0  # chunks whose records did not match their CRC: their messages are dropped
    bad_chunks: int = 0  # chunks that could not be decompressed or parsed at all
    partial_chunk_messages: int = 0  # messages kept from a chunk cut short
    truncated: bool = False  # the file ends inside a record
    footer: bool = False

    @property
    def damaged(self) -> bool:
        return bool(self.crc_errors or self.bad_chunks)


class _Cursor:
    def __init__(self, buf: bytes | memoryview) -> None:
        self.buf, self.pos = memoryview(buf), 0

    def take(self, n: int) -> memoryview:
        if self.pos + n > len(self.buf):
            raise EOFError
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode()

    def map(self) -> dict[str, str]:
        inner = _Cursor(self.take(self.u32()))
        out = {}
        while inner.pos < len(inner.buf):
            k = inner.string()
            out[k] = inner.string()
        return out


def _records(buf: bytes | memoryview, out: Salvage) -> int:
    """Parse records (opcode, u64 length, body) from ``buf`` into ``out``; the messages added. Stops
    at the first record that does not fit (the rest of a cut-short buffer)."""
    c = _Cursor(buf)
    added = 0
    while c.pos + 9 <= len(c.buf):
        op = c.buf[c.pos]
        length = _U64.unpack(c.buf[c.pos + 1:c.pos + 9])[0]
        if c.pos + 9 + length > len(c.buf):
            break
        body = _Cursor(c.buf[c.pos + 9:c.pos + 9 + length])
        c.pos += 9 + length
        if op == OP_SCHEMA:
            out.schemas.append(SalvagedSchema(body.u16(), body.string(), body.string(), bytes(body.take(body.u32()))))
        elif op == OP_CHANNEL:
            out.channels.append(SalvagedChannel(body.u16(), body.u16(), body.string(), body.string(), body.map()))
        elif op == OP_MESSAGE:
            ch, seq, log_t, pub_t = body.u16(), body.u32(), body.u64(), body.u64()
            out.messages.append(SalvagedMessage(ch, seq, log_t, pub_t, bytes(body.buf[body.pos:])))
            added += 1
    return added


def _decompress(compression: str, data: bytes | memoryview, size: int, complete: bool) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        if complete:
            return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
        return zstandard.ZstdDecompressor().decompressobj().decompress(bytes(data))
    if compression == "lz4":
        import lz4.frame

        if complete:
            return lz4.frame.decompress(bytes(data))
        return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data))
    raise MotoVibError(f"unknown chunk compression {compression!r}")


def _chunk(body: memoryview, out: Salvage, complete: bool) -> None:
    out.chunks += 1
    c = _Cursor(body)
    try:
        c.u64()
        c.u64()
        size, crc = c.u64(), c.u32()
        compression = c.string()
        length = c.u64()
        data = c.buf[c.pos:c.pos + length]
        raw = _decompress(compression, data, size, complete)
    except Exception:  # noqa: BLE001 - a damaged chunk header or stream: counted, the next record is read
        out.bad_chunks += 1
        return
    if complete and crc and zlib.crc32(raw) != crc:
        out.crc_errors += 1
        return
    try:
        added = _records(raw, out)
    except (EOFError, UnicodeDecodeError, struct.error):
        out.bad_chunks += 1
        return
    if not complete:
        out.partial_chunk_messages += added


def salvage_mcap(path: str | Path) -> Salvage:
    """Every schema, channel and whole message of the MCAP file ``path``, and what was damaged."""
    buf = memoryview(Path(path).read_bytes())
    out = Salvage()
    if bytes(buf[:8]) != MAGIC:
        out.bad_chunks += 1
        return out
    pos = 8
    while pos + 9 <= len(buf):
        op = buf[pos]
        length = _U64.unpack(buf[pos + 1:pos + 9])[0]
        start, end = pos + 9, pos + 9 + length
        if end > len(buf):  # the file ends inside this record (a killed writer)
            out.truncated = True
            if op == OP_CHUNK:
                _chunk(buf[start:], out, complete=False)
            break
        if op == OP_CHUNK:
            _chunk(buf[start:end], out, complete=True)
        elif op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE):
            try:
                _records(buf[pos:end], out)
            except (EOFError, UnicodeDecodeError, struct.error):
                out.bad_chunks += 1
        elif op == OP_FOOTER:
            out.footer = True
            break
        pos = end
    else:
        out.truncated = pos < len(buf) or not out.footer
    return out
