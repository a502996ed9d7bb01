"""A running commutator_node answering a recording's stops over DDS (`bldc_bag replay --node`).

As a lock-step plant does: each recorded stop is published on the drive's `hall` topic and its
`gates` reply awaited; a stop left unanswered is sent again every RESEND_S, the same bytes (the
node answers a stop asked again with the same reply), and after `timeout` seconds without its
reply the replay ends with `NoAnswerError`. Every stop is sent on its own, one that awaits its
reply, so the node answers each one, those predictions answered in the recorded run
included, with the reply its predictions promised. The commutator's description (transient
local) is read as it arrives, so the caller can say where its parameters differ from the
recording's.

Only the answers to the stops are compared here: the ticks of a delegated current loop the
node replays itself, against the duties the recorded plant applied (`replay_mismatches` in
its diagnostics).
"""

from __future__ import annotations

import json
import time
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from bldc_commutator_pkg.interface import cdr
from bldc_commutator_pkg.interface.wire import (
    COMMUTATOR_DESCRIPTION,
    WireError,
    decode_gates,
    encode_stop,
)
from bldc_commutator_pkg.node.discovery import keep_discovery_local
from bldc_commutator_pkg.node.messages import DESCRIPTION_QOS, LOCKSTEP_QOS
from bldc_commutator_pkg.node.spin import Taker
from bldc_interfaces.msg import GateCommand, HallStop

from ..replay import Answer, DriveTopics, Outcome, RecordedStop

NODE_NAME = 'bldc_bag_replay'
RESEND_S = 0.25          # s of wall time before an unanswered stop is sent again (the plant's)
DESCRIPTION_WAIT_S = 1.0  # s to wait for the node's description once it is matched


class NoAnswerError(Exception):
    """No commutator answers (one line, for the terminal)."""


class NodeAnswerer:
    """The stops published to a running commutator over DDS and its replies taken back.

    topics: the drive's topics (their names as in the bag); ros_args: `--ros-args ...` for
    rclpy (remappings apply to the names); hall_count: the sensors of a stop that does not
    say (an older recording). `close()` ends the DDS participant."""

    def __init__(self, topics: DriveTopics, *, timeout: float, ros_args: list[str],
                 prog: str = 'bldc_bag replay', hall_count: int = 6) -> None:
        keep_discovery_local(prog)
        self.timeout = timeout
        self.hall_count = hall_count
        self.context = Context()
        rclpy.init(args=[NODE_NAME, *ros_args], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(NODE_NAME, context=self.context)
        ns = topics.namespace
        self.hall_topic, self.gates_topic = topics.hall, topics.gates
        self.hall_pub = self.node.create_publisher(HallStop, topics.hall, LOCKSTEP_QOS)
        self.gates_sub = self.node.create_subscription(
            GateCommand, topics.gates, self._on_gates, LOCKSTEP_QOS, raw=True)
        self.description_sub = self.node.create_subscription(
            String, f'{ns}/{COMMUTATOR_DESCRIPTION}', self._on_description, DESCRIPTION_QOS,
            raw=True)
        self.taker = Taker([(self.gates_sub, self._on_gates),
                            (self.description_sub, self._on_description)], self.context)
        self.description: dict[str, Any] | None = None
        self.awaited: tuple[int, int] | None = None
        self.reply: Answer | None = None
        self.refused_replies = 0
        self.resends = 0

    # -- messages in --------------------------------------------------------------------------
    def _on_gates(self, data: bytes) -> None:
        try:
            got = decode_gates(data, self.gates_topic)
        except WireError:
            self.refused_replies += 1
            return
        if self.awaited is not None and (got.seq, got.stamp_ns) == self.awaited:
            self.reply = Answer(got.duties, got.wake)

    def _on_description(self, data: bytes) -> None:
        try:
            document = json.loads(cdr.decode('std_msgs/msg/String', data).data)
        except (cdr.CdrError, ValueError):
            return
        if isinstance(document, dict):
            self.description = document

    # -- the exchange -------------------------------------------------------------------------
    def connect(self) -> None:
        """Wait until a commutator reads our stops and publishes replies we read; NoAnswerError
        after `timeout` s. Then its description, briefly."""
        deadline = time.monotonic() + self.timeout
        while not (self.hall_pub.get_subscription_count() > 0
                   and self.gates_sub.get_publisher_count() > 0):
            if time.monotonic() > deadline:
                raise NoAnswerError(
                    f'no commutator on {self.hall_topic} and {self.gates_topic} within '
                    f'{self.timeout:g} s: start commutator_node (with the recorded run\'s '
                    'parameters) on this ROS_DOMAIN_ID, in the drive\'s namespace')
            self.taker.take(0.02)
        wait_until = time.monotonic() + DESCRIPTION_WAIT_S
        while self.description is None and time.monotonic() < wait_until:
            self.taker.take(0.02)

    def answer(self, recorded: RecordedStop) -> Outcome:
        stop = recorded.stop
        publish = self.hall_pub.publish
        data = encode_stop(stop.stamp, stop.code, recorded.seq, recorded.hall_count or
                           self.hall_count, stop.currents or (0.0, 0.0, 0.0),
                           stop.state_version, (), stop.ticks)
        self.awaited, self.reply = (recorded.seq, stop.stamp), None
        publish(data)
        sent = start = time.monotonic()
        while self.reply is None:
            now = time.monotonic()
            if now - start > self.timeout:
                raise NoAnswerError(
                    f'no reply to stop {recorded.seq} (t = {stop.stamp / 1e9:.9f} s) on '
                    f'{self.gates_topic} within {self.timeout:g} s: the commutator stopped '
                    'answering')
            if now - sent > RESEND_S:
                publish(data)
                self.resends += 1
                sent = now
            self.taker.take(min(RESEND_S, max(start + self.timeout - now, 0.0)))
        reply, self.awaited = self.reply, None
        return Outcome(reply)

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

