"""``moto-vib fleet DIR --out OUT``: diagnose every ride under a folder, one Dask task per ride.

A season of rides is many independent diagnoses: each ride is one task on Dask distributed (the
optional extra ``[fleet]``), on a :class:`~distributed.LocalCluster` of ``workers`` processes bound to
localhost, or on a lab's scheduler at ``scheduler`` (Dask's own configuration supplies its security,
e.g. ``distributed.comm.tls.*`` for a ``tls://`` address). Workers read the bags by path (a shared
filesystem for a remote cluster) and send the results back; this process writes them, as they
arrive, under ``OUT/rides/<ride>/`` (``diagnosis.json``, ``report.md``, figures, the augmented model).
A ride that fails is reported with its one-line error and the others go on; a rerun skips every ride
whose ``diagnosis.json`` is there. At the end ``OUT/fleet.json`` holds every ride and a summary of the
effects that recur (how often, the spread of their parameters, and a consensus augmented model of
the effects found in at least half the diagnosed rides, at their median parameters), ``OUT/fleet.csv``
one row per ride and effect, and ``OUT/fleet_parameters.png`` the spread.
"""

from __future__ import annotations

import csv
import gc
import hashlib
import json
import os
import socket
import ssl
import struct
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from moto_vib_ros.errors import MotoVibError
from moto_vib_ros.outputs import json_text

CONNECT_TIMEOUT_S = 20.0  # a scheduler's connect and handshake
FRAME_HEADER_BYTES = 8  # a Dask TCP comm message starts with its length, a little-endian uint64
HANDSHAKE_MAX_BYTES = 2**24  # a scheduler's handshake is a few hundred bytes
CONSENSUS_SHARE = 0.5  # an effect in at least this share of the diagnosed rides enters the consensus model
METRICS = ("seat_nrmse", "head_nrmse", "force_nrmse", "sth_eps", "am_eps")


class FleetError(MotoVibError):
    """A fleet that cannot start (no rides, no Dask, a scheduler that does not answer)."""


def _walk(root: Path) -> Iterator[tuple[Path, list[str]]]:
    """(folder, file names) under ``root``, following folder symlinks (a season gathered by links) and
    entering each real folder once, so a link back up the tree is no endless loop."""
    seen: set[tuple[int, int]] = set()
    for folder, dirs, files in os.walk(root, followlinks=True):
        st = os.stat(folder)
        if (st.st_dev, st.st_ino) in seen:
            dirs[:] = []
            continue
        seen.add((st.st_dev, st.st_ino))
        dirs.sort()
        yield Path(folder), files


def find_rides(root: str | Path) -> list[Path]:
    """Every bag under ``root``: rosbag2 folders (``metadata.yaml``) and ``.mcap`` files outside them.
    Folder symlinks are followed; a folder reached twice (a link loop, two links to one ride) counts once."""
    root = Path(root)
    if not root.is_dir():
        raise FleetError(f"{root}: no such folder; expected a folder of bags")
    folders: list[Path] = []
    loose: list[Path] = []
    for folder, files in _walk(root):
        if any(f in folder.parents or f == folder for f in folders):
            continue
        if "metadata.yaml" in files:
            folders.append(folder)
        else:
            loose.extend(folder / n for n in sorted(files) if n.endswith(".mcap"))
    loose = [p for p in loose if not any(f in p.parents for f in folders)]
    rides = sorted(folders) + sorted(loose)
    if not rides:
        raise FleetError(f"{root}: no bags found; expected rosbag2 folders (metadata.yaml + .mcap) or .mcap files")
    return rides


def ride_key(root: Path, bag: Path) -> str:
    """The ride's readable folder name under ``OUT/rides`` (its path under ``root``, made one name);
    :func:`ride_keys` makes the names of a fleet distinct."""
    rel = bag.relative_to(root) if bag != root else Path(bag.name)
    return "__".join(rel.parts) or bag.name


def ride_keys(root: Path, rides: list[Path]) -> dict[str, Path]:
    """One distinct folder name per ride. Rides whose readable names collide (``a/b`` and ``a__b``)
    each get a suffix from a hash of their path under ``root``, the same on every rerun."""
    names = [ride_key(root, b) for b in rides]
    counts = Counter(names)
    keys: dict[str, Path] = {}
    for readable, bag in zip(names, rides, strict=True):
        rel = bag.relative_to(root).as_posix() if bag != root else bag.name
        key = readable if counts[readable] == 1 else f"{readable}-{hashlib.sha1(rel.encode()).hexdigest()[:8]}"
        keys[key] = bag
    return keys


def diagnose_ride(bag: str, model_path: str | None, figures: bool = True) -> dict[str, Any]:
    """One task (runs on a worker): ``{"files": {name: bytes}}`` of the diagnosis, or ``{"error": line}``."""
    from moto_vib_ros.analysis.diagnose import make_diagnosis_report
    from moto_vib_ros.model import load_model

    try:
        model = load_model(model_path)
        with tempfile.TemporaryDirectory() as tmp:
            make_diagnosis_report(bag, tmp, model, model_path, show_progress=False, figures=figures)
            return {"files": {p.name: p.read_bytes() for p in Path(tmp).iterdir() if p.is_file()}}
    except Exception as exc:  # noqa: BLE001 - one ride's failure is reported, the fleet goes on
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return {"error": text[:300]}


def _client(workers: int, scheduler: str | None, timeout_s: float = CONNECT_TIMEOUT_S) -> tuple[Any, Any]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise FleetError("moto-vib fleet needs Dask distributed: pip install -e '.[fleet]' "
                         "(or pip install 'dask[distributed]')") from None
    import logging

    if scheduler:
        probe_scheduler(scheduler, timeout_s)
        try:
            return Client(scheduler, timeout=f"{timeout_s}s"), None  # security from Dask's configuration
        except TypeError as exc:  # distributed's word for a tls:// address without a TLS context
            error = FleetError(f"--scheduler {scheduler}: no TLS configuration ({str(exc).split('(')[0].strip()}); "
                               "expected Dask's distributed.comm.tls settings (ca-file, client cert and key)")
        except (OSError, TimeoutError, ValueError) as exc:
            error = FleetError(f"--scheduler {scheduler}: no Dask scheduler answered ({exc}); expected an address "
                               "such as tcp://host:8786 or tls://host:8786")
        # the half-made Client closes now: collected later, inside another cluster's start, it deadlocks that
        # start (distributed's loop runner, seen as a hung LocalCluster in the same process)
        gc.collect()
        raise error
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def probe_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse an address that is not a Dask scheduler before distributed talks to it: the connect and
    the first 8 bytes (a Dask comm's frame length, sent by the scheduler unasked) within ``timeout_s``;
    for ``tls://`` a TLS handshake within it. Another protocol's bytes read as a frame length ask for
    exabytes, and a port that accepts but never answers would hang."""
    scheme, _, rest = address.rpartition("://")
    scheme = scheme or "tcp"
    if scheme not in ("tcp", "tls"):
        return  # inproc://, ucx://, ws://: distributed's own checks
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit():
        raise FleetError(f"--scheduler {address}: expected an address such as tcp://host:8786 or tls://host:8786")
    try:
        sock = socket.create_connection((host, int(port)), timeout=timeout_s)
    except OSError as exc:
        raise FleetError(f"--scheduler {address}: cannot connect ({exc.strerror or exc}); expected a Dask "
                         "scheduler listening there") from None
    with sock:
        sock.settimeout(timeout_s)
        try:
            if scheme == "tls":
                context = ssl.create_default_context()
                context.check_hostname, context.verify_mode = False, ssl.CERT_NONE  # a probe of the protocol only
                with context.wrap_socket(sock, server_hostname=host):
                    return
            head = b""
            while len(head) < FRAME_HEADER_BYTES:
                chunk = sock.recv(FRAME_HEADER_BYTES - len(head))
                if not chunk:
                    raise FleetError(f"--scheduler {address}: closed the connection without a word; expected a "
                                     "Dask scheduler's handshake")
                head += chunk
        except TimeoutError:
            raise FleetError(f"--scheduler {address}: accepted the connection but did not answer within "
                             f"{timeout_s:g} s; expected a Dask scheduler's handshake") from None
        except (ssl.SSLError, OSError) as exc:
            raise FleetError(f"--scheduler {address}: no TLS handshake ({exc}); expected a Dask scheduler "
                             "serving tls://") from None
    (length,) = struct.unpack("<Q", head)
    if length > HANDSHAKE_MAX_BYTES:
        raise FleetError(f"--scheduler {address}: answers in another protocol (its first bytes {head!r}); expected "
                         "a Dask scheduler (the port of another service?)")


def fleet(root: str | Path, out: str | Path, workers: int = 2, scheduler: str | None = None,
          model_path: str | None = None, progress: Callable[[str], None] | None = None,
          timeout_s: float = CONNECT_TIMEOUT_S, figures: bool = True) -> dict[str, Any]:
    """Diagnose every ride under ``root`` on Dask; write and return the fleet summary (``fleet.json``);
    ``figures``: each ride's figures too."""
    root, out = Path(root), Path(out)
    rides = find_rides(root)
    if out.exists() and not out.is_dir():
        raise FleetError(f"{out}: is a file; expected a folder for the fleet's results")
    keys = ride_keys(root, rides)
    todo = {k: b for k, b in keys.items() if not (out / "rides" / k / "diagnosis.json").exists()}
    (out / "rides").mkdir(parents=True, exist_ok=True)
    if todo:
        client, cluster = _client(workers, scheduler, timeout_s)
        try:
            from distributed import as_completed

            futures = {client.submit(diagnose_ride, str(b), model_path, figures, key=f"diagnose-{k}", pure=False): k
                       for k, b in todo.items()}
            for fut in as_completed(futures):
                k = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # noqa: BLE001 - a worker that died (memory, a crash): this ride failed
                    res = {"error": f"the Dask worker failed ({type(exc).__name__}: {str(exc)[:200]})"}
                ride_dir = out / "rides" / k
                ride_dir.mkdir(parents=True, exist_ok=True)
                if "error" in res:
                    (ride_dir / "error.txt").write_text(res["error"] + "\n")
                else:
                    (ride_dir / "error.txt").unlink(missing_ok=True)
                    for name, data in sorted(res["files"].items(), key=lambda kv: kv[0] == "diagnosis.json"):
                        (ride_dir / name).write_bytes(data)  # diagnosis.json last: its presence means done
                if progress is not None:
                    progress(k)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    return write_summary(root, out, keys, len(keys) - len(todo), model_path)


def _ride_entry(root: Path, out: Path, key: str, bag: Path) -> dict[str, Any]:
    ride_dir = out / "rides" / key
    entry: dict[str, Any] = {"bag": str(bag), "results": str(ride_dir)}
    doc_path = ride_dir / "diagnosis.json"
    if not doc_path.exists():
        err = (ride_dir / "error.txt").read_text().strip() if (ride_dir / "error.txt").exists() else "not run"
        return {**entry, "verdict": "failed", "error": err, "effects": [], "error_before": {}, "error_after": {}}
    doc = json.loads(doc_path.read_text())
    effects = [{"name": e["name"], "target": e["target"], "parameters": e["parameters"],
                "intervals": e.get("intervals", {})} for e in doc["effects"]]
    return {**entry, "verdict": doc["verdict"], "effects": effects, "error_before": doc["error_before"],
            "error_after": doc["error_after"], "synthetic": doc.get("synthetic", False)}


def recurring_effects(rides: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per effect and target: in how many diagnosed rides it was found, and the spread of each parameter."""
    diagnosed = [r for r in rides if r["verdict"] != "failed"]
    groups: dict[tuple[str, str | None], list[dict[str, Any]]] = {}
    for r in diagnosed:
        for e in r["effects"]:
            groups.setdefault((e["name"], e["target"]), []).append({**e, "bag": r["bag"]})
    out = []
    for (name, target), found in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        numeric = sorted({k for e in found for k, v in e["parameters"].items() if _numeric(v)})
        fields = {k: v for k, v in found[0]["parameters"].items() if not _numeric(v)}  # the target, same in all
        spread = {}
        for p in numeric:
            vals = np.array([e["parameters"][p] for e in found if p in e["parameters"]], float)
            q25, med, q75 = np.percentile(vals, [25, 50, 75])
            if _circular(name, p):  # an angle: its circular mean stands for the middle (a median wraps wrongly)
                med = float(np.angle(np.mean(np.exp(1j * vals))))
            spread[p] = {"median": float(med), "min": float(vals.min()), "max": float(vals.max()),
                         "q25": float(q25), "q75": float(q75), "rides": int(vals.size)}
        out.append({"name": name, "target": target, "fields": fields, "rides": len(found),
                    "share": len(found) / max(len(diagnosed), 1), "parameters": spread,
                    "found_in": [e["bag"] for e in found]})
    return out


def _numeric(value: Any) -> bool:
    """A fitted number (not a target name, a pair of ends or a flag)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def _circular(effect: str, parameter: str) -> bool:
    from moto_vib_ros.model.effects import EFFECT_TYPES

    par = EFFECT_TYPES[effect].PARAMETERS.get(parameter) if effect in EFFECT_TYPES else None
    return bool(par is not None and par.circular)


def consensus_model(model_path: str | None, recurring: list[dict[str, Any]], path: Path) -> tuple[str | None, list]:
    """The model with every effect found in at least :data:`CONSENSUS_SHARE` of the rides, at its median
    parameters (validated like any model file); its path, or None when no effect recurs that often."""
    from moto_vib_ros.model import load_model, save_model
    from moto_vib_ros.model.effects import EFFECT_TYPES
    from moto_vib_ros.model.files import model_from_dict, model_to_dict

    chosen = [r for r in recurring if r["share"] >= CONSENSUS_SHARE]
    seen_once: set[str] = set()
    effects = []
    for r in chosen:  # effects that may appear once per model keep their most frequent instance
        if EFFECT_TYPES[r["name"]].ONCE and r["name"] in seen_once:
            continue
        seen_once.add(r["name"])
        effects.append({"effect": r["name"], **r["fields"], **{p: s["median"] for p, s in r["parameters"].items()}})
    if not effects:
        return None, []
    base = load_model(model_path)
    data = model_to_dict(base)
    data["effects"] = list(data.get("effects") or []) + effects
    data["name"] = f"{base.name}+fleet_consensus"
    model = model_from_dict(data, str(path))
    return str(save_model(model, path)), effects


def write_summary(root: Path, out: Path, keys: dict[str, Path], skipped: int,
                  model_path: str | None = None) -> dict[str, Any]:
    from moto_vib_ros.analysis.figures import plot_fleet_parameters

    rides = [_ride_entry(root, out, k, b) for k, b in keys.items()]
    recurring = recurring_effects(rides)
    consensus, effects = consensus_model(model_path, recurring, out / "consensus_model.yaml")
    verdicts: dict[str, int] = {}
    for r in rides:
        verdicts[r["verdict"]] = verdicts.get(r["verdict"], 0) + 1
    figures = []
    if any(r["parameters"] for r in recurring):
        plot_fleet_parameters(recurring, rides, out / "fleet_parameters.png")
        figures.append("fleet_parameters.png")
    doc = {"root": str(root), "rides": rides,
           "summary": {"rides": len(rides), "diagnosed": sum(r["verdict"] != "failed" for r in rides),
                       "failed": sum(r["verdict"] == "failed" for r in rides), "skipped_as_done": skipped,
                       "verdicts": verdicts, "recurring_effects": recurring,
                       "consensus_rule": f"effects found in at least {CONSENSUS_SHARE:.0%} of the diagnosed rides, "
                                         "at their median parameters",
                       "consensus_effects": effects, "consensus_model": consensus},
           "figures": figures}
    (out / "fleet.json").write_text(json_text(doc))
    _write_csv(rides, out / "fleet.csv")
    return doc


def _write_csv(rides: list[dict[str, Any]], path: Path) -> None:
    params = sorted({k for r in rides for e in r["effects"] for k, v in e["parameters"].items() if _numeric(v)})
    head = ["bag", "verdict", "effect", "target", *params, *(f"error_before.{m}" for m in METRICS),
            *(f"error_after.{m}" for m in METRICS), "error"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for r in rides:
            errs = [r["error_before"].get(m) for m in METRICS] + [r["error_after"].get(m) for m in METRICS]
            for e in r["effects"] or [None]:
                vals = [e["parameters"].get(p) if e else None for p in params]
                w.writerow([r["bag"], r["verdict"], e["name"] if e else "", (e["target"] or "") if e else "",
                            *("" if v is None else v for v in vals), *("" if v is None else v for v in errs),
                            r.get("error", "")])
