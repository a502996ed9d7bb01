"""The drive's messages as they travelled before bldc_interfaces: the one reader of recordings
made then (bldc_compare, bldc_bag info/check/export/replay read them through it).

Those recordings carried private layouts on standard types:
- `hall`: sensor_msgs/JointState, a stop per message, the entries named `code`, `HA`..,
  `ia`, `ib`, `ic`, `state_version`, `predicted` (1: the plant applied a prediction, sent no
  reply), `seq`, all as float64 positions; older ones lack the currents, `predicted` or `seq`;
- `current_ticks`: std_msgs/Float64MultiArray, a stop that ends a delegation (seq, stamp_ns,
  code, ia, ib, ic, state_version) and then 12 values per tick the shadow ran;
- `gates`: std_msgs/Float64MultiArray of 6 plain duties, or a reply Q1..Q6, seq, wake_ns,
  stamp_ns with 7 values per prediction or 2 of delegation (state_version, state_sent);
- `commutator_state`: a pickle of the commutator (never read here: a replay needs no state);
- `telemetry`: std_msgs/Float64MultiArray, dim[0] the samples, dim[1].label the
  comma-separated column names, row-major.

Each is turned into the objects of today's protocol (wire.StopMessage, wire.GatesMessage) or
today's telemetry table, with the same checks, so the readers downstream know one form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import wire
from .cdr import CdrError, codec
from .conventions import HALL_COUNTS, HALL_NAMES
from .wire import (
    GATES_TOPIC,
    HALL_TOPIC,
    MAX_BATCHED_TICKS,
    MAX_PREDICTIONS,
    MAX_SEQ,
    MAX_STAMP_NS,
    NO_WAKE,
    NOT_DELEGATING,
    PHASE_CURRENT_FIELDS,
    SWITCH_LABELS,
    TELEMETRY_TOPIC,
    Delegation,
    GatesMessage,
    StopMessage,
    WireError,
    checked_stamp,
    duty_values,
    require_finite,
    whole,
)

__all__ = ['JOINT_STATE', 'FLOAT64_MULTIARRAY', 'TICKS_TOPIC', 'STATE_TOPIC', 'LegacyStop',
           'decode_gates', 'decode_stop', 'decode_telemetry', 'decode_ticks', 'read_gates',
           'read_stops', 'read_telemetry']

JOINT_STATE = 'sensor_msgs/msg/JointState'
FLOAT64_MULTIARRAY = 'std_msgs/msg/Float64MultiArray'
UINT8_MULTIARRAY = 'std_msgs/msg/UInt8MultiArray'
TICKS_TOPIC, STATE_TOPIC = 'current_ticks', 'commutator_state'
PREDICTED_FIELD = 'predicted'
REPLY_LENGTH = 9                    # Q1..Q6, seq, wake_ns, stamp_ns
PREDICTION_LENGTH = 7
DELEGATED_LENGTH = 11
TICK_LENGTH = 12
TICKS_STOP_LENGTH = 7

_joint_state = codec(JOINT_STATE)
_array = codec(FLOAT64_MULTIARRAY)
_array_numpy = codec(FLOAT64_MULTIARRAY, numpy=True)


def _decoded(decoder: Any, raw: bytes, topic: str) -> Any:
    try:
        return decoder.decode(raw, f'{topic} message refused')
    except CdrError as exc:
        raise WireError(str(exc)) from None


class LegacyStop:
    """A recorded stop: what the commutator receives, whether the plant had applied a
    prediction there (no reply was sent), and the Hall sensors fitted (0: not known)."""

    __slots__ = ('hall_count', 'predicted', 'stop')

    def __init__(self, stop: StopMessage, predicted: bool, hall_count: int) -> None:
        self.stop, self.predicted, self.hall_count = stop, predicted, hall_count


def parse_stop(stamp: int, names: Sequence[str], position: Sequence[float],
               topic: str = HALL_TOPIC) -> LegacyStop:
    """A hall JointState's entries by name (older layouts too: no currents, no `predicted`,
    no `seq`: None, a stop from a tool)."""
    checked_stamp(stamp, topic)
    names = list(names)
    sensors = sum(1 for n in names if n in HALL_NAMES)
    hall_count = sensors if sensors in HALL_COUNTS else 0
    if len(position) != len(names):
        if 'code' not in names or names.index('code') >= len(position):
            raise WireError(f'{topic} message refused: no "code" entry (names {names[:16]})')
        code = whole(position[names.index('code')], 'code', topic, 0, 63)
        return LegacyStop(StopMessage(stamp, code, None, None), False, hall_count)
    entry = dict(zip(names, position, strict=True))
    if 'code' not in entry:
        raise WireError(f'{topic} message refused: no "code" entry (names {names[:16]})')
    code = whole(entry['code'], 'code', topic, 0, 63)
    seq = whole(entry['seq'], 'seq', topic, 0, MAX_SEQ) if 'seq' in entry else None
    currents = None
    if all(name in entry for name in PHASE_CURRENT_FIELDS):
        currents = (entry['ia'], entry['ib'], entry['ic'])
        require_finite(currents, PHASE_CURRENT_FIELDS, topic)
    version = whole(entry.get('state_version', NOT_DELEGATING), 'state_version', topic,
                    NOT_DELEGATING, MAX_SEQ)
    predicted = whole(entry.get(PREDICTED_FIELD, 0.0), PREDICTED_FIELD, topic, 0, 1)
    return LegacyStop(StopMessage(stamp, code, seq, currents, version), bool(predicted),
                      hall_count)


def decode_stop(raw: bytes, topic: str = HALL_TOPIC) -> LegacyStop:
    """A recorded hall JointState."""
    msg = _decoded(_joint_state, raw, topic)
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return parse_stop(stamp, msg.name, msg.position, topic)


def decode_ticks(raw: bytes, topic: str = TICKS_TOPIC) -> LegacyStop:
    """A recorded current_ticks Float64MultiArray: the stop and the shadow's ticks."""
    data = _decoded(_array, raw, topic).data
    head = TICKS_STOP_LENGTH
    if len(data) < head or (len(data) - head) % TICK_LENGTH:
        raise WireError(f'{topic} message refused: it must hold the stop\'s {head} values and '
                        f'rows of {TICK_LENGTH}; got {len(data)} values')
    if (len(data) - head) // TICK_LENGTH > MAX_BATCHED_TICKS:
        raise WireError(f'{topic} message refused: more than {MAX_BATCHED_TICKS} ticks')
    require_finite(data, [f'value {i}' for i in range(len(data))], topic)
    seq = whole(data[0], 'seq', topic, 0, MAX_SEQ)
    stamp = checked_stamp(whole(data[1], 'stamp_ns', topic, 0, MAX_STAMP_NS), topic)
    code = whole(data[2], 'code', topic, 0, 63)
    version = whole(data[6], 'state_version', topic, NOT_DELEGATING, MAX_SEQ)
    rows = tuple(tuple(data[i:i + TICK_LENGTH]) for i in range(head, len(data), TICK_LENGTH))
    for j, row in enumerate(rows):
        whole(row[0], f'tick {j} stamp_ns', topic, 0, MAX_STAMP_NS)
        whole(row[1], f'tick {j} code', topic, 0, 63)
        duty_values(row[5:11], topic, [f'tick {j} {s}' for s in SWITCH_LABELS])
        whole(row[11], f'tick {j} wake_ns', topic, NO_WAKE, MAX_STAMP_NS)
    return LegacyStop(StopMessage(stamp, code, seq, (data[3], data[4], data[5]), version,
                                  (), rows), False, 0)


def decode_gates(raw: bytes, topic: str = GATES_TOPIC) -> GatesMessage:
    """A recorded gates Float64MultiArray: six plain duties, or a reply with its predictions
    or its delegation (whose state, on commutator_state, is not read)."""
    data = _decoded(_array, raw, topic).data
    n = len(data)
    if n == 6:
        return GatesMessage(duty_values(data, topic), None, NO_WAKE, None)
    predicted = n >= REPLY_LENGTH and (n - REPLY_LENGTH) % PREDICTION_LENGTH == 0
    if n != DELEGATED_LENGTH and not predicted:
        raise WireError(f'{topic} message refused: it must hold 6 duties, or a reply of '
                        f'{REPLY_LENGTH} values and {PREDICTION_LENGTH} per prediction or 2 of '
                        f'delegation; got {n} values')
    duties = duty_values(data[:6], topic)
    seq = whole(data[6], 'seq', topic, -1, MAX_SEQ)
    wake = whole(data[7], 'wake_ns', topic, NO_WAKE, MAX_STAMP_NS)
    stamp = whole(data[8], 'stamp_ns', topic, 0, MAX_STAMP_NS)
    if n == DELEGATED_LENGTH:
        version = whole(data[9], 'state_version', topic, 0, MAX_SEQ)
        whole(data[10], 'state_sent', topic, 0, 1)
        return GatesMessage(duties, seq, wake, stamp, (), Delegation(version, None))
    found = []
    for i in range(REPLY_LENGTH, n, PREDICTION_LENGTH):
        j = (i - REPLY_LENGTH) // PREDICTION_LENGTH + 1
        d = duty_values(tuple(data[i:i + 6]), topic, [f'prediction {j} {s}'
                                                      for s in SWITCH_LABELS])
        found.append((d, whole(data[i + 6], f'prediction {j} wake_ns', topic, NO_WAKE,
                               MAX_STAMP_NS)))
    if len(found) > MAX_PREDICTIONS:
        raise WireError(f'{topic} message refused: {len(found)} predictions, at most '
                        f'{MAX_PREDICTIONS}')
    return GatesMessage(duties, seq, wake, stamp, tuple(found))


def decode_telemetry(raw: bytes, topic: str = TELEMETRY_TOPIC
                     ) -> tuple[tuple[str, ...], np.ndarray]:
    """(column names, rows x columns array) of a recorded telemetry Float64MultiArray; a
    WireError naming the message if its layout does not describe its data."""
    msg = _decoded(_array_numpy, raw, topic)
    dims = msg.layout.dim
    if len(dims) != 2:
        raise WireError(f'{topic}: not a telemetry batch (needs 2 dimensions: the samples, '
                        'then the comma-separated column names)')
    columns = tuple(c.strip() for c in dims[1].label.split(','))
    if len(columns) != dims[1].size or not all(columns):
        raise WireError(f'{topic}: not a telemetry batch: dim[1] names {len(columns)} columns '
                        f'({dims[1].label[:60]!r}) but has size {dims[1].size}')
    rows, width = dims[0].size, len(columns)
    offset = msg.layout.data_offset
    data = msg.data
    if data.size != offset + rows * width or dims[0].stride not in (rows * width, 0):
        raise WireError(f'{topic}: a batch of {rows} x {width} values (stride '
                        f'{dims[0].stride}, offset {offset}) does not match its '
                        f'{data.size} values')
    return columns, np.asarray(data[offset:offset + rows * width], dtype=float).reshape(
        rows, width)


def is_legacy(msgtype: str) -> bool:
    """Whether a recorded topic's type is one of the layouts above."""
    return msgtype in (JOINT_STATE, FLOAT64_MULTIARRAY, UINT8_MULTIARRAY)



# -- a recorded message of either form, by its recorded type ----------------------------------
def read_telemetry(msgtype: str, raw: bytes, topic: str = TELEMETRY_TOPIC
                   ) -> tuple[tuple[str, ...], np.ndarray]:
    """A recorded telemetry batch, today's (Telemetry) or the legacy Float64MultiArray."""
    if msgtype == wire.TELEMETRY_TYPE:
        return wire.decode_telemetry(raw, topic)
    if msgtype == FLOAT64_MULTIARRAY:
        return decode_telemetry(raw, topic)
    raise WireError(f'{topic}: a {msgtype} is no telemetry batch (expected '
                    f'{wire.TELEMETRY_TYPE}, or {FLOAT64_MULTIARRAY} in older recordings)')


def read_stops(msgtype: str, raw: bytes, topic: str = HALL_TOPIC) -> list[LegacyStop]:
    """The stops of a recorded stop message, one by one in order: a HallStop's predicted
    stops, then the stop itself (with its ticks); a legacy hall or current_ticks message's
    one stop."""
    if msgtype == wire.HALL_TYPE:
        msg = wire.decode_stop_message(raw, topic)
        stop = wire.stop_of(msg, topic)
        out = [LegacyStop(StopMessage(stamp, code, seq, currents, stop.state_version), True,
                          msg.hall_count) for seq, stamp, code, currents in stop.predicted]
        out.append(LegacyStop(stop._replace(predicted=()), False, msg.hall_count))
        return out
    if msgtype == JOINT_STATE:
        return [decode_stop(raw, topic)]
    if msgtype == FLOAT64_MULTIARRAY:
        return [decode_ticks(raw, topic)]
    raise WireError(f'{topic}: a {msgtype} is no stop (expected {wire.HALL_TYPE})')


def read_gates(msgtype: str, raw: bytes, topic: str = GATES_TOPIC) -> GatesMessage:
    """A recorded gates message, today's (GateCommand) or the legacy Float64MultiArray."""
    if msgtype == wire.GATES_TYPE:
        return wire.decode_gates(raw, topic)
    if msgtype == FLOAT64_MULTIARRAY:
        return decode_gates(raw, topic)
    raise WireError(f'{topic}: a {msgtype} is no gates message (expected {wire.GATES_TYPE})')
