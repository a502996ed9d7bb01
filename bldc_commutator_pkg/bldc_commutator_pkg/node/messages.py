"""What the drive's nodes share on the ROS side: the QoS of their topics and the diagnostics
message they build from a ROS-free status (level, message, key-value pairs)."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface.cdr import NS_PER_S
from ..interface.wire import ERROR, OK, WARN

# The lock-step exchange: every message must arrive, in order.
LOCKSTEP_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)
# Kept for late joiners (a recorder, an analysis): the node descriptions (the latest only) and
# the last telemetry batches. Few of those: a late joiner is sent the whole backlog at once, and
# 100 batches (600 kB) froze the plant's loop for over 2 s while a reader joined (3 of 3 runs;
# 10 batches: 0 of 3). A recording that must hold every sample makes the plant wait for it
# (telemetry_readers).
DESCRIPTION_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
TELEMETRY_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           history=HistoryPolicy.KEEP_LAST,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A plant that counts a recorder (hall_readers above 1, telemetry_readers), and a commutator
# that does (gates_readers above 1), keep more for it:
# a reliable writer drops the oldest unacknowledged message once its history is full, and a
# recorder held off the CPU on a loaded machine (for up to about 0.4 s) lost telemetry batches
# and stops with the histories above, in lock-step too. 1000 messages are 10 s of telemetry
# batches at the default telemetry_period, or about 0.3 s of stops. Volatile: the recorder is
# there from the start, and a late joiner is not sent a backlog of that size at once (above).
RECORDED_LOCKSTEP_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                   history=HistoryPolicy.KEEP_LAST)
RECORDED_TELEMETRY_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                    history=HistoryPolicy.KEEP_LAST,
                                    durability=DurabilityPolicy.VOLATILE)
LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


def diagnostic_array(name: str, hardware_id: str, status: tuple[str, str, Mapping[str, str]],
                     stamp_ns: int) -> DiagnosticArray:
    """One node's /diagnostics message from its (level, message, pairs), stamped in sim
    time."""
    level, message, pairs = status
    msg = DiagnosticArray(status=[DiagnosticStatus(
        name=name, hardware_id=hardware_id, level=LEVELS[level], message=message,
        values=[KeyValue(key=k, value=v) for k, v in pairs.items()])])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(stamp_ns, 0), NS_PER_S)
    return msg
