"""Foxglove live without ROS: a read-only WebSocket server (foxglove-sdk) that forwards the node's
already-encoded CDR messages, each channel with its ros2msg schema.

Foxglove opens ``ws://HOST:PORT`` and decodes the messages from the schemas, as it does a ROS bridge's.
The server is read-only: it advertises no capability (no client publishing, services, parameters or
playback control), so a client can only subscribe. It binds to 127.0.0.1 unless told otherwise; any
other address shows the rider's data to that network, unencrypted.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from moto_vib_ros import topics as T

LOCALHOST = "127.0.0.1"


class FoxgloveServerError(RuntimeError):
    """foxglove-sdk is not installed, or the server cannot bind its address."""


def ros2msg_schema(msgtype: str) -> bytes:
    """The ros2msg text of ``msgtype`` with its dependencies, as MCAP and Foxglove expect it."""
    text, _ = T.typestore().generate_msgdef(msgtype)
    return text.encode()


class FoxgloveForwarder:
    """Forward CDR messages of ``topics`` (name -> message type) to WebSocket clients.

    Parameters
    ----------
    topics : mapping of str to str
        Topic names as the clients see them, and their ROS 2 message types.
    host : str
        Address to bind (default 127.0.0.1, this machine only).
    port : int
        TCP port; 0 picks a free one (see :attr:`port`).
    name : str
        Server name shown by Foxglove.
    """

    def __init__(self, topics: Mapping[str, str], host: str = LOCALHOST, port: int = 8765,
                 name: str = "moto_vib") -> None:
        try:
            import foxglove
        except ImportError:
            raise FoxgloveServerError("foxglove_port is set but foxglove-sdk is not installed: "
                                      "pip install -e '.[foxglove]'") from None
        self.context = foxglove.Context()
        try:
            # capabilities=[]: read-only, clients can neither publish nor call services or set parameters
            self.server = foxglove.start_server(name=name, host=host, port=port, capabilities=[],
                                                context=self.context)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types for a busy port
            raise FoxgloveServerError(f"Foxglove server on {host}:{port}: {exc}") from None
        self.host = host
        self.channels: dict[str, Any] = {}
        for topic, msgtype in topics.items():
            schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=ros2msg_schema(msgtype))
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                    context=self.context)
        self.forwarded = 0

    @property
    def port(self) -> int:
        return int(self.server.port)

    def forward(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one CDR message to the subscribed clients (nothing is sent to a channel without any)."""
        channel = self.channels.get(topic)
        if channel is not None and channel.has_sinks():
            channel.log(data, log_time=log_time_ns)
            self.forwarded += 1

    def close(self) -> None:
        self.server.stop()
