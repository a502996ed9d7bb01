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

import math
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
