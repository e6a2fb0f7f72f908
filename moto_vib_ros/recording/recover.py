"""``moto-vib recover BAG``: a bag whose writer died made readable again.

Every complete chunk of a truncated MCAP file is rewritten into a complete file (the salvage reads the
MCAP layout by hand: :mod:`moto_vib_ros.recording.salvage`), beside the original and renamed in only
once it is written whole and read back; ``metadata.yaml`` is rebuilt from the files. A bag that a live
writer holds (its lock) is refused, and so is a disk without room for the rewrite.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from moto_vib_ros.recording.bagio import (
    BagError,
    _FileStats,
    _metadata,
    check_bag_path,
    lock_bag,
    read_raw,
    unlock_bag,
)

__all__ = ["recover_bag"]


def _file_is_complete(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return make_reader(fh).get_summary() is not None
    except Exception:  # noqa: BLE001 - any failure to read a summary means "needs salvage"
        return False


def _kept_name(f: Path, suffix: str = ".damaged") -> Path:
    """Where an original is kept: beside it, under a name no reader takes for part of the bag, never
    over an earlier one (``.damaged``, ``.damaged.1``, ...)."""
    kept = f.with_name(f.name + suffix)
    n = 1
    while kept.exists():
        kept = f.with_name(f"{f.name}{suffix}.{n}")
        n += 1
    return kept


def _rewrite(f: Path, sv: Any) -> None:
    """Write the salvaged records as a new, complete MCAP file at ``f``."""
    with open(f, "wb") as fh:
        w = Writer(fh, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="moto_vib_ros recover")
        sid_map = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in sv.schemas}
        cid_map = {c.id: w.register_channel(c.topic, c.message_encoding, sid_map.get(c.schema_id, 0), c.metadata)
                   for c in sv.channels}
        for m in sorted(sv.messages, key=lambda m: m.log_time):
            if m.channel_id in cid_map:
                w.add_message(cid_map[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
        fh.flush()
        os.fsync(fh.fileno())


def _file_stats(name: str, sv: Any, topics: dict[str, str]) -> _FileStats:
    """Per-topic counts and times of the salvaged messages; the topics' types into ``topics``."""
    fs = _FileStats(name)
    by_sid = {s.id: s for s in sv.schemas}
    cid_topic = {c.id: c.topic for c in sv.channels}
    for c in sv.channels:
        if c.schema_id in by_sid:
            topics.setdefault(c.topic, by_sid[c.schema_id].name)
    for m in sv.messages:
        if m.channel_id in cid_topic:
            fs.add(cid_topic[m.channel_id], m.log_time)
    return fs


def _mcap_count(f: Path) -> int:
    with open(f, "rb") as fh:
        return sum(1 for _ in make_reader(fh).iter_messages())


def _check_space(where: Path, originals: list[Path]) -> None:
    """Refuse before writing anything when the rewrite (about the originals' size) cannot fit."""
    need = int(1.1 * sum(f.stat().st_size for f in originals)) + 2**20
    free = shutil.disk_usage(where).free
    if free < need:
        raise BagError(f"{where}: {free / 2**20:.1f} MiB free, the recovered files need about {need / 2**20:.1f} MiB; "
                       "expected room for a full copy (free some space); nothing was changed")


def _write_salvaged(pending: list[tuple[Path, Any, Path]]) -> None:
    """Write each salvaged file to its temporary name and read it back; on any failure remove them all."""
    try:
        for f, sv, tmp in pending:
            _rewrite(tmp, sv)
            n, want = _mcap_count(tmp), sum(1 for m in sv.messages if m.channel_id in {c.id for c in sv.channels})
            if n != want:
                raise BagError(f"{f}: the recovered copy holds {n} messages, {want} were salvaged; nothing was changed")
    except OSError as exc:
        for _, _, tmp in pending:
            tmp.unlink(missing_ok=True)
        raise BagError(f"{exc.filename or pending[0][2]}: cannot write the recovered copy ({exc.strerror or exc}); "
                       "expected a writable bag folder with free space; nothing was changed") from None
    except BaseException:
        for _, _, tmp in pending:
            tmp.unlink(missing_ok=True)
        raise


def _entry(sv: Any) -> dict[str, Any]:
    status = "damaged" if sv.damaged else "truncated" if sv.truncated else "complete"
    return {"status": status, "complete": status == "complete", "messages": len(sv.messages), "chunks": sv.chunks,
            "crc_errors": sv.crc_errors, "bad_chunks": sv.bad_chunks, "from_partial_chunk": sv.partial_chunk_messages}


def recover_bag(path: str | Path) -> dict[str, Any]:
    """Make a bag whose writer died, or whose files were damaged, readable again; never destroys.

    Each file is salvaged record by record (:mod:`~moto_vib_ros.recording.salvage`): a complete file
    with good CRCs is left as it is; otherwise a complete copy holding every whole message (those of a
    partial last chunk too) is written under a temporary name, read back, and only then put in place,
    the original kept beside it as ``NAME.mcap.damaged``. The file's status is ``complete``,
    ``truncated`` (a killed writer) or ``damaged`` (CRC or record errors). The old ``metadata.yaml`` is
    kept as ``metadata.yaml.before_recover``; the result is read back with both the mcap library and
    rosbags before it is reported. A bag whose writer is alive (its lock held) is refused, and so is a
    folder without room for the copy; a failure before the end changes nothing. ``path`` may also be a
    bare ``.mcap`` file, recovered in place the same way.
    """
    from moto_vib_ros.recording.salvage import salvage_mcap

    p = Path(path)
    if p.is_file() and p.suffix == ".mcap":
        return _recover_file(p, salvage_mcap)
    bag = check_bag_path(p) if p.exists() and not p.is_dir() else p
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag folder; expected a rosbag2 folder holding .mcap files, or an .mcap file")
    files = sorted((f for f in bag.glob("*.mcap") if f.is_file()), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f"{bag}: no .mcap files to recover")
    fd = lock_bag(bag, "recover it")
    try:
        return _recover_folder(bag, files, salvage_mcap)
    finally:
        unlock_bag(bag, fd)


def _recover_file(f: Path, salvage: Any) -> dict[str, Any]:
    sv = salvage(f)
    if not sv.messages:
        raise BagError(f"{f}: no message could be salvaged (not MCAP, or damaged throughout); nothing was changed")
    entry = _entry(sv)
    if entry["status"] != "complete" or not _file_is_complete(f):
        _check_space(f.parent, [f])
        tmp = f.with_name(f".{f.name}.recover.tmp")
        _write_salvaged([(f, sv, tmp)])
        kept = _kept_name(f)
        f.rename(kept)
        tmp.rename(f)
        entry["kept_as"] = kept.name
    n = _mcap_count(f)
    return {"files": {f.name: entry}, "message_count": n, "damaged": entry["status"] == "damaged"}


def _recover_folder(bag: Path, files: list[Path], salvage: Any) -> dict[str, Any]:
    report: dict[str, Any] = {"files": {}}
    custom: dict[str, str] = {}
    meta = bag / "metadata.yaml"
    try:
        old = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        custom = {k: v for k, v in (old.get("custom_data") or {}).items() if k != "writer"}
    except (OSError, KeyError, TypeError, yaml.YAMLError, UnicodeDecodeError):
        pass
    salvaged = [(f, salvage(f)) for f in files]
    if not any(sv.messages for _, sv in salvaged):
        raise BagError(f"{bag}: no message could be salvaged from {', '.join(f.name for f in files)} (not MCAP, "
                       "or damaged throughout); nothing was changed")
    topics: dict[str, str] = {}
    stats: list[_FileStats] = []
    pending: list[tuple[Path, Any, Path]] = []
    for f, sv in salvaged:
        entry = _entry(sv)
        if entry["status"] != "complete" or not _file_is_complete(f):
            pending.append((f, sv, f.with_name(f".{f.name}.recover.tmp")))
        stats.append(_file_stats(f.name, sv, topics))
        report["files"][f.name] = entry
    rewritten = {f for f, _, _ in pending}
    for (f, _), fs in zip(salvaged, stats, strict=True):  # a file left as it is must read whole
        if f not in rewritten and _mcap_count(f) != sum(fs.counts.values()):
            raise BagError(f"{f}: the mcap library reads {_mcap_count(f)} messages, {sum(fs.counts.values())} "
                           "were salvaged; nothing was changed")
    custom["recovered_by"] = "moto-vib recover"
    meta_text = yaml.safe_dump(_metadata(stats, topics, custom), sort_keys=False)  # before anything is moved
    if pending:
        _check_space(bag, [f for f, _, _ in pending])
    _write_salvaged(pending)
    meta_tmp = bag / "metadata.yaml.recover.tmp"
    try:
        meta_tmp.write_text(meta_text)
    except OSError as exc:
        for _, _, tmp in pending:
            tmp.unlink(missing_ok=True)
        meta_tmp.unlink(missing_ok=True)
        raise BagError(f"{meta_tmp}: cannot write ({exc.strerror or exc}); expected a writable bag folder with free "
                       "space; nothing was changed") from None
    for f, _, tmp in pending:  # every copy complete and read back: now put them in place
        kept = _kept_name(f)
        f.rename(kept)
        tmp.rename(f)
        report["files"][f.name]["kept_as"] = kept.name
    if meta.exists():
        meta.replace(_kept_name(meta, ".before_recover"))
    meta_tmp.replace(meta)
    report["message_count"] = sum(sum(s.counts.values()) for s in stats)
    read_back = sum(1 for _ in read_raw(bag))  # and with rosbags, through metadata.yaml
    if read_back != report["message_count"]:
        raise BagError(f"{bag}: rosbags reads {read_back} messages of the {report['message_count']} recovered")
    report["damaged"] = any(e["status"] == "damaged" for e in report["files"].values())
    return report
