"""What the plant node and the commutator node agree on over DDS (no ROS imports).

Times cross DDS as integer nanoseconds of sim time (header stamps):

- a plant stop at t [s] is stamped `stop_ns(t)`, t rounded to the nearest ns; the commutator
  computes with `ns_to_s(stamp)`, so both sides (and the in-process driver) see the same float;
- a wake time w [s] asked for by the commutator travels as `wake_ns(w)`, rounded UP, so the
  plant never stops before the commutator's deadline: `ns_to_s(wake_ns(w)) >= w` always.
  No wake time (w = inf) travels as NO_WAKE (-1).

`hall` (sensor_msgs/JointState, one message per plant stop but those on current_ticks):
`name` = HALL_FIELDS[:1 + n] + STOP_FIELDS + ('predicted', 'seq'), `position` = the Hall code,
each sensor's level (0/1, HA first), the phase currents ia, ib, ic [A] sampled at the stop, the
shadow state version the plant holds (NO_STATE -1: none; NOT_DELEGATING -2: it takes no current
loop), 1 if the plant applied a prediction at this stop and needs no answer (else 0), then the
stop's sequence number (exact in a float64 up to 2**53). `header.stamp` = the stop time.
parse_stop reads older layouts too (no currents: None; no `predicted`: 0).

`gates` (std_msgs/Float64MultiArray): either the six duties Q1..Q6 (any publisher, applied when
they arrive), or the lock-step answer GATE_FIELDS = Q1..Q6, seq, wake_ns, stamp_ns: the duties
for the stop `seq` (whose stamp was stamp_ns), and the sim time [ns] at which the commutator
wants to be asked again at the latest (NO_WAKE: only at the next Hall edge), followed by K >= 0
predictions of PREDICTION_FIELDS = Q1..Q6, wake_ns each (9 + 7 K values; layout.dim[0] =
(GATES_LABEL, 9, 9), and with K > 0 dim[1] = (PREDICTION_LABEL, K, 7)), or by the
delegation DELEGATION_FIELDS = state_version, state_sent (11 values; dim[1] =
(DELEGATION_LABEL, 1, 2)).

Predictions (lock-step without a round trip per stop). Prediction 1 is what the commutator
would answer at the answer's own wake time w0 for the same Hall code, i.e. if no Hall edge
comes first: its duties and its wake time w1; prediction j is the answer at w(j-1) given the
answers before it. They are computed by the commutator's exact update() from a snapshot of its
state (Commutator.snapshot/restore), so they are what it will answer, bit for bit. The plant:

- at a stop whose stamp is w(j-1) and whose code is the code of the answered stop (no Hall
  edge came first), applies prediction j as the answer to that stop, publishes the hall
  message as always with predicted = 1, and goes on WITHOUT waiting (Stop.predicted);
- anywhere else (a Hall edge, t_end, predictions used up, none sent) it drops the predictions,
  publishes the stop and waits for its answer, as without predictions;
- checks any answer to a predicted stop against what it applied (mispredictions, 0 always).

The commutator (Answerer) runs its update() at every stop: a stop its outstanding predictions
cover gets exactly that prediction, with no new ones, and is checked against that update
(Answerer.mispredicted, 0 always); the node publishes no answer to a covered stop that says
predicted = 1 (one publish per stop fewer on each side; a real-time plant applies no predictions
and says 0, so it gets every answer); any other stop ends them and gets a fresh answer with
up to `depth` predictions (none past NO_WAKE). A command (set-point, duty, enable, reset,
parameters) is applied at once when no prediction is outstanding, otherwise at the next stop
not covered (the plant waits there), so both sides always agree on what was applied; its
latency is at most one Hall sector. The plain 9-value answer (K = 0) is the protocol without
predictions; a real-time plant ignores predictions.

Current and torque modes. Each current-loop tick is a wake time and the commutator computes it
from the currents of that stop, so predictions cannot cover it: without delegation every tick
is a round trip. The delegated current loop removes them, exactly:

- a plant that can run the loop says so in each stop (state_version >= NO_STATE); the
  commutator (Answerer(delegate=True), current or torque mode, gates on) answers with a
  delegation: its state version V, and state_sent = 1 when the plant's version is not V, the
  state (state_transfer.dump_state) then going on `commutator_state` (std_msgs/UInt8MultiArray:
  seq and V as two little-endian int64, then the bytes) before the answer;
- the plant keeps that state as its shadow Commutator (after an answer without state it runs
  the shadow on the answered stop and checks it gives the same answer: a mismatch drops the
  shadow); at every following wake time with the same Hall code it runs the shadow's update
  with the currents measured there and applies the answer without a round trip;
- the next Hall edge, t_end or the MAX_BATCHED_TICKS-th tick is a stop the plant waits for:
  it travels on `current_ticks` (std_msgs/Float64MultiArray) instead of `hall`, holding the
  stop's TICKS_STOP_FIELDS (dim[0] = (TICKS_STOP_LABEL, 1, ...)) and one row of TICK_FIELDS
  per tick the shadow ran (dim[1] = (TICKS_LABEL, rows, 12)): its time, code, currents, the
  duties applied and the wake time;
- the commutator replays those rows through its own update() (the answers compared with the
  duties and wakes the plant applied: replay_mismatches, 0 always; a mismatch changes V, so its
  state goes to the plant again), then runs the commands it held back (a delegation is
  outstanding from the answer to the next stop; each command changes V), then answers the stop.

The shadow starts from the commutator's exact state and gets the same inputs, so every tick is
the update the commutator would have made: the run is the round-trip-per-tick run, bit for bit.
"""

from __future__ import annotations

import json
import math
import struct
from collections import deque
from collections.abc import Callable, Sequence
from typing import NamedTuple

from .conventions import HALL_NAMES, SWITCHES

NS_PER_S = 1_000_000_000
NO_WAKE = -1

HALL_FIELDS = ('code',) + HALL_NAMES
SWITCH_LABELS = tuple(f'Q{i}' for i in range(1, 7))
GATE_FIELDS = SWITCH_LABELS + ('seq', 'wake_ns', 'stamp_ns')
PLAIN_GATES = 6
ANSWER_LENGTH = len(GATE_FIELDS)
GATES_LABEL = ','.join(GATE_FIELDS)
PREDICTION_FIELDS = SWITCH_LABELS + ('wake_ns',)
PREDICTION_LENGTH = len(PREDICTION_FIELDS)
PREDICTION_LABEL = 'predictions:' + ','.join(PREDICTION_FIELDS)
MAX_PREDICTIONS = 64
# The delegated current loop (module docstring): the stop's currents and what the plant holds.
CURRENT_FIELDS = ('ia', 'ib', 'ic')
STOP_FIELDS = CURRENT_FIELDS + ('state_version',)
PREDICTED_FIELD = 'predicted'    # hall: 1 where the plant applied a prediction (no answer due)
NO_STATE = -1                # the plant holds no shadow commutator
NOT_DELEGATING = -2          # the plant runs no current loop: ask at every tick
DELEGATION_FIELDS = ('state_version', 'state_sent')
DELEGATED_LENGTH = ANSWER_LENGTH + len(DELEGATION_FIELDS)
DELEGATION_LABEL = 'delegation:' + ','.join(DELEGATION_FIELDS)
TICK_FIELDS = ('stamp_ns', 'code') + CURRENT_FIELDS + SWITCH_LABELS + ('wake_ns',)
TICK_LENGTH = len(TICK_FIELDS)
TICKS_LABEL = 'ticks:' + ','.join(TICK_FIELDS)
# The stop that ends a delegation, at the head of its current_ticks message.
TICKS_STOP_FIELDS = ('seq', 'stamp_ns', 'code') + STOP_FIELDS
TICKS_STOP_LABEL = 'stop:' + ','.join(TICKS_STOP_FIELDS)
MAX_BATCHED_TICKS = 512      # a round trip at least this often (bounds message and latency)
# A tick the plant ran on its shadow: stamp_ns, code, ia, ib, ic, the six duties, wake_ns.
TickRow = tuple[float, ...]
# A prediction: the six duties and the wake time [ns] of the answer at the previous wake time.
Prediction = tuple[tuple[float, ...], int]

# Telemetry batch (std_msgs/Float64MultiArray, row-major): dim[0] = ('samples', rows),
# dim[1] = (TELEMETRY_LABEL, columns). The plant's sample columns, in this order.
TELEMETRY_COLUMNS = ('t', 'ia', 'ib', 'ic', 'va', 'vb', 'vc', 'vn', 'torque', 'omega_m',
                     'theta_e', 'hall_code')
TELEMETRY_LABEL = ','.join(TELEMETRY_COLUMNS)

assert len(SWITCHES) == PLAIN_GATES

# What each node says about itself, for whoever analyses a recording: std_msgs/String holding a
# JSON document (which YAML readers read too), published with transient-local durability at
# start-up and whenever it changes. plant: {"parameters": PlantParams, "options": {...}};
# commutator: {"parameters": CommutatorParams and SpeedLoopParams, "speed_setpoint": rad/s}.
PLANT_DESCRIPTION = 'plant_description'
COMMUTATOR_DESCRIPTION = 'commutator_description'


def description(document: dict) -> str:
    """A node description as text (JSON, sorted keys: the same state gives the same text)."""
    return json.dumps(document, sort_keys=True)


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


def hall_names(sensors: int) -> list[str]:
    return list(HALL_FIELDS[:1 + sensors] + STOP_FIELDS) + [PREDICTED_FIELD, 'seq']


def hall_positions(code: int, sensors: int, seq: int,
                   currents: Sequence[float] = (0.0, 0.0, 0.0),
                   state_version: int = NO_STATE, predicted: bool = False) -> list[float]:
    levels = [float((code >> (sensors - 1 - i)) & 1) for i in range(sensors)]
    return ([float(code)] + levels + [float(i) for i in currents]
            + [float(state_version), float(predicted), float(seq)])


class StopMessage(NamedTuple):
    """What a hall message says about its stop (parse_stop)."""

    code: int
    seq: int | None                                  # None: a message without one
    currents: tuple[float, float, float] | None      # A, at the stop; None: not sent
    state_version: int = NOT_DELEGATING              # the plant's shadow (NO_STATE: none)
    predicted: bool = False                          # the plant applied a prediction here


def parse_stop(names: Sequence[str], position: Sequence[float]) -> StopMessage:
    """A hall JointState's entries by name; older layouts (no currents, no seq) read too."""
    code, seq = parse_hall(names, position)
    if len(position) != len(names):
        return StopMessage(code, seq, None)
    entry = dict(zip(names, position, strict=True))
    currents = None
    if all(name in entry for name in CURRENT_FIELDS):
        currents = (entry['ia'], entry['ib'], entry['ic'])
    return StopMessage(code, seq, currents, int(entry.get('state_version', NOT_DELEGATING)),
                       bool(entry.get(PREDICTED_FIELD, 0.0)))


def parse_hall(names: Sequence[str], position: Sequence[float]) -> tuple[int, int | None]:
    """(code, seq) from a hall JointState; seq is None when the message carries none."""
    if len(names) and names[0] == 'code' and len(position):
        code = int(position[0])
        seq = None
        if names[-1] == 'seq' and len(position) == len(names):
            seq = int(position[-1])
        return code, seq
    try:
        return int(position[list(names).index('code')]), None
    except ValueError:
        raise ValueError(f'hall message has no "code" entry (names {list(names)})') from None


def answer_data(duties: Sequence[float], seq: int, wake: int, stamp: int) -> list[float]:
    return [float(d) for d in duties] + [float(seq), float(wake), float(stamp)]


def parse_gates(data: Sequence[float]) -> tuple[list[float], int | None, int, int | None]:
    """(duties, seq, wake_ns, stamp_ns) of a gates message; seq None for a plain 6-duty one.
    An answer's predictions, if any, are read by `parse_predictions`."""
    n = len(data)
    if n == PLAIN_GATES:
        return [float(d) for d in data], None, NO_WAKE, None
    if n == DELEGATED_LENGTH or (n >= ANSWER_LENGTH
                                 and (n - ANSWER_LENGTH) % PREDICTION_LENGTH == 0):
        return ([float(d) for d in data[:6]], int(data[6]), int(data[7]), int(data[8]))
    raise ValueError(f'gates message must hold {PLAIN_GATES} duties Q1..Q6 or the '
                     f'{ANSWER_LENGTH} fields {GATES_LABEL} and {PREDICTION_LENGTH} per '
                     f'prediction or {len(DELEGATION_FIELDS)} of delegation; got {n} values')


def parse_delegation(data: Sequence[float]) -> tuple[int, bool] | None:
    """(state_version, state_sent) of a delegated answer; None for any other gates message."""
    if len(data) != DELEGATED_LENGTH:
        return None
    return int(data[ANSWER_LENGTH]), bool(data[ANSWER_LENGTH + 1])


def parse_predictions(data: Sequence[float]) -> list[Prediction]:
    """The predictions of a lock-step answer (after its 9 fields): (duties, wake_ns) each."""
    return [(tuple(float(d) for d in data[i:i + 6]), int(data[i + 6]))
            for i in range(ANSWER_LENGTH, len(data) - PREDICTION_LENGTH + 1, PREDICTION_LENGTH)]


def answer(commutator, stamp: int, code: int,
           currents: tuple[float, float, float] | None = None) -> tuple[Sequence[float], int]:
    """The commutator's answer to a stop: its duties and wake time in ns (rounded up).

    The one place the commutator node, the plant's shadow and the in-process driver compute
    it, so every run sees the same floats. currents: the phase currents at the stop (None:
    not measured; a commutator-like object then needs only update(t, code)).
    """
    if currents is None:
        out = commutator.update(ns_to_s(stamp), code)
    else:
        out = commutator.update(ns_to_s(stamp), code, currents)
    return out.duties, wake_ns(out.wake_time)


def predictions(commutator, code: int, wake: int, depth: int) -> list[Prediction]:
    """The answers at wake, then at each next wake, for `code` (no Hall edge): at most `depth`,
    none past NO_WAKE; the commutator's state is left as it was. Empty where the commutator
    cannot predict (current and torque modes: their ticks need currents)."""
    if depth <= 0 or wake == NO_WAKE or commutator.current_params.regulated:
        return []
    found: list[Prediction] = []
    saved = commutator.snapshot()
    try:
        while len(found) < depth and wake != NO_WAKE:
            out = commutator.update(ns_to_s(wake), code)
            wake = wake_ns(out.wake_time)
            found.append((tuple(out.duties), wake))
    finally:
        commutator.restore(saved)
    return found


OFF_DUTIES = (0.0,) * 6


class Delegation(NamedTuple):
    """What a delegated answer adds: the state version the plant's shadow must hold to run
    the current loop, and that state (dump_state bytes) when the plant does not hold it."""

    version: int
    state: bytes | None


class Answer(NamedTuple):
    duties: Sequence[float]
    wake: int                                # ns, rounded up; NO_WAKE: none
    predictions: list[Prediction]
    delegation: Delegation | None = None     # None: ask me at the next wake time


class Answerer:
    """The commutator's side of the lock-step protocol (see the module docstring): answers
    stops, sends predictions and honours those outstanding, delegates the current loop and
    replays the ticks the plant ran, and holds back commands while either is outstanding.

    commutator: a Commutator, or whatever replaced it (the attribute may be set); depth: the
    most predictions per answer (0: the plain protocol); delegate: in the current and torque
    modes, let a plant that asks for it run the current loop between Hall edges.
    """

    def __init__(self, commutator, depth: int = 0, delegate: bool = False):
        if not (isinstance(depth, int) and 0 <= depth <= MAX_PREDICTIONS):
            raise ValueError(f'prediction depth must be a whole number in [0, '
                             f'{MAX_PREDICTIONS}], got {depth!r}')
        self.commutator = commutator
        self.depth = depth
        self.delegate = delegate
        self.gates_on = True               # False: every answer all off (enable service)
        self.outstanding: deque[tuple[int, int, tuple[float, ...], int]] = deque()
        self.deferred: list[Callable[[], None]] = []
        self.covered = 0                   # stops answered from a prediction
        self.mispredicted = 0              # of them, where update() disagreed (a bug: 0)
        # Delegation: the state version changes whenever something other than update() may
        # have changed the commutator (a command, a restart, a replay that disagreed).
        self.version = 0
        self.delegated = False             # the plant may be running ticks on our state
        self.replayed = 0                  # ticks the plant ran, replayed here
        self.replay_mismatches = 0         # of them, answers unlike the plant's (a bug: 0)
        self.states_sent = 0

    def covers(self, stamp: int, code: int) -> bool:
        """Whether the next outstanding prediction is the answer to this stop."""
        pending = self.outstanding
        return bool(pending) and pending[0][0] == stamp and pending[0][1] == code

    def answer(self, stamp: int, code: int, currents: tuple[float, float, float] | None = None
               ) -> tuple[Sequence[float], int, list[Prediction]]:
        """(duties, wake_ns, predictions) for the stop at `stamp` with Hall code `code` and
        the phase currents measured there (None: the commutator needs none)."""
        pending = self.outstanding
        if self.covers(stamp, code):
            _, _, promised, promised_wake = pending.popleft()
            got, got_wake = answer(self.commutator, stamp, code, currents)
            self.covered += 1
            if got_wake != promised_wake or (tuple(got) != promised and self.gates_on):
                self.mispredicted += 1
            if not pending:
                self.run_deferred()
            return promised, promised_wake, []
        pending.clear()
        self.delegated = False
        self.run_deferred()
        duties, wake = answer(self.commutator, stamp, code, currents)
        found = predictions(self.commutator, code, wake, self.depth)
        if not self.gates_on:
            duties = OFF_DUTIES
            found = [(OFF_DUTIES, w) for _, w in found]
        at = wake
        for d, w in found:
            pending.append((at, code, d, w))
            at = w
        return duties, wake, found

    def answer_stop(self, stamp: int, code: int,
                    currents: tuple[float, float, float] | None = None,
                    ticks: Sequence[TickRow] = (), plant_version: int = NOT_DELEGATING
                    ) -> Answer:
        """The answer to a stop that may end a delegation: the ticks the plant ran since the
        last answer are replayed first (each checked against what the plant applied), then
        held commands run, then the stop is answered; delegated again where allowed, with
        the state attached if the plant's shadow (plant_version) is not this one."""
        if ticks:
            self.replay(ticks)
        self.delegated = False
        duties, wake, found = self.answer(stamp, code, currents)
        if not (self.delegate and plant_version != NOT_DELEGATING and self.gates_on
                and getattr(self.commutator, 'current_params', None) is not None
                and self.commutator.current_params.regulated and not self.outstanding):
            return Answer(duties, wake, found)
        self.delegated = True
        state = None
        if plant_version != self.version:
            from .state_transfer import dump_state
            state = dump_state(self.commutator)
            self.states_sent += 1
        return Answer(duties, wake, [], Delegation(self.version, state))

    def replay(self, ticks: Sequence[TickRow]) -> int:
        """Run the updates the plant ran on its shadow, from their rows; the number whose
        answer differs from what the plant applied (each a bug, counted; the state then goes
        to the plant again)."""
        commutator = self.commutator
        bad = 0
        for row in ticks:
            stamp, code = int(row[0]), int(row[1])
            duties, wake = answer(commutator, stamp, code, (row[2], row[3], row[4]))
            if wake != int(row[11]) or tuple(duties) != tuple(row[5:11]):
                bad += 1
        self.replayed += len(ticks)
        if bad:
            self.replay_mismatches += bad
            self.version += 1
        return bad

    def defer(self, action: Callable[[], None]) -> bool:
        """Run `action` (a change of the commutator's commands or state) now if no prediction
        or delegation is outstanding, else at the next stop not covered; True if it ran
        now."""
        if self.outstanding or self.delegated:
            self.deferred.append(action)
            return False
        action()
        self.version += 1
        return True

    def run_deferred(self) -> None:
        actions, self.deferred = self.deferred, []
        for action in actions:
            action()
        if actions:
            self.version += 1

    def restart(self, commutator) -> None:
        """A new commutator (the plant restarted): predictions and delegation dropped, held
        commands run."""
        self.commutator = commutator
        self.outstanding.clear()
        self.delegated = False
        self.version += 1
        self.run_deferred()


# -- CDR: the two lock-step messages as bytes (no message objects on the hot path) ----------
# rclpy publishes bytes as a serialised message and hands raw subscriptions bytes, which skips
# building Python message objects (tens of us per message). The layouts are the standard
# sensor_msgs/JointState and std_msgs/Float64MultiArray in XCDR1: a 4-byte encapsulation
# header, then fields aligned to their size counted from its end.

class _CdrReader:
    def __init__(self, buf: bytes):
        if len(buf) < 4 or buf[1] not in (0, 1):
            raise ValueError('not a CDR message')
        self.buf, self.pos = buf, 4
        self.end = '<' if buf[1] == 1 else '>'

    def _align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def u32(self) -> int:
        self._align(4)
        (value,) = struct.unpack_from(self.end + 'I', self.buf, self.pos)
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        text = self.buf[self.pos:self.pos + max(n - 1, 0)].decode()
        self.pos += n
        return text

    def doubles(self) -> tuple[float, ...]:
        n = self.u32()
        if not n:
            return ()
        self._align(8)
        values = struct.unpack_from(f'{self.end}{n}d', self.buf, self.pos)
        self.pos += 8 * n
        return values


class _CdrWriter:
    def __init__(self):
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def _align(self, n: int) -> None:
        self.buf += b'\x00' * ((-(len(self.buf) - 4)) % n)

    def u32(self, value: int) -> None:
        self._align(4)
        self.buf += struct.pack('<I', value)

    def string(self, text: str) -> None:
        data = text.encode() + b'\x00'
        self.u32(len(data))
        self.buf += data

    def doubles(self, values: Sequence[float]) -> int:
        """Writes the sequence; returns the offset of its first double."""
        self.u32(len(values))
        if values:
            self._align(8)
        at = len(self.buf)
        self.buf += struct.pack(f'<{len(values)}d', *values)
        return at


def decode_joint_state(buf: bytes) -> tuple[int, list[str], tuple[float, ...]]:
    """(stamp_ns, name, position) of a serialised sensor_msgs/JointState."""
    r = _CdrReader(buf)
    sec, nanosec = struct.unpack_from(r.end + 'iI', buf, 4)
    r.pos = 12
    r.string()                                   # frame_id
    names = [r.string() for _ in range(r.u32())]
    return sec * NS_PER_S + nanosec, names, r.doubles()


class HallDecoder:
    """decode_joint_state for a stream of messages of one layout: the frame and names of the
    last message are kept, and a message whose bytes from its frame_id to its position
    values are the same is read with one comparison and one unpack."""

    def __init__(self):
        self._prefix = b''
        self._names: list[str] = []
        self._format = ''
        self._end = 0

    def decode(self, buf: bytes) -> tuple[int, list[str], tuple[float, ...]]:
        end = self._end
        if end and len(buf) >= end and buf[12:end] == self._prefix:
            sec, nanosec = struct.unpack_from('<iI', buf, 4)
            return (sec * NS_PER_S + nanosec, self._names,
                    struct.unpack_from(self._format, buf, end))
        stamp, names, position = decode_joint_state(buf)
        if buf[1] == 1 and len(names) == len(position) and position:
            # The values end where velocity's count starts; they start 8 bytes per value back.
            r = _CdrReader(buf)
            r.pos = 12
            r.string()
            for _ in range(r.u32()):
                r.string()
            r.u32()
            r._align(8)
            self._prefix, self._end = bytes(buf[12:r.pos]), r.pos
            self._names, self._format = names, f'<{len(position)}d'
        return stamp, names, position


def decode_float64_array(buf: bytes) -> tuple[float, ...]:
    """data of a serialised std_msgs/Float64MultiArray."""
    r = _CdrReader(buf)
    for _ in range(r.u32()):                     # layout.dim
        r.string()
        r.u32()
        r.u32()
    r.u32()                                      # layout.data_offset
    return r.doubles()


class HallEncoder:
    """Serialised hall JointState messages for one set of sensors: stamp and values patched."""

    def __init__(self, sensors: int, frame_id: str = 'hall'):
        self.sensors = sensors
        w = _CdrWriter()
        w.buf += struct.pack('<iI', 0, 0)
        w.string(frame_id)
        names = hall_names(sensors)
        w.u32(len(names))
        for name in names:
            w.string(name)
        self._values_at = w.doubles([0.0] * len(names))
        w.u32(0)                                 # velocity
        w.u32(0)                                 # effort
        self._template = bytes(w.buf)
        self._format = f'<{len(names)}d'

    def encode(self, stamp: int, code: int, seq: int,
               currents: Sequence[float] = (0.0, 0.0, 0.0),
               state_version: int = NO_STATE, predicted: bool = False) -> bytes:
        buf = bytearray(self._template)
        sec, nanosec = divmod(stamp, NS_PER_S)
        struct.pack_into('<iI', buf, 4, sec, nanosec)
        struct.pack_into(self._format, buf, self._values_at,
                         *hall_positions(code, self.sensors, seq, currents, state_version,
                                         predicted))
        return bytes(buf)


class GatesEncoder:
    """Serialised lock-step answers (Float64MultiArray with the GATE_FIELDS layout, then the
    predictions); one template per number of predictions."""

    def __init__(self):
        self._templates: dict[int, tuple[bytes, int, str]] = {}

    def _template(self, k: int) -> tuple[bytes, int, str]:
        """k predictions; k = -1: a delegated answer."""
        w = _CdrWriter()
        w.u32(1 if k == 0 else 2)
        w.string(GATES_LABEL)
        w.u32(ANSWER_LENGTH)
        w.u32(ANSWER_LENGTH)
        if k > 0:
            w.string(PREDICTION_LABEL)
            w.u32(k)
            w.u32(PREDICTION_LENGTH)
        elif k < 0:
            w.string(DELEGATION_LABEL)
            w.u32(1)
            w.u32(len(DELEGATION_FIELDS))
        w.u32(0)
        n = DELEGATED_LENGTH if k < 0 else ANSWER_LENGTH + k * PREDICTION_LENGTH
        at = w.doubles([0.0] * n)
        made = self._templates[k] = (bytes(w.buf), at, f'<{n}d')
        return made

    def encode(self, duties: Sequence[float], seq: int, wake: int, stamp: int,
               predicted: Sequence[Prediction] = (),
               delegation: tuple[int, bool] | None = None) -> bytes:
        """delegation: (state_version, state_sent) of a delegated answer (no predictions)."""
        k = -1 if delegation is not None else len(predicted)
        template, at, fmt = self._templates.get(k) or self._template(k)
        values = answer_data(duties, seq, wake, stamp)
        if delegation is not None:
            values += [float(delegation[0]), float(delegation[1])]
        for d, w in predicted:
            values += [*d, float(w)]
        buf = bytearray(template)
        struct.pack_into(fmt, buf, at, *values)
        return bytes(buf)


def encode_ticks(stamp: int, code: int, seq: int, currents: Sequence[float],
                 state_version: int, rows: Sequence[TickRow]) -> bytes:
    """The current_ticks message (std_msgs/Float64MultiArray): the stop that ends a delegation
    (TICKS_STOP_FIELDS: what its hall message would say) followed by the rows of the ticks the
    plant ran on its shadow before it (TICK_FIELDS each); dim[0] = (TICKS_STOP_LABEL, 1, ...),
    dim[1] = (TICKS_LABEL, rows, TICK_LENGTH)."""
    w = _CdrWriter()
    w.u32(2)
    w.string(TICKS_STOP_LABEL)
    w.u32(1)
    w.u32(len(TICKS_STOP_FIELDS) + TICK_LENGTH * len(rows))
    w.string(TICKS_LABEL)
    w.u32(len(rows))
    w.u32(TICK_LENGTH)
    w.u32(0)
    flat = [float(seq), float(stamp), float(code), *currents, float(state_version)]
    for row in rows:
        flat.extend(row)
    w.doubles(flat)
    return bytes(w.buf)


def decode_ticks(buf: bytes) -> tuple[int, StopMessage, list[TickRow]]:
    """(stamp_ns, the stop, the rows) of a serialised current_ticks message."""
    data = decode_float64_array(buf)
    head = len(TICKS_STOP_FIELDS)
    if len(data) < head or (len(data) - head) % TICK_LENGTH:
        raise ValueError(f'current_ticks message must hold {TICKS_STOP_LABEL} and rows of '
                         f'{TICK_LENGTH} values ({TICKS_LABEL}); got {len(data)} values')
    seq, stamp, code, ia, ib, ic, version = data[:head]
    stop = StopMessage(int(code), int(seq), (ia, ib, ic), int(version))
    return int(stamp), stop, [tuple(data[i:i + TICK_LENGTH])
                              for i in range(head, len(data), TICK_LENGTH)]


_STATE_HEADER = struct.Struct('<qq')


def encode_state(seq: int, version: int, state: bytes) -> bytes:
    """The commutator_state message (std_msgs/UInt8MultiArray): data = seq and state_version
    (two little-endian int64), then the state (state_transfer.dump_state)."""
    w = _CdrWriter()
    w.u32(0)                                     # layout.dim
    w.u32(0)                                     # layout.data_offset
    payload = _STATE_HEADER.pack(seq, version) + state
    w.u32(len(payload))
    w.buf += payload
    return bytes(w.buf)


def decode_state(buf: bytes) -> tuple[int, int, bytes]:
    """(seq, state_version, state) of a serialised commutator_state message."""
    r = _CdrReader(buf)
    for _ in range(r.u32()):
        r.string()
        r.u32()
        r.u32()
    r.u32()
    n = r.u32()
    payload = buf[r.pos:r.pos + n]
    if len(payload) != n or n < _STATE_HEADER.size:
        raise ValueError(f'commutator_state message too short ({len(payload)} bytes)')
    seq, version = _STATE_HEADER.unpack_from(payload)
    return seq, version, bytes(payload[_STATE_HEADER.size:])
