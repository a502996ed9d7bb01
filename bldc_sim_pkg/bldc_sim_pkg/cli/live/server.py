"""The Foxglove WebSocket server of the live view (foxglove-sdk): its channels, and who
subscribes them.

Every channel carries a ROS 2 message type as foxglove_bridge serves one: `cdr` messages with a
`ros2msg` schema named `pkg/msg/Type` holding the type's complete definition (its .msg text and
every nested type's, as rosbag2 writes it into a bag), so Foxglove decodes them with its ROS 2
reader and its panels know the types. The server keeps at most `backlog` messages per client
and drops a slow client's oldest (the SDK's message_backlog_size); it offers the `time`
capability, its clock being the drive's sim time, and nothing a client could act with (no
publishing, services or parameters).
"""

from __future__ import annotations

import threading
from typing import Any

import foxglove
from foxglove.websocket import Capability, ServerListener

from bldc_commutator_pkg.interface.msgdef import message_definition

from ...argtypes import UsageError

ROS2MSG, CDR = 'ros2msg', 'cdr'


def ros2msg_schema(msgtype: str) -> foxglove.Schema:
    """The schema of a ROS 2 message type ('pkg/msg/Type'), as rosbag2 and the bridge give it."""
    return foxglove.Schema(name=msgtype, encoding=ROS2MSG,
                           data=message_definition(msgtype).encode())


def cdr_channel(context: foxglove.Context, topic: str, msgtype: str) -> foxglove.Channel:
    """A channel of CDR-serialised `msgtype` messages on `topic`."""
    return foxglove.Channel(topic, schema=ros2msg_schema(msgtype), message_encoding=CDR,
                            context=context)


class Demand(ServerListener):
    """The server's listener: which clients subscribe which channel (the SDK's threads call
    it; the ROS loop reads it)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._clients: dict[int, set[int]] = {}

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._clients.setdefault(channel.id, set()).add(client.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._clients.get(channel.id, set()).discard(client.id)

    def count(self, channel_id: int) -> int:
        with self._lock:
            return len(self._clients.get(channel_id, ()))


def start_server(name: str, host: str, port: int, backlog: int,
                 demand: Demand) -> tuple[Any, foxglove.Context]:
    """(server, context): the WebSocket server bound, or UsageError in one line."""
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name=name, host=host, port=port,
                                       capabilities=[Capability.Time], server_listener=demand,
                                       message_backlog_size=backlog, context=context)
    except (RuntimeError, ValueError, OSError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        hint = ('; another bldc_live or Foxglove bridge? choose another --port (0: any free '
                'one)' if 'in use' in text else '')
        raise UsageError(f'cannot serve on {host}:{port}: {text}{hint}') from None
    return server, context
