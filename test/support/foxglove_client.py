"""A real WebSocket client of the Foxglove protocol (websockets), for the tests of the node's server:
connects, reads serverInfo and the advertised channels, subscribes, and decodes the binary messages
(opcode 1, subscription id, log time, CDR payload) with rosbags' CDR decoder."""

from __future__ import annotations

import asyncio
import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import websockets

from moto_vib_ros.recording.bagio import TYPESTORE

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass
class Session:
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised channel
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)  # topic -> (log ns, decoded)
    replies: list[dict[str, Any]] = field(default_factory=list)  # other JSON the server sent (status ...)


async def _run(port: int, topics: list[str], seconds: float, want: int, extra: list[dict[str, Any]]) -> Session:
    s = Session()
    for _ in range(50):  # a server that is still starting refuses the connection for a moment
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=10)
            break
        except OSError:
            await asyncio.sleep(0.1)
    else:
        raise ConnectionRefusedError(f"no Foxglove server on 127.0.0.1:{port}")
    async with ws:
        deadline = time.monotonic() + seconds
        subscribed: dict[int, str] = {}
        for request in extra:
            await ws.send(json.dumps(request))
        while time.monotonic() < deadline:
            try:
                raw = await asyncio.wait_for(ws.recv(), max(deadline - time.monotonic(), 0.01))
            except asyncio.TimeoutError:
                break
            if isinstance(raw, bytes):
                op, sub_id, log_ns = struct.unpack_from("<BIQ", raw)
                assert op == 1, op
                topic = subscribed[sub_id]
                msgtype = s.channels[topic]["schemaName"]
                s.messages.setdefault(topic, []).append((log_ns, TYPESTORE.deserialize_cdr(raw[13:], msgtype)))
                if all(len(s.messages.get(t, [])) >= want for t in topics):
                    break
                continue
            msg = json.loads(raw)
            if msg["op"] == "serverInfo":
                s.server_info = msg
            elif msg["op"] == "advertise":
                new = []
                for ch in msg["channels"]:
                    s.channels[ch["topic"]] = ch
                    if ch["topic"] in topics:
                        sub_id = len(subscribed) + 1
                        subscribed[sub_id] = ch["topic"]
                        new.append({"id": sub_id, "channelId": ch["id"]})
                if new:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
            else:
                s.replies.append(msg)
    return s


def collect(port: int, topics: list[str], seconds: float = 10.0, want: int = 1,
            extra: list[dict[str, Any]] | None = None) -> Session:
    """Subscribe to ``topics`` and gather messages until each has ``want`` or ``seconds`` pass."""
    return asyncio.run(_run(port, topics, seconds, want, extra or []))
