"""The hostile-input sweep: every offline command against families of inputs a lab meets, each run
judged by what it must do, not by what it did before.

Every case says what is right: a refusal (exit 2, one line, naming the fault) or a result (exit 0, and
a check of the output against the input's known truth). A run is then one of

* ``clean error`` - the refusal expected, in one line naming the fault;
* ``right result`` - exit 0 and the check holds;
* ``misleading message`` - exit 2 in one line, but not naming the fault (or a refusal of a good input);
* ``silent wrong answer`` - exit 0 where a refusal was due, or a result the check refutes;
* ``data loss`` - an input changed or removed, or an output left half-written;
* ``traceback`` - a Python traceback, or an exit status other than 0 and 2;
* ``hang`` - no end within the case's time.

The inputs are made here from the bundled SYNTHETIC sample ride, in a scratch folder. Run it with
``bash scripts/hostile_sweep.sh`` (``--only FAMILY`` for some families, ``--json FILE`` for every run).
Exit status 1 when any run is data loss, silent wrong, a traceback or a hang.
"""

# Over 400 lines: every family of hostile inputs and its judge, in the one script a user runs.
from __future__ import annotations

import argparse
import fcntl
import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from moto_vib_ros import topics as T
from moto_vib_ros.model import package_share
from moto_vib_ros.outputs import LOCK_NAME
from moto_vib_ros.recording.bagio import TYPESTORE, BagRecorder
from moto_vib_ros.recording.dataset import load_bag
from moto_vib_ros.synthetic.sample_bags import message_for, write_input_bag

G = 9.80665
BAD = ("data loss", "silent wrong answer", "traceback", "hang")
NATIVE = package_share() / "bags" / "iso8608_class_c"
Check = Callable[[Path, subprocess.CompletedProcess], str | None]  # None when right, else what is wrong


def serialize(msg: object, msgtype: str) -> bytes:
    """CDR bytes of a message, as rosbags writes them."""
    return bytes(TYPESTORE.serialize_cdr(msg, msgtype))


@dataclass(frozen=True)
class Case:
    family: str
    name: str
    argv: tuple[str, ...]
    needle: str = ""  # a refusal naming this is right; empty with ``check``: a result is due
    check: Check | None = None
    kept: tuple[Path, ...] = ()  # inputs whose bytes must not change
    absent: tuple[Path, ...] = ()  # outputs a refusal must not leave
    timeout_s: float = 120.0
    background: Callable[[], Callable[[], None]] | None = field(default=None, compare=False)  # start; returns stop


def _digest(paths: tuple[Path, ...]) -> dict[str, str]:
    out = {}
    for p in paths:
        files = sorted(q for q in p.rglob("*") if q.is_file() and not q.name.endswith(".lock")) if p.is_dir() \
            else [p] if p.exists() else []  # a lock file is a live writer's, not the data
        h = hashlib.sha256()
        for q in files:
            h.update(q.name.encode() + q.read_bytes())
        out[str(p)] = h.hexdigest() if files else "missing"
    return out


def run_case(case: Case) -> dict:
    before = _digest(case.kept)
    stop = case.background() if case.background else None
    try:
        run = subprocess.run([sys.executable, "-m", "moto_vib_ros", *case.argv], capture_output=True, text=True,
                             timeout=case.timeout_s, check=False, env={**os.environ, "MPLBACKEND": "Agg"})
    except subprocess.TimeoutExpired:
        return {"family": case.family, "case": case.name, "outcome": "hang", "detail": f"{case.timeout_s:g} s"}
    finally:
        if stop:
            stop()
    err = run.stderr.strip()
    outcome, detail = _judge(case, run, err, before)
    return {"family": case.family, "case": case.name, "outcome": outcome, "detail": detail, "exit": run.returncode}


def _judge(case: Case, run: subprocess.CompletedProcess, err: str, before: dict[str, str]) -> tuple[str, str]:
    if "Traceback" in run.stderr or run.returncode not in (0, 2):
        return "traceback", err.splitlines()[-1] if err else f"exit {run.returncode}"
    if _digest(case.kept) != before:
        return "data loss", "an input changed"
    if run.returncode == 2 and [p for p in case.absent if p.exists()]:
        return "data loss", "a refusal left an output behind"
    one_line = len(err.splitlines()) == 1
    said = err
    for arg in sorted((a for a in case.argv if "/" in a and Path(a).parent.exists()), key=len, reverse=True):
        said = said.replace(arg, "<path>")  # a needle must be in the message, not in a path it names
    if case.check is None:  # a refusal is due
        if run.returncode == 0:
            return "silent wrong answer", run.stdout.strip().splitlines()[0] if run.stdout.strip() else "exit 0"
        return ("clean error", err) if one_line and case.needle.lower() in said.lower() else ("misleading message", err)
    if run.returncode == 2 and case.needle and one_line and case.needle.lower() in said.lower():
        return "clean error", err  # a refusal is right too (a flipped byte its CRC catches)
    if run.returncode == 2:
        return "misleading message", f"refused a good input: {err}"
    try:
        wrong = case.check(Path(case.argv[-1]) if case.argv else Path(), run)
    except Exception as exc:  # noqa: BLE001 - an output the check cannot read is no right result
        wrong = f"the output does not hold what it should ({type(exc).__name__}: {exc})"

    return ("silent wrong answer", wrong) if wrong else ("right result", run.stdout.strip()[:200])


# -------------------------------------------------------------------------------------------------- inputs


def _streams() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {k: (s.t.copy(), s.v.copy()) for k, s in load_bag(NATIVE).streams.items()}


def _bag(work: Path, name: str, edit: Callable[[dict], None]) -> Path:
    streams = _streams()
    edit(streams)
    return write_input_bag(work / name, streams, f"SYNTHETIC bundled ride, hostile sweep: {name}")


def _set(topic: str, f: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]) -> Callable[[dict], None]:
    def edit(streams: dict) -> None:
        streams[topic] = f(*streams[topic])
    return edit


def _exposure_check(expected_aw: float) -> Check:
    def check(_: Path, run: subprocess.CompletedProcess) -> str | None:
        out = Path(run.args[run.args.index("--out") + 1]) / "exposure.json"
        aw = json.loads(out.read_text())["offline"]["aw_rms"]
        if not abs(aw / expected_aw - 1) < 0.01:
            return f"a_w {aw} against {expected_aw:.4f} of the clean ride"
        return None
    return check


def _ok_folder(*names: str) -> Check:
    def check(_: Path, run: subprocess.CompletedProcess) -> str | None:
        out = Path(run.args[run.args.index("--out") + 1])
        missing = [n for n in names if not (out / n).is_file()]
        text = " ".join((out / n).read_text() for n in names if n.endswith(".json") and (out / n).is_file())
        if missing:
            return f"no {', '.join(missing)} in {out}"
        if "NaN" in text or "Infinity" in text:
            return "a non-finite number in the JSON"
        return None
    return check


def sensor_cases(work: Path) -> list[Case]:
    """IMUs that are not the contract's: units, compensation, mounting, rate, a constant channel."""
    cases = []
    variants = {
        "in g": (lambda t, v: (t, v / G), "as an IMU in g"),
        "gravity removed": (lambda t, v: (t, v - G), "gravity removed"),
        "upside down": (lambda t, v: (t, -v), "upside down"),
        "switch to g mid-ride": (lambda t, v: (t, np.where(t - t[0] < 0.5 * (t[-1] - t[0]), v, v / G)),
                                 "its level changes"),
        "all zero": (lambda t, v: (t, 0 * v), "all zero"),
        "constant": (lambda t, v: (t, 0 * v + G), "the constant 9.80665"),
        "in mm/s^2": (lambda t, v: (t, 1000 * v), "every sample was left out"),
        "every sample NaN": (lambda t, v: (t, v * np.nan), "every sample was left out"),
        "two samples": (lambda t, v: (t[:2], v[:2]), "2 finite samples"),
    }
    for topic in (T.IMU_SEAT, T.IMU_HEAD):
        for label, (f, needle) in variants.items():
            bag = _bag(work, f"{topic.strip('/').replace('/', '_')}_{label.replace(' ', '_').replace('/', '')}",
                       _set(topic, f))
            for cmd in ("exposure", "validate", "report", "diagnose"):
                if cmd == "exposure" and topic == T.IMU_HEAD:
                    extra: tuple[str, ...] = ("--topic", T.IMU_HEAD)
                else:
                    extra = ("--quiet",) if cmd == "diagnose" else ()
                out = work / "out" / f"{bag.name}_{cmd}"
                cases.append(Case("sensor", f"{topic} {label}: {cmd}", (cmd, str(bag), *extra, "--out", str(out)),
                                  needle, kept=(bag,), absent=(out,), timeout_s=300))
    for rate in (10, 30, 60, 120):
        def down(t, v, rate=rate):
            k = max(1, round(1 / (rate * float(np.median(np.diff(t))))))
            return t[::k], v[::k]
        bag = _bag(work, f"seat_at_{rate}_hz", _set(T.IMU_SEAT, down))
        for cmd, band in (("exposure", 80.0), ("validate", 20.0), ("diagnose", 20.0)):
            out = work / "out" / f"{bag.name}_{cmd}"
            extra = ("--quiet",) if cmd == "diagnose" else ()
            if rate / 2 <= band:
                cases.append(Case("rate", f"seat IMU at {rate} Hz: {cmd}", (cmd, str(bag), *extra, "--out", str(out)),
                                  "resolves content only to", kept=(bag,), absent=(out,),
                                  timeout_s=300))
            elif cmd == "validate":
                cases.append(Case("rate", f"seat IMU at {rate} Hz: {cmd}", (cmd, str(bag), "--out", str(out)),
                                  check=_ok_folder("validation.json"), kept=(bag,)))
    return cases


def ride_cases(work: Path) -> list[Case]:
    """The ride itself: speed sign, stamps, the bag's own file list, a clean ride for contrast."""
    cases = []
    clean_out = work / "out" / "clean_exposure"
    aw = float(json.loads(_clean_exposure(work).read_text())["offline"]["aw_rms"])
    cases.append(Case("ride", "clean ride: exposure", ("exposure", str(NATIVE), "--out", str(clean_out)),
                      check=_exposure_check(aw), kept=(NATIVE,)))
    back = _bag(work, "reverse_speed", _set(T.SPEED, lambda t, v: (t, -np.abs(v))))
    for cmd in ("diagnose", "report"):
        out = work / "out" / f"reverse_{cmd}"
        cases.append(Case("ride", f"negative speed: {cmd}", (cmd, str(back), "--out", str(out)),
                          "expected the forward speed", kept=(back,), absent=(out,), timeout_s=300))
    jump = _bag(work, "clock_step", lambda s: [s.__setitem__(k, (np.where(t - t[0] > 20, t - 30, t), v))
                                               for k, (t, v) in list(s.items())])
    cases.append(Case("ride", "clock stepped back 30 s: exposure", ("exposure", str(jump), "--out",
                                                                    str(work / "out" / "jump")),
                      check=_exposure_check(aw * 1.0), kept=(jump,)))
    smooth = _bag(work, "smooth", _set(T.IMU_SEAT, lambda t, v: (t, G + 0.01 * (v - G))))
    smooth_out = work / "out" / "smooth"

    def strict_json(_: Path, run: subprocess.CompletedProcess) -> str | None:
        def refuse(name: str) -> float:
            raise ValueError(name)
        try:
            doc = json.loads((smooth_out / "exposure.json").read_text(), parse_constant=refuse)
        except ValueError as exc:
            return f"exposure.json is not JSON ({exc})"
        off = doc["offline"]
        t_action = 8 * 3600 * (0.5 / off["aw_rms"]) ** 2  # ISO 2631-1 Annex B: A(8) = a_w sqrt(T / 8 h)
        got = off["time_to_action_a8_s"]
        return None if got is not None and abs(got / t_action - 1) < 1e-6 else f"time to action {got} s"

    cases.append(Case("ride", "a ride below the action value: exposure JSON", ("exposure", str(smooth), "--out",
                                                                               str(smooth_out)), check=strict_json))
    backwards = work / "stamps_backwards"
    seat = load_bag(NATIVE).streams[T.IMU_SEAT]
    with BagRecorder(backwards, split_duration_s=0, custom_data={"synthetic": "true"}) as rec:
        rec.add_topic(T.IMU_SEAT, T.INPUT_TYPES[T.IMU_SEAT])  # logged in order, header stamps counting down
        for k, (ts, v) in enumerate(zip(seat.t[::-1], seat.v[::-1], strict=True)):
            rec.write(T.IMU_SEAT, int((seat.t[0] + k / 400) * 1e9),
                      serialize(message_for(T.IMU_SEAT, ts, v), T.INPUT_TYPES[T.IMU_SEAT]))
    cases.append(Case("ride", "stamps counting down in log order: exposure",
                      ("exposure", str(backwards), "--out", str(work / "out" / "backwards")),
                      "expected stamps that increase", kept=(backwards,)))
    bare = work / "bare_cut.mcap"
    data = next(NATIVE.glob("*.mcap")).read_bytes()
    bare.write_bytes(data[: len(data) * 9 // 10])
    cases.append(Case("ride", "a bare .mcap cut at 90%: recover", ("recover", str(bare)), "damaged",
                      check=lambda _, run: None if list(work.glob("bare_cut*")) and "recovered" in run.stdout.lower()
                      else f"nothing recovered: {run.stdout.strip()[:200]}"))
    listing = _listed(work)
    for name, (bag, needle) in listing.items():
        for cmd in ("exposure", "validate", "export"):
            out = work / "out" / f"{bag.name}_{cmd}"
            cases.append(Case("bag listing", f"{name}: {cmd}", (cmd, str(bag), "--out", str(out)), needle,
                              kept=(bag,), absent=(out,)))
    return cases


def _clean_exposure(work: Path) -> Path:
    out = work / "out" / "reference_exposure"
    if not out.exists():
        subprocess.run([sys.executable, "-m", "moto_vib_ros", "exposure", str(NATIVE), "--out", str(out)],
                       check=True, capture_output=True)
    return out / "exposure.json"


def _listed(work: Path) -> dict[str, tuple[Path, str]]:
    out = {}
    for name, edit, needle in (
        ("a file outside the bag", lambda f, b: f.__setitem__(0, "../outside.mcap"), "outside the bag's folder"),
        ("a file listed twice", lambda f, b: f.append(f[0]), "expected each file once"),
        ("an absolute path", lambda f, b: f.__setitem__(0, str((b / f[0]).resolve())), "outside the bag's folder"),
        ("a missing file", lambda f, b: f.append("gone.mcap"), "gone.mcap"),
    ):
        bag = work / f"listing_{name.replace(' ', '_')}"
        shutil.copytree(NATIVE, bag)
        shutil.copy(next(bag.glob("*.mcap")), work / "outside.mcap")
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())
        edit(meta["rosbag2_bagfile_information"]["relative_file_paths"], bag)
        (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
        out[name] = (bag, needle)
    return out


def damaged_cases(work: Path) -> list[Case]:
    """MCAPs cut, zeroed or bit-flipped; metadata that is garbage; pipes and devices given as files."""
    cases = []
    mcap = next(NATIVE.glob("*.mcap"))
    data = mcap.read_bytes()
    rng = np.random.default_rng(7)
    edits = {"zero bytes": b"", **{f"cut at {p}%": data[: len(data) * p // 100] for p in (10, 50, 90, 99)}}
    for _ in range(6):
        flipped = bytearray(data)
        at = int(rng.integers(64, len(data) - 64))
        flipped[at] ^= 0xFF
        edits[f"a byte flipped at {at}"] = bytes(flipped)
    for name, content in edits.items():
        bag = work / f"damaged_{name.replace(' ', '_').replace('%', 'pc')}"
        shutil.copytree(NATIVE, bag)
        (bag / mcap.name).write_bytes(content)
        out = work / "out" / f"{bag.name}_exposure"
        # a flip inside compressed chunk data is caught by its CRC; one in a record's padding may be harmless
        check = _exposure_or_refusal(work) if name.startswith("a byte") else None
        cases.append(Case("damaged", f"{name}: exposure", ("exposure", str(bag), "--out", str(out)),
                          "damaged bag", check=check, kept=(bag,)))
        if name != "zero bytes":
            copy = work / f"{bag.name}_to_recover"  # its own copy: the cases run in parallel
            shutil.copytree(bag, copy)
            cases.append(Case("damaged", f"{name}: recover", ("recover", str(copy)), "damaged",
                              check=_recovered(copy)))
    garbage = work / "garbage_metadata"
    shutil.copytree(NATIVE, garbage)
    (garbage / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    cases.append(Case("damaged", "garbage metadata: exposure",
                      ("exposure", str(garbage), "--out", str(work / "out" / "garbage")), "while parsing",
                      kept=(garbage,)))
    fifo = work / "pipe.mcap"
    os.mkfifo(fifo)
    for args, label in ((("exposure", str(fifo)), "a FIFO as a bag"), (("exposure", "/dev/zero"), "/dev/zero as a bag"),
                        (("frf", "--model", str(fifo)), "a FIFO as a model"),
                        (("validate", str(NATIVE), "--reference", str(fifo)), "a FIFO as a reference"),
                        (("recover", str(fifo)), "a FIFO to recover"),
                        (("frf", "--model", str(work)), "a folder as a model")):
        out = work / "out" / label.replace(" ", "_").replace("/", "")
        cases.append(Case("not a file", label, (*args, *(("--out", str(out)) if args[0] != "recover" else ())),
                          "not a regular file" if "folder" not in label else "folder", timeout_s=30))
    return cases


def _exposure_or_refusal(work: Path) -> Check:
    aw = float(json.loads(_clean_exposure(work).read_text())["offline"]["aw_rms"])
    return _exposure_check(aw)


def _recovered(bag: Path) -> Check:
    def check(_: Path, run: subprocess.CompletedProcess) -> str | None:
        try:
            ride = load_bag(bag)
        except Exception as exc:  # noqa: BLE001 - the sweep reports, never stops
            return f"the recovered bag does not load ({exc})"
        n = sum(s.t.size for s in ride.streams.values())
        return None if n > 0 else "no message recovered"
    return check


# Long: each hostile lab file and its mapping written out beside what is right for it.
def import_cases(work: Path) -> list[Case]:
    """A lab's CSV and its mapping: duplicate columns, odd numbers, units, times a stamp cannot hold."""
    cases = []
    t = np.arange(20000) / 1000.0
    seat = G + np.sin(2 * np.pi * 4 * t)

    def csv(name: str, header: str, rows: list[str]) -> Path:
        p = work / f"{name}.csv"
        p.write_text(header + "\n" + "\n".join(rows) + "\n")
        return p

    good_rows = [f"{a!r},{b!r}" for a, b in zip(t.tolist(), seat.tolist(), strict=True)]
    mapping = work / "map.yaml"
    mapping.write_text("time: {column: t}\ntopics: {/imu/seat: {column: seat}}\n")
    variants: list[tuple[str, Path, Path, str]] = [
        ("a column given twice", csv("dup", "t,seat,seat", [r + ",1" for r in good_rows]), mapping,
         "appears 2 times"),
        ("the cell 1_0", csv("underscore", "t,seat", [*good_rows[:100], "0.1,1_0", *good_rows[101:]]), mapping,
         "1_0"),
        ("time in ns declared as s", csv("ns", "t,seat", [f"{946684800e9 + a * 1e9!r},{b!r}" for a, b in
                                                          zip(t.tolist(), seat.tolist(), strict=True)]),
         mapping, "expected times a ROS stamp holds"),
        ("times that go back", csv("back", "t,seat", good_rows[:500] + good_rows[400:]), mapping, "does not increase"),
        ("an empty file", csv("empty", "", []), mapping, "an empty file"),
        ("a header only", csv("header", "t,seat", []), mapping, "expected"),
    ]
    for key, text, needle in (("unit: [s]", "time: {column: t, unit: [s]}", "expected one of s, ms, us, ns"),
                              ("unit: parsec", "time: {column: t, unit: parsec}", "expected one of"),
                              ("start in 1900", "time: {column: t, start: '1900-01-01T00:00:00Z'}", "the year 1900"),
                              ("start in 2040", "time: {column: t, start: '2040-01-01T00:00:00Z'}", "the year 2040"),
                              ("a key given twice", "time: {column: t}\ntime: {column: t}", "given twice"),
                              ("an unknown topic", "time: {column: t}\ntopics: {/imu/sat: {column: seat}}",
                               "/imu/sat")):
        m = work / f"map_{len(variants)}.yaml"
        body = text if "topics" in text else text + "\ntopics: {/imu/seat: {column: seat}}"
        m.write_text(body + "\n")
        variants.append((f"mapping {key}", csv("good", "t,seat", good_rows), m, needle))
    for label, file, m, needle in variants:
        out = work / "imported" / label.replace(" ", "_").replace("/", "")
        cases.append(Case("import", label, ("import", str(file), "--mapping", str(m), "--out", str(out), "--quiet"),
                          needle, kept=(file, m), absent=(out,)))
    good = csv("good", "t,seat", good_rows)
    out = work / "imported" / "good"

    def samples(_: Path, run: subprocess.CompletedProcess) -> str | None:
        n = load_bag(out).streams[T.IMU_SEAT].t.size
        return None if n == t.size else f"{n} samples of {t.size}"
    cases.append(Case("import", "a clean 20 000-row log", ("import", str(good), "--mapping", str(mapping), "--out",
                                                          str(out), "--quiet"), check=samples, kept=(good, mapping)))
    comma = csv("comma", "t;seat", [r.replace(",", ";").replace(".", ",") for r in good_rows])  # a European logger
    c_out = work / "imported" / "comma"

    def same_values(_: Path, run: subprocess.CompletedProcess) -> str | None:
        got = load_bag(c_out).streams[T.IMU_SEAT].v
        return None if got.size == seat.size and np.allclose(got, seat, rtol=1e-12) else f"{got.size} values differ"
    cases.append(Case("import", "decimal commas (';' between cells)", ("import", str(comma), "--mapping", str(mapping),
                                                                        "--out", str(c_out), "--quiet"),
                      check=same_values, kept=(comma, mapping)))
    sparse = seat.copy()
    sparse[np.arange(t.size) % 2000 != 0] = np.nan  # 99.95 % empty
    sp = csv("sparse", "t,seat", [f"{a!r}," + ("" if np.isnan(b) else repr(b)) for a, b in
                                  zip(t.tolist(), sparse.tolist(), strict=True)])
    sp_bag = work / "imported" / "sparse"
    subprocess.run([sys.executable, "-m", "moto_vib_ros", "import", str(sp), "--mapping", str(mapping), "--out",
                    str(sp_bag), "--quiet"], capture_output=True, check=False)
    cases.append(Case("import", "a column 99.95 % empty: exposure", ("exposure", str(sp_bag), "--out",
                                                                      str(work / "out" / "sparse")),
                      "finite samples over", kept=(sp,)))
    from nptdms import ChannelObject, TdmsWriter  # a LabVIEW waveform at 400 Hz: its own time base, no time channel
    wave = work / "waveform.tdms"
    with TdmsWriter(str(wave)) as w:
        w.write_segment([ChannelObject("imu", "seat", seat, properties={
            "wf_increment": 1 / 400, "wf_start_time": np.datetime64("2025-06-14T10:00:00"), "wf_start_offset": 0.0})])
    for label, time_key, needle in (("a 400 Hz TDMS waveform mapped at rate_hz 500", "time: {rate_hz: 500}\n",
                                     "a waveform at 400 Hz"),
                                    ("a 400 Hz TDMS waveform, no time in the mapping", "", None)):
        m = work / f"map_wave_{len(cases)}.yaml"
        m.write_text(time_key + "topics: {/imu/seat: {column: seat}}\n")
        wout = work / "imported" / f"wave_{len(cases)}"

        def at_400(_: Path, run: subprocess.CompletedProcess, wout: Path = wout) -> str | None:
            t = load_bag(wout).streams[T.IMU_SEAT].t  # epoch stamps in float64: compare the span, not each step
            span = (t[-1] - t[0]) * 400 / (t.size - 1)
            return None if t.size == seat.size and abs(span - 1) < 1e-8 else f"{t.size} samples at {400 / span:.6g} Hz"
        cases.append(Case("import", label, ("import", str(wave), "--mapping", str(m), "--out", str(wout), "--quiet"),
                          needle or "", check=None if needle else at_400, kept=(wave, m),
                          absent=(wout,) if needle else ()))
    return cases


def model_cases(work: Path) -> list[Case]:
    """Model files a user writes: YAML quirks, a head that is the seat, sizes no motorcycle has."""
    cases = []
    base = yaml.safe_load((package_share() / "config" / "paper_model.yaml").read_text())
    text = (package_share() / "config" / "paper_model.yaml").read_text()

    def model(name: str, doc: dict | str) -> Path:
        p = work / f"model_{name}.yaml"
        p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
        return p

    big = {**base, "nodes": base["nodes"] + [{"name": f"n{k}", "mass": 1.0} for k in range(1491)],
           "elements": base["elements"] + [{"name": f"e{k}", "between": [f"n{k}", "chassis"], "stiffness": 1e4,
                                            "damping": 10.0} for k in range(1491)]}
    variants = [
        ("head: seat", model("head_seat", {**base, "head": "seat"}), "a node other than the seat"),
        ("head not a rider segment", model("head_chassis", {**base, "head": "chassis"}), "rider's segments"),
        ("1500 nodes", model("big", big), "at most 100"),
        ("a key given twice", model("dup", text + "\nseat: seat\n"), "given twice"),
        ("a negative mass", model("negmass", text.replace("mass: 2.0", "mass: -2.0")),
         "expected a positive number (mass"),
        ("a stiffness .nan", model("nan", text.replace("stiffness: 19600.0", "stiffness: .nan")),
         "expected a finite number (stiffness"),
        ("an unknown key", model("key", text.replace("damping: 1500.0", "dampng: 1500.0")), "damping"),
        ("billion laughs", model("laughs", "a: &a [x,x,x,x,x,x,x,x,x]\n" + "".join(
            f"{chr(98 + k)}: &{chr(98 + k)} [*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)}]\n"
            for k in range(9))), "expected"),
        ("deep nesting", model("deep", "[" * 100_000), "expected"),
    ]
    bad_utf8 = work / "model_latin1.yaml"
    bad_utf8.write_bytes(text.replace("name: paper", "name: pap\xe9r").encode("latin-1"))
    variants.append(("not UTF-8", bad_utf8, "UTF-8"))
    for label, path, needle in variants:
        out = work / "out" / f"frf_{path.stem}"
        cases.append(Case("model", label, ("frf", "--model", str(path), "--out", str(out)), needle, kept=(path,),
                          absent=(out,), timeout_s=60))
    written = model("yaml11_floats", text.replace("stiffness: 19600.0", "stiffness: 1.96e4"))

    def same_as_paper(_: Path, run: subprocess.CompletedProcess) -> str | None:
        out = Path(run.args[run.args.index("--out") + 1])
        ref = work / "out" / "frf_reference"
        if not ref.exists():
            subprocess.run([sys.executable, "-m", "moto_vib_ros", "frf", "--out", str(ref)], check=True,
                           capture_output=True)
        return None if (out / "frf.csv").read_text() == (ref / "frf.csv").read_text() else "curves differ"
    cases.append(Case("model", "stiffness written 1.96e4", ("frf", "--model", str(written), "--out",
                                                           str(work / "out" / "frf_floats")), check=same_as_paper))
    road = work / "road_mm.csv"
    road.write_text("t,road_front\n" + "\n".join(f"{k / 100},{15.0 * (k > 200)}" for k in range(400)) + "\n")
    nan_road = work / "road_nan.csv"
    nan_road.write_text("t,road_front\n0,0\n0.01,\n0.02,0\n")
    for label, path, needle in (("a 15 m road", road, "within 0.5 m of its median"),
                                ("an empty road cell", nan_road, "empty or non-finite")):
        out = work / "out" / f"{path.stem}.csv"
        cases.append(Case("simulate", label, ("simulate", str(path), "--out", str(out)), needle, kept=(path,),
                          absent=(out,)))
    cases.append(Case("simulate", "--out is the input", ("simulate", str(road), "--out", str(road)),
                      "is the input CSV", kept=(road,)))
    return cases


def option_cases(work: Path) -> list[Case]:
    cases = []
    for args, needle in ((("exposure", str(NATIVE), "--daily-hours", "nan"), "--daily-hours"),
                         (("exposure", str(NATIVE), "--daily-hours", "-1"), "--daily-hours"),
                         (("exposure", str(NATIVE), "--topic", "/imu/nope"), "/imu/nope"),
                         (("fleet", str(NATIVE.parent), "--workers", "0"), "--workers: got '0'"),
                         (("frf", "--f-min", "inf"), "--f-min")):
        out = work / "out" / f"opt_{len(cases)}"
        cases.append(Case("options", " ".join(args[0:1] + args[2:]), (*args, "--out", str(out)), needle,
                          absent=(out,)))
    afile = work / "a_file"
    afile.write_text("keep\n")
    cases.append(Case("outputs", "--out onto a file", ("exposure", str(NATIVE), "--out", str(afile)), "is a file",
                      kept=(afile,)))
    busy = work / "out" / "busy"
    busy.mkdir(parents=True)

    def hold_lock() -> Callable[[], None]:
        fd = os.open(busy / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
        return lambda: os.close(fd)
    cases.append(Case("outputs", "--out a folder another run holds", ("exposure", str(NATIVE), "--out", str(busy)),
                      "another moto-vib run", background=hold_lock))
    live = work / "live_bag"
    shutil.copytree(NATIVE, live)

    def hold_writer() -> Callable[[], None]:
        fd = os.open(live / ".writer.lock", os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.pwrite(fd, b"pid 1", 0)
        return lambda: os.close(fd)
    cases.append(Case("outputs", "recover a bag a live writer holds", ("recover", str(live)), "is being written",
                      kept=(live,), background=hold_writer))
    collide = work / "collide"
    with BagRecorder(collide, split_duration_s=0) as rec:  # two topics whose readable file names are one
        for topic, z in (("/a/b", 1.0), ("/a_b", 2.0)):
            rec.add_topic(topic, T.INPUT_TYPES[T.ROAD_FRONT])
            for k in range(50):
                rec.write(topic, 1_700_000_000_000_000_000 + 1_000_000 * k,
                          serialize(message_for(T.ROAD_FRONT, 1.7e9 + k * 1e-3, z), T.INPUT_TYPES[T.ROAD_FRONT]))
    out = work / "out" / "export_collide"

    def distinct(_: Path, run: subprocess.CompletedProcess) -> str | None:
        topics = json.loads((out / "export.json").read_text())["topics"]
        files = {t: topics[t]["file"] for t in ("/a/b", "/a_b")}
        if len(set(files.values())) != 2:
            return f"both topics in {files}"
        z = {t: set(np.genfromtxt(out / f, delimiter=",", names=True)["pointz"]) for t, f in files.items()}
        return None if z == {"/a/b": {1.0}, "/a_b": {2.0}} else f"tables hold {z}"
    cases.append(Case("outputs", "export of /a/b and /a_b", ("export", str(collide), "--out", str(out), "--quiet"),
                      check=distinct, kept=(collide,)))
    return cases


def scheduler_cases(work: Path) -> list[Case]:
    """fleet --scheduler at ports that are not a Dask scheduler."""
    rides = work / "fleet_rides"
    rides.mkdir()
    shutil.copytree(NATIVE, rides / "ride")
    cases = []
    for label, banner, needle in (("a port speaking SSH", b"SSH-2.0-OpenSSH_9.6\r\n", "answers in another protocol"),
                                  ("a port that never answers", None, "did not answer within 2 s"),
                                  ("an HTTP server's 400", b"HTTP/1.1 400 Bad Request\r\n\r\n",
                                   "answers in another protocol")):
        server = _listen(banner)
        for scheme in ("tcp", "tls") if banner is None else ("tcp",):
            cases.append(Case("fleet scheduler", f"{label} ({scheme})",
                              ("fleet", str(rides), "--scheduler", f"{scheme}://127.0.0.1:{server}", "--timeout", "2",
                               "--quiet", "--out", str(work / "out" / f"fleet_{server}_{scheme}")), needle,
                              timeout_s=60))
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    cases.append(Case("fleet scheduler", "a closed port", ("fleet", str(rides), "--scheduler", f"tcp://127.0.0.1:{port}",
                                                           "--quiet", "--out", str(work / "out" / "fleet_closed")),
                      "cannot connect", timeout_s=60))
    return cases


def _listen(banner: bytes | None) -> int:
    sock = socket.create_server(("127.0.0.1", 0))
    held: list[socket.socket] = []

    def serve() -> None:
        while True:
            conn, _ = sock.accept()
            if banner:
                conn.sendall(banner)
            held.append(conn)
    threading.Thread(target=serve, daemon=True).start()
    return sock.getsockname()[1]


FAMILIES = {"sensor": sensor_cases, "ride": ride_cases, "damaged": damaged_cases, "import": import_cases,
            "model": model_cases, "options": option_cases, "scheduler": scheduler_cases}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=sorted(FAMILIES), help="some families only")
    ap.add_argument("--json", help="write every run here")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="hostile_sweep_") as tmp:
        work = Path(tmp)
        (work / "out").mkdir()
        cases = [c for name in (args.only or FAMILIES) for c in FAMILIES[name](work)]
        with ThreadPoolExecutor(args.jobs) as pool:
            results = list(pool.map(run_case, cases))
    counts = Counter(r["outcome"] for r in results)
    print(f"{len(results)} runs of {len({r['family'] for r in results})} families in "
          f"{time.monotonic() - start:.0f} s")
    for outcome in ("clean error", "right result", "misleading message", *BAD):
        print(f"  {outcome:20s} {counts.get(outcome, 0)}")
    for r in results:
        if r["outcome"] not in ("clean error", "right result"):
            print(f"  {r['outcome']}: [{r['family']}] {r['case']}: {r['detail'][:300]}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 1 if any(r["outcome"] in BAD for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
