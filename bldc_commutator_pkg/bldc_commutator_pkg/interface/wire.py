"""The drive's messages on the wire: times, the bldc_interfaces types and their checked codecs
(no ROS imports).

docs/nodes-and-protocol.md specifies the protocol; `bldc_interfaces/msg/*.msg` define the
messages, every field named and with its unit, and the codec (cdr.py) is compiled from them:

- `hall`: bldc_interfaces/HallStop, a stop the plant waits for, with the stops it answered
  from predictions and the current-loop ticks its shadow ran since the last one;
- `gates`: bldc_interfaces/GateCommand, the commutator's reply (or plain duties from anyone),
  with its predictions or a delegation that may carry the commutator's state;
- `telemetry`: bldc_interfaces/Telemetry, the plant's samples in batches, one column each;
- `phase_currents`: bldc_interfaces/PhaseCurrents.

Times cross as integer nanoseconds of sim time:
- a plant stop at t [s] is stamped `stop_ns(t)`, t rounded to the nearest ns; the commutator
  computes with `ns_to_s(stamp)`, so both sides see the same float;
- a wake time w [s] travels as `wake_ns(w)`, rounded up, so the plant never stops before the
  commutator's deadline: `ns_to_s(wake_ns(w)) >= w` always. No wake time (w = inf) travels
  as NO_WAKE (-1).

Every decoder refuses what is not a well-formed message of its type with a WireError that
names the topic and the field: a message from the network never reaches the commutator or the
plant as a wrong number.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Sequence
from dataclasses import fields, is_dataclass
from typing import Any, NamedTuple

import numpy as np

from .cdr import NS_PER_S, CdrError, codec, shape_struct
from .conventions import HALL_COUNTS, SWITCHES
from .msgdef import INSTALLED

__all__ = [
    'NO_WAKE', 'NS_PER_S', 'GatesMessage', 'Reply', 'StopMessage', 'WireError',
    'decode_gates', 'decode_stop', 'decode_telemetry', 'encode_gates', 'encode_reply',
    'encode_stop', 'encode_telemetry', 'ns_to_s', 'stop_ns', 'wake_ns', 'OK', 'WARN', 'ERROR',
]

# The severity of what a node says (its log line, its /diagnostics status level).
OK, WARN, ERROR = 'ok', 'warn', 'error'

PACKAGE = 'bldc_interfaces'
HALL_TYPE = f'{PACKAGE}/msg/HallStop'
GATES_TYPE = f'{PACKAGE}/msg/GateCommand'
TELEMETRY_TYPE = f'{PACKAGE}/msg/Telemetry'
PHASE_CURRENTS_TYPE = f'{PACKAGE}/msg/PhaseCurrents'
HALL_TOPIC, GATES_TOPIC, TELEMETRY_TOPIC = 'hall', 'gates', 'telemetry'
PHASE_CURRENTS_TOPIC = 'phase_currents'
# What each node says about itself, for whoever analyses a recording: std_msgs/String holding a
# JSON document (which YAML readers read too), published with transient-local durability at
# start-up and whenever it changes.
PLANT_DESCRIPTION = 'plant_description'
COMMUTATOR_DESCRIPTION = 'commutator_description'


class WireError(CdrError):
    """A message that is not a valid message of the drive's protocol (says which and why)."""


def _field(msgtype: str, name: str) -> Any:
    for f in INSTALLED(msgtype).fields:
        if f.name == name:
            return f
    raise KeyError(name)


# The protocol's constants and bounds, as the .msg files define them.
NO_WAKE = INSTALLED(GATES_TYPE).constant('NO_WAKE')
NO_STATE = INSTALLED(HALL_TYPE).constant('NO_STATE')              # the plant holds no shadow
NOT_DELEGATING = INSTALLED(HALL_TYPE).constant('NOT_DELEGATING')  # it runs no current loop
MAX_PREDICTIONS = _field(GATES_TYPE, 'predictions').bound
MAX_BATCHED_TICKS = _field(HALL_TYPE, 'current_ticks').bound      # a round trip at least so often
MAX_PREDICTED_STOPS = _field(HALL_TYPE, 'predicted_stops').bound
MAX_STAMP_NS = 2 ** 62          # sim time beyond ~146 years is no stamp of a run
MAX_SEQ = 2 ** 63 - 1
SWITCH_LABELS = tuple(name for name, _, _ in SWITCHES)          # Q1..Q6
PHASE_CURRENT_FIELDS = ('ia', 'ib', 'ic')

# Telemetry: the plant's sample columns, in this order (Telemetry's fields after the header).
TELEMETRY_COLUMNS = tuple(f.name for f in INSTALLED(TELEMETRY_TYPE).fields[1:])


# -- times ------------------------------------------------------------------------------------
def stop_ns(t: float) -> int:
    """A stop time [s] as integer ns, rounded to the nearest."""
    return round(t * NS_PER_S)


def ns_to_s(ns: int) -> float:
    """Integer ns to seconds: the one conversion both sides use (a correctly rounded division)."""
    return ns / NS_PER_S


def wake_ns(t: float) -> int:
    """A wake time [s] as integer ns, rounded up: ns_to_s(wake_ns(t)) >= t, the least such ns."""
    if not math.isfinite(t):
        return NO_WAKE
    ns = math.ceil(t * NS_PER_S)
    while ns_to_s(ns) < t:
        ns += 1
    while ns_to_s(ns - 1) >= t:
        ns -= 1
    return ns


def description(document: dict) -> str:
    """A node description as text (JSON, sorted keys: the same state gives the same text)."""
    return json.dumps(document, sort_keys=True)


# -- checked numbers ----------------------------------------------------------------------------
def whole(value: float, field: str, topic: str, low: int, high: int) -> int:
    """`value` as an int if it is a whole number in [low, high], else WireError naming it."""
    if not (math.isfinite(value) and value == int(value) and low <= value <= high):
        raise WireError(f'{topic} message refused: {field} must be a whole number in '
                        f'[{low}, {high}], got {value!r}')
    return int(value)


def require_finite(values: Sequence[float], names: Sequence[str], topic: str) -> None:
    for name, value in zip(names, values, strict=True):
        if not math.isfinite(value):
            raise WireError(f'{topic} message refused: {name} must be finite, got {value!r}')


def duty_values(values: Sequence[float], topic: str, names: Sequence[str] = SWITCH_LABELS
                ) -> tuple[float, ...]:
    for name, value in zip(names, values, strict=True):
        if not 0.0 <= value <= 1.0:           # NaN fails too
            raise WireError(f'{topic} message refused: duty {name} must be in [0, 1], got '
                            f'{value!r}')
    return tuple(values)


def checked_stamp(stamp: int, topic: str, field: str = 'stamp') -> int:
    if not 0 <= stamp <= MAX_STAMP_NS:
        raise WireError(f'{topic} message refused: {field} {stamp} ns is not a sim time of a '
                        f'run (0 to {MAX_STAMP_NS})')
    return stamp


def _time(stamp: Any) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


# -- the protocol's objects ---------------------------------------------------------------------
# A tick the plant ran on its shadow: stamp_ns, code, ia, ib, ic, the six duties, wake_ns.
TickRow = tuple[float, ...]
# A stop the plant answered from a prediction: seq, stamp_ns, code, (ia, ib, ic).
PredictedRow = tuple[int, int, int, tuple[float, float, float]]
# A prediction: the six duties and the wake time [ns] of the reply at the previous wake time.
Prediction = tuple[tuple[float, ...], int]


class StopMessage(NamedTuple):
    """A stop as the commutator receives it (a HallStop)."""

    stamp: int                                       # ns (the in-process loop: s, unrounded)
    code: int
    seq: int | None                                  # None: a message without one (legacy)
    currents: tuple[float, float, float] | None      # A, at the stop; None: not sent (legacy)
    state_version: int = NOT_DELEGATING              # the plant's shadow (NO_STATE: none)
    predicted: tuple[PredictedRow, ...] = ()         # stops answered by predictions before it
    ticks: tuple[TickRow, ...] = ()                  # current-loop ticks run on the shadow


class Delegation(NamedTuple):
    """What a delegated reply adds: the state version the plant's shadow must hold to run
    the current loop, and that state when the plant does not hold it (a CommutatorState, or
    the decoded message with the same fields). shared: the plant is in the commutator's
    process and its shadow is the commutator itself (state: the object); never on the wire."""

    version: int
    state: Any
    shared: bool = False


class Reply(NamedTuple):
    """The commutator's reply to a stop (a GateCommand)."""

    duties: Sequence[float]
    wake: float                              # ns, rounded up, NO_WAKE: none (a whole number
                                             # on the wire; s, unrounded, in the closed loop)
    predictions: Sequence[Prediction] = ()
    delegation: Delegation | None = None     # None: ask me at the next wake time


class GatesMessage(NamedTuple):
    """A decoded gates message: plain duties (seq None) or a lock-step reply to stop seq."""

    duties: tuple[float, ...]
    seq: int | None
    wake: int
    stamp_ns: int | None
    predictions: tuple[Prediction, ...] = ()
    delegation: Delegation | None = None


# -- hall: a stop --------------------------------------------------------------------------------
_hall = codec(HALL_TYPE)
_HallStop = _hall.record
_Header = codec('std_msgs/msg/Header').record
_Time = codec('builtin_interfaces/msg/Time').record
_Predicted = codec(f'{PACKAGE}/msg/PredictedStop').record
_Tick = codec(f'{PACKAGE}/msg/CurrentTick').record
_new = tuple.__new__
_LEVELS = {n: tuple(tuple(bool(code >> (n - 1 - i) & 1) for i in range(n))
                    + (False,) * (6 - n) for code in range(1 << n)) for n in HALL_COUNTS}


def _header(stamp: int, frame_id: str) -> Any:
    return _new(_Header, (_new(_Time, divmod(stamp, NS_PER_S)), frame_id))


# The hot path: a stop the plant sends (frame_id "hall") is one struct of the message's shape
# (cdr.shape_struct: its strings' and sequences' lengths), read and written in one call; any
# other (another frame, a value out of its field, a foreign sender) goes through the codec,
# which says what is wrong. Tests hold the two to each other and to rclpy.
_HALL_FRAME = b'hall\x00'
_HALL_PREFIX = LITTLE_ENDIAN = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_HALL_HEAD = 17          # sec, nanosec, frame length and bytes, the 13 scalars to the version


def _hall_shape(predicted: int, ticks: int) -> struct.Struct | None:
    return shape_struct(HALL_TYPE, (len(_HALL_FRAME), predicted, ticks))


_EMPTY_STOP = _hall_shape(0, 0)
assert _EMPTY_STOP is not None
_HALL_COUNT_AT = 4 + _EMPTY_STOP.size - 8       # predicted_stops' count (then current_ticks')


def encode_stop(stamp: int, code: int, seq: int, hall_count: int,
                currents: Sequence[float] = (0.0, 0.0, 0.0),
                state_version: int = NO_STATE, predicted: Sequence[PredictedRow] = (),
                ticks: Sequence[TickRow] = ()) -> bytes:
    """A serialised HallStop."""
    levels = _LEVELS[hall_count][code] if hall_count in _LEVELS and code < (1 << hall_count) \
        else (False,) * 6
    ia, ib, ic = currents
    packer = _hall_shape(len(predicted), len(ticks))
    if packer is not None:
        flat: list[Any] = [*divmod(stamp, NS_PER_S), len(_HALL_FRAME), _HALL_FRAME, seq, code,
                           hall_count, *levels, ia, ib, ic, state_version, len(predicted)]
        for s, t, c, i in predicted:
            flat += (s, t, c, *i)
        flat.append(len(ticks))
        for r in ticks:
            flat += (int(r[0]), int(r[1]), r[2], r[3], r[4], *r[5:11], int(r[11]))
        try:
            return _HALL_PREFIX + packer.pack(*flat)
        except struct.error:
            pass                      # a value out of its field: the codec names it
    return _hall.encode(_new(_HallStop, (
        _header(stamp, HALL_TOPIC), seq, code, hall_count, levels, ia, ib, ic, state_version,
        tuple(_new(_Predicted, (s, t, c, *i)) for s, t, c, i in predicted),
        tuple(_new(_Tick, (int(r[0]), int(r[1]), r[2], r[3], r[4], tuple(r[5:11]),
                           int(r[11]))) for r in ticks))))


def stop_of(msg: Any, topic: str = HALL_TOPIC) -> StopMessage:
    """The checked StopMessage of a decoded HallStop (any object with its fields)."""
    stamp = checked_stamp(_time(msg.header.stamp), topic)
    code = msg.hall_code
    if code > 63:
        raise WireError(f'{topic} message refused: hall_code must be in [0, 63], got {code}')
    if msg.seq > MAX_SEQ:
        raise WireError(f'{topic} message refused: seq must be at most {MAX_SEQ}, got {msg.seq}')
    currents = (msg.ia, msg.ib, msg.ic)
    if not (msg.ia - msg.ia == 0.0 and msg.ib - msg.ib == 0.0 and msg.ic - msg.ic == 0.0):
        require_finite(currents, PHASE_CURRENT_FIELDS, topic)
    version = msg.state_version
    if version < NOT_DELEGATING:
        raise WireError(f'{topic} message refused: state_version must be at least '
                        f'{NOT_DELEGATING}, got {version}')
    predicted: tuple[PredictedRow, ...] = ()
    if msg.predicted_stops:
        rows = []
        for j, p in enumerate(msg.predicted_stops):
            where = f'predicted stop {j}'
            if p.hall_code > 63 or p.seq > MAX_SEQ:
                raise WireError(f'{topic} message refused: {where}: hall_code must be in '
                                f'[0, 63] and seq at most {MAX_SEQ}')
            checked_stamp(p.stamp_ns, topic, f'{where} stamp_ns')
            require_finite((p.ia, p.ib, p.ic), [f'{where} {n}' for n in PHASE_CURRENT_FIELDS],
                           topic)
            rows.append((p.seq, p.stamp_ns, p.hall_code, (p.ia, p.ib, p.ic)))
        predicted = tuple(rows)
    ticks: tuple[TickRow, ...] = ()
    if msg.current_ticks:
        made = []
        for j, k in enumerate(msg.current_ticks):
            where = f'tick {j}'
            if k.hall_code > 63:
                raise WireError(f'{topic} message refused: {where} hall_code must be in '
                                f'[0, 63], got {k.hall_code}')
            checked_stamp(k.stamp_ns, topic, f'{where} stamp_ns')
            require_finite((k.ia, k.ib, k.ic), [f'{where} {n}' for n in PHASE_CURRENT_FIELDS],
                           topic)
            duty_values(k.duties, topic, [f'{where} {s}' for s in SWITCH_LABELS])
            if not NO_WAKE <= k.wake_ns <= MAX_STAMP_NS:
                raise WireError(f'{topic} message refused: {where} wake_ns must be NO_WAKE or '
                                f'a sim time, got {k.wake_ns}')
            made.append((float(k.stamp_ns), float(k.hall_code), k.ia, k.ib, k.ic, *k.duties,
                         float(k.wake_ns)))
        ticks = tuple(made)
    return StopMessage(stamp, code, msg.seq, currents, version, predicted, ticks)


def decode_stop_message(buf: bytes, topic: str = HALL_TOPIC) -> Any:
    """The HallStop record of serialised bytes (unchecked values; WireError if not one)."""
    try:
        return _hall.decode(buf, f'{topic} message refused')
    except WireError:
        raise
    except CdrError as exc:
        raise WireError(str(exc)) from None


def decode_stop(buf: bytes, topic: str = HALL_TOPIC) -> StopMessage:
    """The checked StopMessage of a serialised HallStop."""
    got = _plant_stop(buf, topic)
    return got if got is not None else stop_of(decode_stop_message(buf, topic), topic)


def _plant_stop(buf: bytes, topic: str) -> StopMessage | None:
    """A stop of the plant's (frame "hall") read in one struct call and checked; None where
    the general path must read it (another shape, a value that is refused: it says why)."""
    if buf[:4] != _HALL_PREFIX or buf[16:21] != _HALL_FRAME or len(buf) < _HALL_COUNT_AT + 8:
        return None
    n_predicted = _U32.unpack_from(buf, _HALL_COUNT_AT)[0]
    if n_predicted > MAX_PREDICTED_STOPS:
        return None
    before = _hall_shape(n_predicted, 0)
    if before is None or len(buf) < 4 + before.size:
        return None
    n_ticks = _U32.unpack_from(buf, before.size)[0]
    shape = _hall_shape(n_predicted, n_ticks) if n_ticks <= MAX_BATCHED_TICKS else None
    if shape is None or not 0 <= len(buf) - 4 - shape.size < 8:
        return None
    t = shape.unpack_from(buf, 4)
    sec, nanosec = t[0], t[1]
    code, seq, ia, ib, ic, version = t[5], t[4], t[13], t[14], t[15], t[16]
    if not (sec >= 0 and nanosec < NS_PER_S and code <= 63 and seq <= MAX_SEQ
            and ia - ia == 0.0 and ib - ib == 0.0 and ic - ic == 0.0
            and version >= NOT_DELEGATING):
        return None
    stamp = sec * NS_PER_S + nanosec
    if stamp > MAX_STAMP_NS:
        return None
    predicted: tuple[PredictedRow, ...] = ()
    at = _HALL_HEAD + 1
    if n_predicted:
        rows = []
        for k in range(at, at + 6 * n_predicted, 6):
            p_seq, p_stamp, p_code, pa, pb, pc = t[k:k + 6]
            if not (p_code <= 63 and p_seq <= MAX_SEQ and 0 <= p_stamp <= MAX_STAMP_NS
                    and pa - pa == 0.0 and pb - pb == 0.0 and pc - pc == 0.0):
                return None
            rows.append((p_seq, p_stamp, p_code, (pa, pb, pc)))
        predicted = tuple(rows)
        at += 6 * n_predicted
    ticks: tuple[TickRow, ...] = ()
    if n_ticks:
        made = []
        for k in range(at + 1, at + 1 + 12 * n_ticks, 12):
            row = t[k:k + 12]
            if not (row[1] <= 63 and 0 <= row[0] <= MAX_STAMP_NS
                    and NO_WAKE <= row[11] <= MAX_STAMP_NS
                    and row[2] - row[2] == 0.0 and row[3] - row[3] == 0.0
                    and row[4] - row[4] == 0.0 and all(0.0 <= d <= 1.0 for d in row[5:11])):
                return None
            made.append((float(row[0]), float(row[1]), *row[2:11], float(row[11])))
        ticks = tuple(made)
    return StopMessage(stamp, code, seq, (ia, ib, ic), version, predicted, ticks)


# -- gates: a reply, or plain duties ------------------------------------------------------------
_gates = codec(GATES_TYPE)
_GateCommand = _gates.record
_Prediction = codec(f'{PACKAGE}/msg/GatePrediction').record
_Delegation = codec(f'{PACKAGE}/msg/Delegation').record
_state = codec(f'{PACKAGE}/msg/CommutatorState')
_Parameter = codec('rcl_interfaces/msg/Parameter').record
_ParameterValue = codec('rcl_interfaces/msg/ParameterValue').record
NOT_SET, BOOL, INTEGER, DOUBLE, STRING = 0, 1, 2, 3, 4     # rcl_interfaces/ParameterType


def _parameter(name: str, value: Any) -> Any:
    """A rcl_interfaces/Parameter record of a plain value (None: NOT_SET)."""
    if value is None:
        return _Parameter(name, _ParameterValue(type=NOT_SET))
    if isinstance(value, bool):
        return _Parameter(name, _ParameterValue(type=BOOL, bool_value=value))
    if isinstance(value, int):
        return _Parameter(name, _ParameterValue(type=INTEGER, integer_value=value))
    if isinstance(value, float):
        return _Parameter(name, _ParameterValue(type=DOUBLE, double_value=value))
    if isinstance(value, str):
        return _Parameter(name, _ParameterValue(type=STRING, string_value=value))
    raise TypeError(f'parameter {name}: {value!r} is not a bool, int, float, str or None')


def _parameter_value(p: Any, topic: str) -> Any:
    v = p.value
    kinds = {NOT_SET: None, BOOL: v.bool_value, INTEGER: v.integer_value,
             DOUBLE: v.double_value, STRING: v.string_value}
    if v.type not in kinds:
        raise WireError(f'{topic} message refused: commutator state parameter {p.name}: '
                        f'type {v.type} is not a bool, integer, double, string or not set')
    return kinds[v.type]


def _state_fields(state: Any) -> Any:
    """A commutator state (a CommutatorState dataclass, or a decoded one whose parameters
    are a mapping) as the message wants it: the parameters as a list, sorted by name."""
    if is_dataclass(state) and not isinstance(state, type):
        values = {f.name: getattr(state, f.name) for f in fields(state)}
    else:
        values = dict(state._asdict())
    values['parameters'] = [_parameter(k, v) for k, v in sorted(values['parameters'].items())]
    return values


def encode_state(state: Any) -> bytes:
    """A commutator state as a serialised CommutatorState (two equal states, equal bytes)."""
    return _state.encode(_state_fields(state))


# The hot path of the replies, as of the stops: a reply with an empty frame_id and no
# delegation in one struct call of its shape.
_GATES_FRAME = b'\x00'
_EMPTY_REPLY = shape_struct(GATES_TYPE, (len(_GATES_FRAME), 0, 0))
assert _EMPTY_REPLY is not None
_GATES_COUNT_AT = 4 + _EMPTY_REPLY.size - 8     # the predictions' count (then delegation's)


def _gates_shape(predictions: int) -> struct.Struct | None:
    return shape_struct(GATES_TYPE, (len(_GATES_FRAME), predictions, 0))


def encode_reply(reply: Reply, seq: int, stamp: int) -> bytes:
    """The serialised GateCommand of the reply to stop `seq` (stamped `stamp` ns)."""
    if reply.delegation is None:
        packer = _gates_shape(len(reply.predictions))
        if packer is not None:
            flat: list[Any] = [*divmod(stamp, NS_PER_S), 1, _GATES_FRAME, *reply.duties, True,
                               seq, int(reply.wake), len(reply.predictions)]
            for d, w in reply.predictions:
                flat += (*d, int(w))
            flat.append(0)
            try:
                return LITTLE_ENDIAN + packer.pack(*flat)
            except struct.error:
                pass                  # a value out of its field: the codec names it
    delegation: tuple = ()
    if reply.delegation is not None:
        state = reply.delegation.state
        delegation = (_new(_Delegation, (reply.delegation.version,
                                         () if state is None else (_state_fields(state),))),)
    return _gates.encode(_new(_GateCommand, (
        _header(stamp, ''), tuple(reply.duties), True, seq, int(reply.wake),
        tuple(_new(_Prediction, (tuple(d), int(w))) for d, w in reply.predictions),
        delegation)))


def encode_gates(duties: Sequence[float], stamp: int = 0) -> bytes:
    """Plain duties (reply false), as any publisher may send them to a real-time plant."""
    return _gates.encode(_new(_GateCommand, (_header(stamp, ''), tuple(duties), False, 0,
                                             NO_WAKE, (), ())))


def _no_nan(value: Any, path: str, topic: str, depth: int = 0) -> None:
    """No NaN anywhere in a decoded state (inf and -inf stand for never; NaN for nothing)."""
    if isinstance(value, float):
        if value != value:
            raise WireError(f'{topic} message refused: commutator state {path} is NaN')
    elif isinstance(value, tuple) and depth < 8:
        names = getattr(value, '_fields', None)
        for k, item in enumerate(value):
            _no_nan(item, f'{path}.{names[k]}' if names else f'{path}[{k}]', topic, depth + 1)


def gates_of(msg: Any, topic: str = GATES_TOPIC) -> GatesMessage:
    """The checked GatesMessage of a decoded GateCommand."""
    duties = duty_values(msg.duties, topic)
    if not msg.reply:
        return GatesMessage(duties, None, NO_WAKE, None)
    if msg.seq > MAX_SEQ:
        raise WireError(f'{topic} message refused: seq must be at most {MAX_SEQ}, got {msg.seq}')
    stamp = checked_stamp(_time(msg.header.stamp), topic)
    wake = msg.wake_ns
    if not NO_WAKE <= wake <= MAX_STAMP_NS:
        raise WireError(f'{topic} message refused: wake_ns must be NO_WAKE or a sim time, '
                        f'got {wake}')
    if msg.delegation:
        if msg.predictions:
            raise WireError(f'{topic} message refused: a reply holds predictions or a '
                            'delegation, not both')
        d = msg.delegation[0]
        if d.state_version < 0:
            raise WireError(f'{topic} message refused: delegation state_version must be at '
                            f'least 0, got {d.state_version}')
        state = None
        if d.state:
            raw = d.state[0]
            _no_nan(raw, 'state', topic)
            state = raw._replace(parameters={p.name: _parameter_value(p, topic)
                                             for p in raw.parameters})
        return GatesMessage(duties, msg.seq, wake, stamp, (), Delegation(d.state_version, state))
    found = []
    for j, p in enumerate(msg.predictions):
        w = p.wake_ns
        if not (all(0.0 <= v <= 1.0 for v in p.duties) and NO_WAKE <= w <= MAX_STAMP_NS):
            duty_values(p.duties, topic, [f'prediction {j + 1} {s}' for s in SWITCH_LABELS])
            raise WireError(f'{topic} message refused: prediction {j + 1} wake_ns must be '
                            f'NO_WAKE or a sim time, got {w}')
        found.append((p.duties, w))
    return GatesMessage(duties, msg.seq, wake, stamp, tuple(found))


def _commutator_reply(buf: bytes) -> GatesMessage | None:
    """A reply of the commutator's (empty frame_id, no delegation) read in one struct call and
    checked; None where the general path must read it (it says what is wrong, if anything)."""
    if buf[:4] != LITTLE_ENDIAN or buf[12:17] != b'\x01\x00\x00\x00\x00' \
            or len(buf) < _GATES_COUNT_AT + 8:
        return None
    k = _U32.unpack_from(buf, _GATES_COUNT_AT)[0]
    if k > MAX_PREDICTIONS:
        return None
    shape = _gates_shape(k)
    if shape is None or not 0 <= len(buf) - 4 - shape.size < 8:
        return None
    t = shape.unpack_from(buf, 4)
    sec, nanosec, reply, seq, wake = t[0], t[1], t[10], t[11], t[12]
    duties = t[4:10]
    if not (reply and t[-1] == 0 and sec >= 0 and nanosec < NS_PER_S and seq <= MAX_SEQ
            and NO_WAKE <= wake <= MAX_STAMP_NS and all(0.0 <= d <= 1.0 for d in duties)):
        return None
    stamp = sec * NS_PER_S + nanosec
    if stamp > MAX_STAMP_NS:
        return None
    found = []
    for at in range(14, 14 + 7 * k, 7):
        d, w = t[at:at + 6], t[at + 6]
        if not (NO_WAKE <= w <= MAX_STAMP_NS and all(0.0 <= v <= 1.0 for v in d)):
            return None
        found.append((d, w))
    return GatesMessage(duties, seq, wake, stamp, tuple(found))


def decode_gates(buf: bytes, topic: str = GATES_TOPIC) -> GatesMessage:
    """The checked GatesMessage of a serialised GateCommand."""
    got = _commutator_reply(buf)
    if got is not None:
        return got
    try:
        msg = _gates.decode(buf, f'{topic} message refused')
    except WireError:
        raise
    except CdrError as exc:
        raise WireError(str(exc)) from None
    return gates_of(msg, topic)


# -- telemetry: the plant's samples in batches ------------------------------------------------
_telemetry = codec(TELEMETRY_TYPE)
_telemetry_numpy = codec(TELEMETRY_TYPE, numpy=True)


def encode_telemetry(table: np.ndarray) -> bytes:
    """A batch of samples, one row each (columns in TELEMETRY_COLUMNS order), stamped with
    its first sample's time."""
    rows, cols = table.shape
    if cols != len(TELEMETRY_COLUMNS):
        raise ValueError(f'telemetry table has {cols} columns, the message '
                         f'{len(TELEMETRY_COLUMNS)}')
    stamp = stop_ns(float(table[0, 0])) if rows else 0
    columns = [np.ascontiguousarray(table[:, k]) for k in range(cols - 1)]
    codes = table[:, -1].astype(np.uint8).tobytes()
    return _telemetry.encode(_telemetry.record(_header(stamp, TELEMETRY_TOPIC), *columns, codes))


def telemetry_table(msg: Any, topic: str = TELEMETRY_TOPIC) -> np.ndarray:
    """rows x columns (TELEMETRY_COLUMNS) of a decoded Telemetry; WireError if its columns
    differ in length."""
    columns = [np.asarray(getattr(msg, name), dtype=float) if name != 'hall_code'
               else np.frombuffer(bytes(msg.hall_code), dtype=np.uint8).astype(float)
               for name in TELEMETRY_COLUMNS]
    lengths = {c.size for c in columns}
    if len(lengths) > 1:
        sizes = ', '.join(f'{n} {c.size}' for n, c in zip(TELEMETRY_COLUMNS, columns,
                                                          strict=True))
        raise WireError(f'{topic} message refused: its columns differ in length ({sizes})')
    return np.column_stack(columns) if columns[0].size else np.empty((0, len(columns)))


def decode_telemetry(buf: bytes, topic: str = TELEMETRY_TOPIC
                     ) -> tuple[tuple[str, ...], np.ndarray]:
    """(column names, rows x columns array) of a serialised Telemetry batch."""
    try:
        msg = _telemetry_numpy.decode(buf, f'{topic} message refused')
    except WireError:
        raise
    except CdrError as exc:
        raise WireError(str(exc)) from None
    return TELEMETRY_COLUMNS, telemetry_table(msg, topic)


# -- phase_currents ---------------------------------------------------------------------------
_phase_currents = codec(PHASE_CURRENTS_TYPE)


def encode_phase_currents(stamp: int, ia: float, ib: float, ic: float) -> bytes:
    return _phase_currents.encode(_new(_phase_currents.record, (
        _header(stamp, 'phases_abc'), ia, ib, ic)))
