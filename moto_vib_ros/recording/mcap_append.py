"""Many messages into an open :class:`mcap.writer.Writer`'s chunk at once, the bytes ``add_message`` writes.

``Writer.add_message`` builds a ``Message`` record object and writes its six fields one by one (~12 us a
message in Python); the live recorder writes 4-8 k messages a second. :func:`add_messages` packs each
record with one ``struct`` call and keeps the writer's statistics, the chunk's time range and message
index as ``add_message`` does. It reaches into the writer's private state, so it is used only after
:func:`fast_path_works` has written the same messages both ways and found the files identical, byte
for byte, with the installed ``mcap``; otherwise it calls ``add_message`` for each message.
"""

from __future__ import annotations

import functools
import io
import struct
from collections.abc import Sequence

from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

# A Message record (MCAP spec): opcode 0x05, record length, channel id, sequence, log time, publish time.
_HEAD = struct.Struct("<BQHIQQ")
_OPCODE_MESSAGE = 0x05
_FIELDS = _HEAD.size - 9  # the fixed fields counted in the record length (channel .. publish time)


def add_messages(writer: Writer, channel_ids: Sequence[int], log_times: Sequence[int], datas: Sequence[bytes]
                 ) -> None:
    """``writer.add_message(channel_id=c, log_time=t, data=d, publish_time=t)`` for every (c, t, d)."""
    # an unchunked file has no chunk to append to: the library writes it
    if fast_path_works() and getattr(writer, "_Writer__chunk_builder", None) is not None:
        _append(writer, channel_ids, log_times, datas)
        return
    for c, t, d in zip(channel_ids, log_times, datas, strict=True):
        writer.add_message(channel_id=c, log_time=t, data=d, publish_time=t)


def _append(writer: Writer, channel_ids: Sequence[int], log_times: Sequence[int], datas: Sequence[bytes]) -> None:
    """The records appended to a chunked writer's open chunk."""
    stats = writer._Writer__statistics  # type: ignore[attr-defined]
    builder = writer._Writer__chunk_builder  # type: ignore[attr-defined]
    limit = writer._Writer__chunk_size  # type: ignore[attr-defined]
    counts = stats.channel_message_counts
    pack = _HEAD.pack
    buf = builder.record_writer._buffer
    indices = builder.message_indices
    for c, t, d in zip(channel_ids, log_times, datas, strict=True):
        if stats.message_count == 0:
            stats.message_start_time = t
        elif t < stats.message_start_time:
            stats.message_start_time = t
        stats.message_end_time = max(stats.message_end_time, t)
        counts[c] += 1
        stats.message_count += 1
        if builder.num_messages == 0:
            builder.message_start_time = t
        elif t < builder.message_start_time:
            builder.message_start_time = t
        builder.message_end_time = max(builder.message_end_time, t)
        index = indices.get(c)
        if not index:
            index = indices[c] = MessageIndex(channel_id=c, records=[])
        offset = buf.tell()
        index.records.append((t, offset))
        builder.num_messages += 1
        buf.write(pack(_OPCODE_MESSAGE, _FIELDS + len(d), c, 0, t, t))
        buf.write(d)
        if buf.tell() > limit:  # as add_message: the chunk is closed once it passes chunk_size
            writer._Writer__maybe_finalize_chunk()  # type: ignore[attr-defined]
            buf = builder.record_writer._buffer  # reset() gave the builder a new buffer


@functools.cache
def fast_path_works() -> bool:
    """Whether :func:`_append` writes exactly what ``add_message`` writes with this ``mcap`` (checked once)."""
    try:
        return _file(fast=True) == _file(fast=False)
    except Exception:  # noqa: BLE001 - another mcap layout: the library's own path is used
        return False


def _file(fast: bool) -> bytes:
    """A small file of two channels, out-of-order and repeated log times, and chunks that overflow."""
    stream = io.BytesIO()
    w = Writer(stream, chunk_size=700, compression=CompressionType.NONE)
    w.start(profile="ros2", library="check")
    sid = w.register_schema(name="s", encoding="ros2msg", data=b"float64 x")
    chans = [w.register_channel(topic=f"/t{i}", message_encoding="cdr", schema_id=sid) for i in range(2)]
    msgs = [(chans[k % 2], 1_000 + (k * 7919) % 97, bytes([k % 251]) * (k % 40)) for k in range(120)]
    for part in (msgs[:50], msgs[50:51], msgs[51:]):
        c, t, d = zip(*part, strict=True)
        if fast:
            _append(w, c, t, d)
        else:
            for ci, ti, di in part:
                w.add_message(channel_id=ci, log_time=ti, data=di, publish_time=ti)
    w.finish()
    return stream.getvalue()
