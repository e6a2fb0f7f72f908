"""``moto-vib fleet`` on a LocalCluster of 2 workers: SYNTHETIC rides from the test plant (its own M, C, K)
with undeclared wheelbase delays of different lengths, a clean ride and a damaged bag. Each ride's effect
is in fleet.json, the failure is reported without stopping the others, and a rerun skips rides done."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.cli import main
from moto_vib_ros.model import load_model

from support.effect_plants import PLANT_RATE_HZ, shifted, steady_state_plant, write_ride
from support.plants import MultiSine, Plant

pytest.importorskip("distributed")
RATES = {T.ROAD_FRONT: 250.0, T.ROAD_REAR: 250.0, T.IMU_SEAT: 400.0, T.IMU_HEAD: 400.0, T.SEAT_FORCE: 200.0}
SPEED = 9.0


def _ride(path, wheelbase, seed, duration=40.0):
    plant = Plant.paper()
    front = MultiSine.random(np.random.default_rng(seed), f_lo=0.4, f_hi=22.0, n=90, rms_m=4e-3)
    t = np.arange(0.0, duration, 1.0 / PLANT_RATE_HZ)
    rear = shifted(front, wheelbase / SPEED) if wheelbase else front
    out = steady_state_plant(plant, front, rear, t)
    rear_stream = None if wheelbase else front  # a clean ride's rear road is measured; otherwise the model's
    return write_ride(path, plant, out, t, front, rear_stream, RATES, seed, speed=SPEED,
                      label="fleet test ride")


@pytest.fixture(scope="module")
def rides(tmp_path_factory):
    root = tmp_path_factory.mktemp("season")
    truth = {"monday/short_wb": 1.20, "monday/long_wb": 1.40, "tuesday": 1.30}
    for name, wb in truth.items():
        _ride(root / name, wb, seed=len(name))
    broken = _ride(root / "broken", 1.3, seed=4)
    mcap = next(broken.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 3])
    return root, truth


def test_a_fleet_of_rides_on_two_dask_workers(rides, tmp_path, capsys):
    root, truth = rides
    out = tmp_path / "fleet"
    assert main(["fleet", str(root), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    doc = json.loads((out / "fleet.json").read_text())
    by_bag = {r["bag"]: r for r in doc["rides"]}
    assert set(by_bag) == {str(root / k) for k in truth} | {str(root / "broken")}
    for name, wb in truth.items():
        r = by_bag[str(root / name)]
        assert [e["name"] for e in r["effects"]] == ["wheelbase_delay"], r
        p = r["effects"][0]["parameters"]
        assert p["delay_s"] == pytest.approx(wb / SPEED, rel=0.05)
        lo, hi = r["effects"][0]["intervals"]["delay_s"]
        assert lo <= p["delay_s"] <= hi
        assert r["error_after"]["seat_nrmse"] < 0.5 * r["error_before"]["seat_nrmse"]
    broken = by_bag[str(root / "broken")]
    assert broken["verdict"] == "failed" and "damaged bag" in broken["error"]
    s = doc["summary"]
    assert (s["rides"], s["diagnosed"], s["failed"], s["skipped_as_done"]) == (4, 3, 1, 0)
    (wheelbase,) = s["recurring_effects"]
    assert wheelbase["name"] == "wheelbase_delay" and wheelbase["rides"] == 3 and wheelbase["share"] == 1.0
    delays = sorted(wb / SPEED for wb in truth.values())
    assert wheelbase["parameters"]["delay_s"]["median"] == pytest.approx(delays[1], rel=0.05)
    assert wheelbase["parameters"]["delay_s"]["min"] == pytest.approx(delays[0], rel=0.05)
    consensus = load_model(s["consensus_model"])  # a model file like any other
    assert [e.name for e in consensus.effects] == ["wheelbase_delay"]
    rows = list(csv.DictReader((out / "fleet.csv").open()))
    assert len(rows) == 4 and {r["effect"] for r in rows} == {"wheelbase_delay", ""}
    assert (out / "fleet_parameters.png").stat().st_size > 10_000
    for name in truth:
        assert (out / "rides" / name.replace("/", "__") / "augmented_model.yaml").exists()
    # a rerun diagnoses only what is not done (the damaged ride), and says so
    capsys.readouterr()
    assert main(["fleet", str(root), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    again = json.loads((out / "fleet.json").read_text())["summary"]
    assert (again["skipped_as_done"], again["failed"]) == (3, 1)
    assert "3 already done" in capsys.readouterr().out


def test_fleet_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["fleet", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "no bags found" in capsys.readouterr().err
    assert main(["fleet", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["fleet", str(tmp_path), "--out", str(tmp_path / "o"), "--workers", "0"])
    assert exit_.value.code == 2 and "--workers: got '0'" in capsys.readouterr().err


def test_recurring_effects_spread_and_the_circular_mean_of_a_phase():
    from moto_vib_ros.analysis.fleet import recurring_effects

    def ride(bag, phase, force):
        return {"bag": bag, "verdict": "explained", "effects": [
            {"name": "engine_harmonic", "target": "chassis",
             "parameters": {"node": "chassis", "freq_hz": 14.3, "force_n": force, "phase_rad": phase}}]}

    rides = [ride("a", 3.1, 70.0), ride("b", -3.1, 80.0), ride("c", 3.0, 90.0),
             {"bag": "d", "verdict": "failed", "effects": []}]
    (e,) = recurring_effects(rides)
    assert (e["rides"], e["share"]) == (3, 1.0)  # of the diagnosed rides; the failed one does not count
    assert e["parameters"]["force_n"] == {"median": 80.0, "min": 70.0, "max": 90.0, "q25": 75.0, "q75": 85.0,
                                          "rides": 3}
    phase = e["parameters"]["phase_rad"]["median"]  # 3.1, -3.1 and 3.0 rad lie near pi, not near 0
    assert abs(abs(phase) - np.pi) < 0.1


class _Server:
    """A local TCP port that is not a Dask scheduler: it greets with ``banner``, stays silent (None) or,
    with ``tls``, completes a TLS handshake and then stays silent."""

    def __init__(self, banner=None, context=None):
        import socket
        import threading

        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.banner, self.context, self.held = banner, context, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
                if self.context is not None:
                    conn = self.context.wrap_socket(conn, server_side=True)
                if self.banner:
                    conn.sendall(self.banner)
                self.held.append(conn)
            except OSError:
                return

    def close(self):
        self.sock.close()


def _scheduler_refusal(capsys, tmp, address, *extra):
    import time

    start = time.monotonic()
    (tmp / "r").mkdir(exist_ok=True)
    (tmp / "r" / "a.mcap").write_bytes(b"")  # one ride to run; the scheduler is refused before it is read
    code = main(["fleet", str(tmp / "r"), "--out", str(tmp / "o"), "--scheduler", address, "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    return err, time.monotonic() - start


def test_a_scheduler_address_of_another_protocol_or_silent_is_refused_in_its_timeout(tmp_path, capsys):
    ssh = _Server(banner=b"SSH-2.0-OpenSSH_9.6\r\n")  # bytes that read as a frame length of ~4 EiB
    err, _ = _scheduler_refusal(capsys, tmp_path, f"tcp://127.0.0.1:{ssh.port}")
    assert "answers in another protocol (its first bytes b'SSH-2.0-'); expected a Dask scheduler" in err
    silent = _Server()
    err, took = _scheduler_refusal(capsys, tmp_path, f"tcp://127.0.0.1:{silent.port}", "--timeout", "1.5")
    assert "accepted the connection but did not answer within 1.5 s" in err and took < 30
    err, took = _scheduler_refusal(capsys, tmp_path, f"tls://127.0.0.1:{silent.port}", "--timeout", "1.5")
    assert "did not answer within 1.5 s" in err and took < 30
    ssh.close()
    silent.close()
    import socket

    with socket.socket() as free:  # a port bound and let go: nothing listens there
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    err, _ = _scheduler_refusal(capsys, tmp_path, f"tcp://127.0.0.1:{port}")
    assert "cannot connect (Connection refused)" in err


def test_a_tls_scheduler_without_tls_configuration_is_one_line(tmp_path, capsys):
    import shutil
    import ssl
    import subprocess

    if shutil.which("openssl") is None:
        pytest.skip("no openssl to make a certificate")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=localhost", "-days",
                    "1", "-keyout", str(tmp_path / "k.pem"), "-out", str(tmp_path / "c.pem")],
                   check=True, capture_output=True)
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.load_cert_chain(tmp_path / "c.pem", tmp_path / "k.pem")
    server = _Server(context=context)
    err, _ = _scheduler_refusal(capsys, tmp_path, f"tls://127.0.0.1:{server.port}", "--timeout", "3")
    server.close()
    assert "no TLS configuration" in err and "distributed.comm.tls settings" in err


def test_a_real_scheduler_passes_the_probe():
    import gc
    import logging

    from distributed import LocalCluster

    from moto_vib_ros.analysis.fleet import probe_scheduler

    gc.collect()  # no Client of an earlier test may be collected inside this cluster's start (a deadlock)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", scheduler_port=0, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        probe_scheduler(cluster.scheduler_address, 5.0)  # its handshake's length is read, not refused


def test_ctrl_c_stops_a_fleet_in_one_line_and_a_rerun_goes_on(rides, tmp_path):
    import re
    import signal
    import subprocess
    import sys
    import time

    root, _ = rides
    out = tmp_path / "fleet"
    cmd = [sys.executable, "-m", "moto_vib_ros", "fleet", str(root), "--out", str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while not list(out.glob("rides/*/diagnosis.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    done = int(re.search(r"fleet stopped by Ctrl-C: (\d) of 4 rides finished, their results under", err).group(1))
    diagnosed = len(list(out.glob("rides/*/diagnosis.json")))
    assert done == diagnosed + len(list(out.glob("rides/*/error.txt"))) and diagnosed >= 1
    before = {p.parent.name for p in out.glob("rides/*/diagnosis.json")}
    rerun = subprocess.run([*cmd, "--no-figures"], capture_output=True, text=True, check=False, timeout=900)
    assert rerun.returncode == 0 and f"{diagnosed} already done" in rerun.stdout, rerun.stderr
    for ride in out.glob("rides/*/diagnosis.json"):  # the rides of the rerun without their PNGs
        assert bool(list(ride.parent.glob("*.png"))) == (ride.parent.name in before), ride
