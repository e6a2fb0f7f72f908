"""The node's recorder process: same bag as BagRecorder, and what a SIGKILL of either process loses."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from moto_vib_ros import topics as T
from moto_vib_ros.recording.bagio import BagError, message_counts, read_messages
from moto_vib_ros.recording.recorder_process import RecorderProcess
from moto_vib_ros.recording.recover import recover_bag
from moto_vib_ros.synthetic.sample_bags import message_for

from support.messages import serialize

TOPICS = {T.ROAD_FRONT: T.INPUT_TYPES[T.ROAD_FRONT], T.SEAT_FORCE: T.INPUT_TYPES[T.SEAT_FORCE]}


def _msg(topic: str, t: float, v: float) -> bytes:
    return serialize(message_for(topic, t, v), T.INPUT_TYPES[topic])


def test_every_message_reaches_the_bag_in_order(tmp_path):
    bag = tmp_path / "bag"
    rec = RecorderProcess(bag, TOPICS, split_duration_s=1.0)
    assert (bag / "metadata.yaml").exists()  # the child opened the bag before the constructor returned
    for k in range(3000):
        t = k / 1000
        rec.write(T.ROAD_FRONT, round(t * 1e9), _msg(T.ROAD_FRONT, t, k * 1e-6))
        if k % 3 == 0:
            rec.write(T.SEAT_FORCE, round(t * 1e9), _msg(T.SEAT_FORCE, t, 700.0 + k))
    rec.close()
    assert rec.messages_written == 4000 and rec.error == "" and rec.n_files == 3
    assert message_counts(bag) == {T.ROAD_FRONT: 3000, T.SEAT_FORCE: 1000}
    road = [(t, m.point.z) for _, _, t, m in read_messages(bag, [T.ROAD_FRONT])]
    assert [t for t, _ in road] == [round(k / 1000 * 1e9) for k in range(3000)]
    assert road[-1][1] == pytest.approx(2999e-6)
    with pytest.raises(BagError, match="closed"):
        rec.write(T.ROAD_FRONT, 0, b"")


def test_blocks_written_at_once_reach_the_bag_in_order(tmp_path):
    """write_many (the node's block path: one log time per block) keeps every message and its order."""
    bag = tmp_path / "bag"
    rec = RecorderProcess(bag, TOPICS)
    for k0 in range(0, 3000, 64):
        ks = range(k0, min(k0 + 64, 3000))
        rec.write_many(T.ROAD_FRONT, round(k0 * 1e6), [_msg(T.ROAD_FRONT, k / 1000, k * 1e-6) for k in ks])
    rec.close()
    assert rec.messages_written == 3000 and message_counts(bag)[T.ROAD_FRONT] == 3000
    z = [m.point.z for _, _, _, m in read_messages(bag, [T.ROAD_FRONT])]
    assert z == pytest.approx([k * 1e-6 for k in range(3000)], rel=0, abs=1e-15)
    with pytest.raises(BagError, match="closed"):
        rec.write_many(T.ROAD_FRONT, 0, [b""])


def test_the_idle_wait_deadline_is_the_batch_hand_over(tmp_path):
    # The node's input thread waits at most seconds_until_due() while idle, then calls flush_if_due().
    rec = RecorderProcess(tmp_path / "bag", TOPICS)
    rec.flush()
    assert rec.seconds_until_due() == float("inf")  # nothing buffered: no deadline
    rec.write(T.ROAD_FRONT, 0, _msg(T.ROAD_FRONT, 0.0, 0.0))
    left = rec.seconds_until_due()
    assert 0.0 < left <= rec.send_period
    time.sleep(left + 0.01)
    assert rec.seconds_until_due() == 0.0
    rec.flush_if_due()
    assert rec.seconds_until_due() == float("inf")
    rec.close()
    assert message_counts(tmp_path / "bag")[T.ROAD_FRONT] == 1


def test_refuses_an_existing_directory(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(BagError, match="exists already"):
        RecorderProcess(tmp_path / "x", TOPICS)


def test_a_dead_recorder_is_reported_not_hidden(tmp_path):
    rec = RecorderProcess(tmp_path / "bag", TOPICS)
    rec._proc.kill()
    rec._proc.wait()
    with pytest.raises(BagError, match="recorder process is gone"):
        for k in range(2000):  # the next hand-over (within send_period_s) finds the socket closed
            rec.write(T.ROAD_FRONT, k, _msg(T.ROAD_FRONT, k / 1000, 0.0))
            time.sleep(0.0005)
    for k in range(5000):  # later writes are counted as lost, not kept in memory
        with pytest.raises(BagError):
            rec.write(T.ROAD_FRONT, k, b"x")
            rec.flush()
    assert rec.messages_lost >= 5000 and len(rec._buffer) == 0
    rec.close(timeout=5.0)


WRITER = textwrap.dedent("""
    import sys, time
    from moto_vib_ros.recording.recorder_process import RecorderProcess
    from moto_vib_ros.recording.bagio import TYPESTORE
    from moto_vib_ros.synthetic.sample_bags import message_for
    def serialize(msg, msgtype):  # rosbags' serializer, as support.messages
        return bytes(TYPESTORE.serialize_cdr(msg, msgtype))
    rec = RecorderProcess(sys.argv[1], {"/road/front": "geometry_msgs/msg/PointStamped"},
                          split_duration_s=2.0, flush_period_s=0.5)
    print(rec._proc.pid, flush=True)
    while True:
        t = time.time()
        rec.write("/road/front", time.time_ns(), serialize(message_for("/road/front", t, 0.001),
                  "geometry_msgs/msg/PointStamped"))
        time.sleep(0.001)
""")


def _start_writer(bag) -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(bag)], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    time.sleep(3.0)  # crosses a file rotation
    return proc, child


def _wait_gone(pid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_node_killed_recorder_finishes_the_bag(tmp_path):
    """SIGKILL of the writing process alone: the recorder writes what it was sent and closes the bag."""
    bag = tmp_path / "killed"
    proc, child = _start_writer(bag)
    killed_at = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert _wait_gone(child, 10.0), "the recorder did not finish after its node died"
    report = recover_bag(bag)
    assert all(f["complete"] for f in report["files"].values()), report  # closed properly, nothing to salvage
    last = max(t for _, _, t, _ in read_messages(bag))
    print(f"RECORDER node killed: bag closed by the recorder, last {(killed_at - last) / 1e9:.3f} s lost")
    assert killed_at - last <= 200_000_000, f"lost {(killed_at - last) / 1e9:.3f} s"  # ~send_period_s


def test_both_killed_loses_at_most_one_second(tmp_path):
    bag = tmp_path / "killed"
    proc, child = _start_writer(bag)
    killed_at = time.time_ns()
    os.kill(child, signal.SIGKILL)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert _wait_gone(child, 10.0)
    report = recover_bag(bag)
    assert report["message_count"] > 1000 and len(report["files"]) >= 2
    last = max(t for _, _, t, _ in read_messages(bag))
    lost = (killed_at - last) / 1e9
    print(f"RECORDER both killed: salvaged {report['message_count']} messages, last {lost:.3f} s lost")
    assert killed_at - last <= 1_000_000_000, f"lost {(killed_at - last) / 1e9:.2f} s"


def test_a_starved_recorder_holds_at_most_max_backlog_s(tmp_path):
    """The recorder stopped (SIGSTOP: a child that gets no CPU) while messages arrive at 4x real time: the
    node waits for it once the socket holds max_backlog_s of log time, never longer than BACKLOG_WAIT_S a
    time, and a SIGKILL of the recorder then loses at most that, its flush period and one hand-over."""
    from moto_vib_ros.recording.recorder_process import BACKLOG_WAIT_S

    rec = RecorderProcess(tmp_path / "starved", {T.ROAD_FRONT: T.INPUT_TYPES[T.ROAD_FRONT]}, flush_period_s=0.5)
    child = rec._proc.pid
    t_ns, step = 10**18, 4_000_000  # a sample every ms of wall time, 4 ms of log time (replay at rate 4)
    worst_write, backlog = 0.0, []
    end = time.monotonic() + 4.0
    os.kill(child, signal.SIGSTOP)
    stopped_until = time.monotonic() + 1.5
    while time.monotonic() < end:
        if stopped_until and time.monotonic() > stopped_until:
            os.kill(child, signal.SIGCONT)
            stopped_until = 0.0
        t_ns += step
        start = time.monotonic()
        rec.write(T.ROAD_FRONT, t_ns, _msg(T.ROAD_FRONT, t_ns * 1e-9, 0.001))
        worst_write = max(worst_write, time.monotonic() - start)
        backlog.append(rec.backlog_ns())
        time.sleep(0.001)
    sent_ns = t_ns - len(rec._buffer) * step  # what was handed over (the rest is in the node's batch)
    os.kill(child, signal.SIGKILL)
    rec._proc.wait(timeout=10)
    report = recover_bag(tmp_path / "starved")
    last = max(t for _, _, t, _ in read_messages(tmp_path / "starved"))
    print(f"RECORDER starved 1.5 s: {rec.backlog_waits} waits ({rec.backlog_wait_s:.2f} s), longest write "
          f"{worst_write * 1e3:.0f} ms, largest backlog {max(backlog) / 1e9:.3f} s, lost on SIGKILL "
          f"{(sent_ns - last) / 1e9:.3f} s of log time, {report['message_count']} messages salvaged")
    assert rec.backlog_waits > 0 and worst_write <= BACKLOG_WAIT_S + 0.1
    hand_over_ns = int(1.5 * rec.send_period * 1e9 * 4)  # one batch (50 ms at 4x), with room for scheduling
    assert max(backlog) <= rec.max_backlog_ns + hand_over_ns  # the socket never held more
    assert sent_ns - last <= rec.max_backlog_ns + 500_000_000 + hand_over_ns  # + the flush period (log time)


FULL_DISK = textwrap.dedent("""
    import resource, signal, sys, time
    from moto_vib_ros.recording.recorder_process import RecorderProcess
    from moto_vib_ros.recording.bagio import BagError
    from moto_vib_ros.recording.bagio import TYPESTORE
    from moto_vib_ros.synthetic.sample_bags import message_for
    def serialize(msg, msgtype):  # rosbags' serializer, as support.messages
        return bytes(TYPESTORE.serialize_cdr(msg, msgtype))
    # a file-size limit the child inherits: its writes fail with EFBIG, as on a device that is full
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    rec = RecorderProcess(sys.argv[1], {"/road/front": "geometry_msgs/msg/PointStamped"}, flush_period_s=0.1)
    raised = 0
    for k in range(60_000):
        try:
            rec.write("/road/front", 1_700_000_000_000_000_000 + k * 1_000_000,
                      serialize(message_for("/road/front", 1.7e9 + k / 1000, 0.001 * (k % 97)),
                                "geometry_msgs/msg/PointStamped"))
        except BagError:
            raised += 1
    rec.close(timeout=20.0)
    print(raised, rec.messages_lost, repr(rec.error))
""")


@pytest.mark.skipif(not hasattr(signal, "SIGXFSZ"), reason="no file-size limit here")
def test_a_recorder_on_a_full_disk_says_so_once_without_a_traceback(tmp_path):
    run = subprocess.run([sys.executable, "-c", FULL_DISK, str(tmp_path / "bag")], capture_output=True, text=True,
                         check=False, timeout=120)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    raised, lost, error = run.stdout.split(maxsplit=2)
    assert int(raised) > 0 and int(lost) > 0, run.stdout  # every message after the failure is counted as lost
    assert "recording failed" in error and "File too large" in error, error


@pytest.mark.parametrize(("prefix", "synthetic"), [("synthetic_", True), ("lab_", False)])
def test_a_ride_recorded_from_synthetic_inputs_stays_synthetic(tmp_path, prefix, synthetic):
    """Inputs whose frame ids are the SYNTHETIC sample bags' (``synthetic_*``) mark the recording
    SYNTHETIC in its metadata, as soon as they arrive; a lab's frames do not."""
    from moto_vib_ros.recording.bagio import read_custom_data
    from moto_vib_ros.recording.contract_bag import encode_contract
    from moto_vib_ros.recording.dataset import load_bag

    bag = tmp_path / "bag"
    rec = RecorderProcess(bag, TOPICS)
    for k in range(200):
        rec.write(T.ROAD_FRONT, round(k * 1e7), encode_contract(T.ROAD_FRONT, k / 100, 1e-3 * k, prefix))
    rec.flush()
    deadline = time.monotonic() + 10
    while synthetic and read_custom_data(bag).get("synthetic") != "true" and time.monotonic() < deadline:
        time.sleep(0.05)  # the child marks the bag on the batch it writes
    assert (read_custom_data(bag).get("synthetic") == "true") is synthetic  # while recording
    rec.close()
    assert load_bag(bag).synthetic is synthetic
