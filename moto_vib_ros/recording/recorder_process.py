"""The node's recorder in a process of its own: the live sample path only hands bytes over.

Writing one message to MCAP costs ~15 us of Python (record framing, chunk index) - four times per
input sample, more than the model itself. :class:`RecorderProcess` keeps the
:class:`~moto_vib_ros.recording.bagio.BagRecorder` in a child process
(``python -m moto_vib_ros.recording.recorder_process``) and sends it batches of
``(topic, log time, bytes)`` over a socket pair, at least every ``send_period_s``; the child writes them
on the other core.

Crash safety (what a SIGKILL loses):

* the node killed, the recorder alive: the child reads what the socket holds, then closes the bag
  properly (summary and metadata) - at most the last ``send_period_s`` is lost;
* both killed: the bag needs ``moto-vib recover``; at most ``send_period_s``, plus ``max_backlog_s`` of
  log time in the socket, plus the child's ``flush_period_s`` (wall or log time, whichever comes first)
  is lost: the child reports the newest log time it has written, and when what the node sent is
  further ahead than ``max_backlog_s`` the node waits for it (up to ``BACKLOG_WAIT_S`` a time, counted
  in ``backlog_waits``), so a starved recorder never holds seconds in the socket.

The child ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group): it stops when the
node closes the socket, after writing everything it was sent. It runs at nice ``RECORDER_NICE``: its
MCAP bursts must not delay the node's input thread. Back-pressure, not loss: when the child falls
behind, the node waits (above), and its inputs queue meanwhile in DDS (what overflows there is counted
as lost, ``live/accounting.py``).
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from moto_vib_ros.recording.bagio import BagError, BagRecorder

SEND_PERIOD_S = 0.05  # batch hand-over period [s] (what a SIGKILL of the node alone can lose)
SEND_BATCH = 1024  # hand over at least this often [messages]
SOCKET_BUFFER_BYTES = 4 * 2**20
RECORDER_NICE = 5  # below the node, above starving: at 10 it fell seconds behind with the 2 cores busy
START_TIMEOUT_S = 30.0
MAX_BACKLOG_S = 0.25  # log time sent to the child but not yet written by it (what the socket holds)
BACKLOG_WAIT_S = 0.25  # the longest the node waits for the recorder at once (it must never hang on it)


class RecorderProcess:
    """A :class:`~moto_vib_ros.recording.bagio.BagRecorder` run by a child process; same ``write`` interface.

    Parameters
    ----------
    path : the bag directory (must not exist yet).
    topics : ``{topic: message type}`` of everything that will be written.
    split_duration_s, split_size_bytes, flush_period_s : as :class:`~moto_vib_ros.recording.bagio.BagRecorder`.
    send_period_s : hand buffered messages to the child at least this often [s].
    max_backlog_s : wait for the child when it is this far behind in log time [s] (at least ``send_period_s``).
    """

    def __init__(self, path: str | Path, topics: dict[str, str], split_duration_s: float = 60.0,
                 split_size_bytes: int = 256 * 2**20, flush_period_s: float = 0.5,
                 send_period_s: float = SEND_PERIOD_S, max_backlog_s: float = MAX_BACKLOG_S) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: bag directory exists already; expected a new path")
        self._topic_index = {t: i for i, t in enumerate(topics)}
        self.send_period = float(send_period_s)
        self.max_backlog_ns = int(1e9 * max(max_backlog_s, send_period_s))
        self._sent_ns: int | None = None  # newest log time sent to the child
        self.written_ns: int | None = None  # newest log time the child has written
        self.backlog_waits = 0  # times the node waited for the recorder
        self.backlog_wait_s = 0.0
        config = {"path": str(self.path), "topics": dict(topics), "split_duration_s": split_duration_s,
                  "split_size_bytes": int(split_size_bytes), "flush_period_s": flush_period_s}
        ours, theirs = socket.socketpair()
        for s in (ours, theirs):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER_BYTES)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER_BYTES)
        self._proc = subprocess.Popen([sys.executable, "-m", "moto_vib_ros.recording.recorder_process",
                                       str(theirs.fileno()), json.dumps(config)], pass_fds=(theirs.fileno(),))
        theirs.close()
        self._conn = Connection(ours.detach())
        self._buffer: list[tuple[int, int, bytes]] = []
        self._first_ns: int | None = None
        self._last_send = time.monotonic()
        self.messages_written = 0  # acknowledged by the child
        self.messages_lost = 0  # handed over after the child died
        self.n_files = 0
        self.error = ""
        self.closed = False
        if not self._conn.poll(START_TIMEOUT_S):
            self._proc.kill()
            raise BagError(f"{self.path}: the recorder process did not start within {START_TIMEOUT_S:g} s")
        reply = self._receive()
        if reply is None or reply[0] != "ready":
            raise BagError(f"{self.path}: the recorder process failed to open the bag ({self.error or reply})")

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Queue one serialized message received (or stamped) at ``t_ns``; sent with the next batch."""
        self.write_many(topic, t_ns, [data])

    def write_many(self, topic: str, t_ns: int, datas: list[bytes]) -> None:
        """:meth:`write` for several messages of one topic logged at one time (a live block)."""
        if self.closed:
            raise BagError(f"{self.path}: recorder is closed")
        if self._first_ns is None:
            self._first_ns = t_ns
        i = self._topic_index[topic]
        self._buffer.extend([(i, t_ns, d) for d in datas])
        if len(self._buffer) >= SEND_BATCH or time.monotonic() - self._last_send >= self.send_period:
            self.flush()

    def seconds_until_due(self) -> float:
        """How long the buffered messages may still wait before ``flush_if_due`` hands them over [s]."""
        if not self._buffer:
            return math.inf
        return max(0.0, self.send_period - (time.monotonic() - self._last_send))

    def flush_if_due(self) -> None:
        """Hand over a batch that has waited ``send_period_s`` (call it while the node is idle)."""
        if self.seconds_until_due() == 0.0:
            self.flush()

    def flush(self) -> None:
        """Hand the buffered messages to the child now; collect its acknowledgements."""
        self._last_send = time.monotonic()
        while self._conn.poll(0):
            if self._receive() is None:
                break
        if self.error:  # nothing can record them any more: count them, keep memory flat
            self.messages_lost += len(self._buffer)
            self._buffer.clear()
            raise BagError(self.error)
        if not self._buffer:
            return
        batch, self._buffer = self._buffer, []
        newest = max(t for _, t, _ in batch)
        self._sent_ns = newest if self._sent_ns is None else max(self._sent_ns, newest)
        try:
            self._conn.send(batch)
        except OSError as exc:
            self.error = f"{self.path}: the recorder process is gone ({exc}; exit code {self._proc.poll()})"
            self.messages_lost += len(batch)
            raise BagError(self.error) from exc
        self._bound_backlog()

    def backlog_ns(self) -> int:
        """Log time sent to the child but not yet written by it [ns] (what the socket holds)."""
        if self._sent_ns is None:
            return 0
        return max(0, self._sent_ns - (self.written_ns if self.written_ns is not None else self._first_ns))

    def _bound_backlog(self) -> None:
        """Wait for the child's reports while it is more than ``max_backlog_s`` behind (at most BACKLOG_WAIT_S)."""
        if self.backlog_ns() <= self.max_backlog_ns:
            return
        start = time.monotonic()
        self.backlog_waits += 1
        while self.backlog_ns() > self.max_backlog_ns and not self.error:
            left = BACKLOG_WAIT_S - (time.monotonic() - start)
            if left <= 0 or not self._conn.poll(left):
                break
            self._receive()
        self.backlog_wait_s += time.monotonic() - start

    def _receive(self) -> tuple[Any, ...] | None:
        try:
            msg = self._conn.recv()
        except (EOFError, OSError):
            self.error = self.error or f"{self.path}: the recorder process is gone (exit code {self._proc.poll()})"
            return None
        if msg[0] == "stats":
            self.messages_written, self.n_files = msg[1], msg[2]
            self.written_ns = msg[3]  # the child's running maximum (None before its first message)
        elif msg[0] == "error":
            self.error = self.error or msg[1]  # the first failure is the cause; a failed close follows from it
        return msg

    def close(self, timeout: float = 60.0) -> None:
        """Send what is left, let the child finish the bag, wait for it."""
        if self.closed:
            return
        self.closed = True
        try:
            if self._buffer and not self.error:
                self._conn.send(self._buffer)
            self._buffer = []
            self._conn.send(("close",))
            deadline = time.monotonic() + timeout
            while self._conn.poll(max(0.0, deadline - time.monotonic())):
                msg = self._receive()
                if msg is None or msg[0] == "closed":
                    break
        except OSError as exc:
            self.error = self.error or f"{self.path}: the recorder process is gone ({exc})"
        finally:
            self._conn.close()
            try:
                self._proc.wait(timeout=max(1.0, timeout))
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self.error = self.error or f"{self.path}: the recorder process did not finish within {timeout:g} s"


SYNTHETIC_FRAME = b"synthetic_"  # the frame-id prefix of the SYNTHETIC sample bags' messages (samples.py)


def _synthetic_frame(data: bytes) -> bool:
    """Whether a CDR message's ``header.frame_id`` (after encapsulation, stamp and string length) is a
    SYNTHETIC sample's."""
    return data[16:16 + len(SYNTHETIC_FRAME)] == SYNTHETIC_FRAME


def _serve(conn: Connection, config: dict[str, Any]) -> int:
    """The child: open the bag, write every batch received, close the bag on 'close' or end of file."""
    try:
        rec = BagRecorder(config["path"], split_duration_s=config["split_duration_s"],
                          split_size_bytes=config["split_size_bytes"], flush_period_s=config["flush_period_s"])
        topics = list(config["topics"].items())
        for topic, msgtype in topics:
            rec.add_topic(topic, msgtype)
    except Exception as exc:  # noqa: BLE001 - reported to the node, which names it
        conn.send(("error", f"{config['path']}: cannot record ({exc})"))
        return 1
    conn.send(("ready",))
    names = [t for t, _ in topics]
    status = 0
    try:
        while True:
            try:
                if not conn.poll(config["flush_period_s"]):
                    rec.flush()  # the node is quiet: what arrived reaches the disk all the same
                    continue
                msg = conn.recv()
            except (EOFError, OSError):  # the node died: keep what arrived
                break
            if isinstance(msg, tuple) and msg and msg[0] == "close":
                break
            rec.write_batch([(names[i], t_ns, data) for i, t_ns, data in msg])
            if "synthetic" not in rec.custom and any(_synthetic_frame(data) for _, _, data in msg[:64]):
                rec.mark("synthetic", "true")  # a ride recorded from SYNTHETIC inputs is SYNTHETIC too
            try:
                conn.send(("stats", rec.messages_written, len(rec.files), rec.newest_t_ns))
            except OSError:
                pass  # the node is gone; go on writing what the socket still holds
    except Exception as exc:  # noqa: BLE001 - e.g. a full disk: say so, then close what was written
        status = 1
        try:
            conn.send(("error", f"{config['path']}: recording failed ({exc})"))
        except OSError:
            pass
    finally:
        try:
            rec.close()
        except Exception as exc:  # noqa: BLE001 - a full disk again at the footer: said once, never a traceback
            status = 1
            try:
                conn.send(("error", f"{config['path']}: closing the bag failed ({exc}); it needs moto-vib recover"))
            except OSError:
                pass
        try:
            conn.send(("stats", rec.messages_written, len(rec.files), rec.newest_t_ns))
            conn.send(("closed",))
        except OSError:
            pass
    return status


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the node decides when recording ends
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    os.nice(RECORDER_NICE)
    conn = Connection(int(args[0]))
    return _serve(conn, json.loads(args[1]))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
