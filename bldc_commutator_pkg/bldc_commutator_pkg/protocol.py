"""What the plant node and the commutator node agree on over DDS (no ROS imports).

Times cross DDS as integer nanoseconds of sim time (header stamps):

- a plant stop at t [s] is stamped `stop_ns(t)`, t rounded to the nearest ns; the commutator
  computes with `ns_to_s(stamp)`, so both sides (and the in-process driver) see the same float;
- a wake time w [s] asked for by the commutator travels as `wake_ns(w)`, rounded UP, so the
  plant never stops before the commutator's deadline: `ns_to_s(wake_ns(w)) >= w` always.
  No wake time (w = inf) travels as NO_WAKE (-1).

`hall` (sensor_msgs/JointState, one message per plant stop): `name` = HALL_FIELDS[:1 + n] +
('seq',), `position` = the Hall code, each sensor's level (0/1, HA first), then the stop's
sequence number (exact in a float64 up to 2**53). `header.stamp` = the stop time.

`gates` (std_msgs/Float64MultiArray): either the six duties Q1..Q6 (any publisher, applied when
they arrive), or the lock-step answer GATE_FIELDS = Q1..Q6, seq, wake_ns, stamp_ns: the duties
for the stop `seq` (whose stamp was stamp_ns), and the sim time [ns] at which the commutator
wants to be asked again at the latest (NO_WAKE: only at the next Hall edge).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Sequence

from .conventions import HALL_NAMES, SWITCHES

NS_PER_S = 1_000_000_000
NO_WAKE = -1

HALL_FIELDS = ('code',) + HALL_NAMES
SWITCH_LABELS = tuple(f'Q{i}' for i in range(1, 7))
GATE_FIELDS = SWITCH_LABELS + ('seq', 'wake_ns', 'stamp_ns')
PLAIN_GATES = 6
ANSWER_LENGTH = len(GATE_FIELDS)
GATES_LABEL = ','.join(GATE_FIELDS)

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
    return list(HALL_FIELDS[:1 + sensors]) + ['seq']


def hall_positions(code: int, sensors: int, seq: int) -> list[float]:
    levels = [float((code >> (sensors - 1 - i)) & 1) for i in range(sensors)]
    return [float(code)] + levels + [float(seq)]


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
    """(duties, seq, wake_ns, stamp_ns) of a gates message; seq None for a plain 6-duty one."""
    n = len(data)
    if n == PLAIN_GATES:
        return [float(d) for d in data], None, NO_WAKE, None
    if n == ANSWER_LENGTH:
        return ([float(d) for d in data[:6]], int(data[6]), int(data[7]), int(data[8]))
    raise ValueError(f'gates message must hold {PLAIN_GATES} duties Q1..Q6 or the '
                     f'{ANSWER_LENGTH} fields {GATES_LABEL}; got {n} values')


def answer(commutator, stamp: int, code: int) -> tuple[Sequence[float], int]:
    """The commutator's answer to a stop: its duties and wake time in ns (rounded up).

    The one place both the commutator node and the in-process driver compute it, so the two
    runs see the same floats.
    """
    out = commutator.update(ns_to_s(stamp), code)
    return out.duties, wake_ns(out.wake_time)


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

    def encode(self, stamp: int, code: int, seq: int) -> bytes:
        buf = bytearray(self._template)
        sec, nanosec = divmod(stamp, NS_PER_S)
        struct.pack_into('<iI', buf, 4, sec, nanosec)
        struct.pack_into(self._format, buf, self._values_at,
                         *hall_positions(code, self.sensors, seq))
        return bytes(buf)


class GatesEncoder:
    """Serialised lock-step answers (Float64MultiArray with the GATE_FIELDS layout)."""

    def __init__(self):
        w = _CdrWriter()
        w.u32(1)
        w.string(GATES_LABEL)
        w.u32(ANSWER_LENGTH)
        w.u32(ANSWER_LENGTH)
        w.u32(0)
        self._values_at = w.doubles([0.0] * ANSWER_LENGTH)
        self._template = bytes(w.buf)
        self._format = f'<{ANSWER_LENGTH}d'

    def encode(self, duties: Sequence[float], seq: int, wake: int, stamp: int) -> bytes:
        buf = bytearray(self._template)
        struct.pack_into(self._format, buf, self._values_at,
                         *answer_data(duties, seq, wake, stamp))
        return bytes(buf)
