"""The seed's closed forms for a 3-Hall commutation, against each commutation of a run.

For a commutation with the non-commutating phase carrying I, back-EMF E = ke omega and the
line voltage U applied across the incoming and the non-commutating phase (U = Ud at full duty,
d Ud with averaged PWM):
- eq. 7: commutation time t = 3 I L / (U + 2E + 3 I R);
- eq. 9 with its missing factor I: dT = 2 ke I (U - 4E) / (U + 2E + 3 I R);
- the exact solution of the same linear circuit (flat EMFs): t = (L/R) ln(1 + 3IR / (U + 2E))
  and dT = 2 ke I (U - 4E - 3IR) / (U + 2E + 3IR).
The measured commutation ends when the outgoing current reaches zero (the phase then floats at
exactly 0 A); the measured dip is the torque there minus the torque just before the edge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .metrics import PHASE_NAMES, Motor


def eq7_time(current: float, line_voltage: float, emf: float, motor: Motor) -> float:
    return 3.0 * current * motor.inductance / (
        line_voltage + 2.0 * emf + 3.0 * current * motor.resistance)


def eq9_dip(current: float, line_voltage: float, emf: float, motor: Motor) -> float:
    return 2.0 * motor.ke * current * (line_voltage - 4.0 * emf) / (
        line_voltage + 2.0 * emf + 3.0 * current * motor.resistance)


def exact_time(current: float, line_voltage: float, emf: float, motor: Motor) -> float:
    return motor.inductance / motor.resistance * math.log1p(
        3.0 * current * motor.resistance / (line_voltage + 2.0 * emf))


def exact_dip(current: float, line_voltage: float, emf: float, motor: Motor) -> float:
    ir3 = 3.0 * current * motor.resistance
    return 2.0 * motor.ke * current * (line_voltage - 4.0 * emf - ir3) / (
        line_voltage + 2.0 * emf + ir3)


@dataclass(frozen=True)
class Commutation:
    t: float                # s, the Hall edge
    incoming: str           # 'A+' ... 'C-': the phase that takes over, and its side
    current: float          # A, |i| of the non-commutating phase at the edge
    emf: float              # V, ke |omega|
    line_voltage: float     # V, incoming minus non-commutating terminal, just after the edge
    time: float             # s, measured: edge to the outgoing current's zero
    dip: float              # N*m, measured: torque there minus torque before the edge
    eq7: float
    eq9: float
    exact_time: float
    exact_dip: float


def _conducting(columns: Mapping[str, np.ndarray], k: int) -> set[int]:
    return {p for p, name in enumerate(PHASE_NAMES) if columns[f'i{name}'][k] != 0.0}


def commutations(columns: Mapping[str, np.ndarray], motor: Motor) -> list[Commutation]:
    """Every complete two-phase to two-phase commutation in the samples (3-Hall runs)."""
    t, torque, code = columns['t'], columns['torque'], columns['hall_code']
    edges = np.nonzero(np.diff(code) != 0)[0] + 1
    found = []
    for start, end in zip(edges[:-1], edges[1:], strict=True):
        before, after = _conducting(columns, start - 1), _conducting(columns, end - 1)
        if len(before) != 2 or len(after) != 2 or len(before & after) != 1:
            continue
        (stay,), (out,), (inc,) = before & after, before - after, after - before
        i_out = columns[f'i{PHASE_NAMES[out]}'][start:end]
        zero = np.nonzero(i_out == 0.0)[0]
        if zero.size == 0 or zero[0] < 2:
            continue
        k = start + int(zero[0])
        # The outgoing current is smooth up to its zero: extrapolate its last two samples.
        i1, i0 = columns[f'i{PHASE_NAMES[out]}'][k - 1], columns[f'i{PHASE_NAMES[out]}'][k - 2]
        dt = t[k - 1] - t[k - 2]
        t_zero = t[k - 1] - i1 / ((i1 - i0) / dt)
        torque_zero = torque[k - 1] + (torque[k - 1] - torque[k - 2]) / dt * (t_zero - t[k - 1])
        current = abs(columns[f'i{PHASE_NAMES[stay]}'][start - 1])
        emf = motor.ke * abs(columns['omega_m'][start])
        sign = 1.0 if columns[f'i{PHASE_NAMES[stay]}'][start - 1] < 0 else -1.0
        volts = sign * (columns[f'v{PHASE_NAMES[inc]}'][start]
                        - columns[f'v{PHASE_NAMES[stay]}'][start])
        found.append(Commutation(
            t=float(t[start]), incoming=PHASE_NAMES[inc].upper() + ('+' if sign > 0 else '-'),
            current=float(current), emf=float(emf), line_voltage=float(volts),
            time=float(t_zero - t[start]), dip=float(torque_zero - torque[start - 1]),
            eq7=eq7_time(current, volts, emf, motor), eq9=eq9_dip(current, volts, emf, motor),
            exact_time=exact_time(current, volts, emf, motor),
            exact_dip=exact_dip(current, volts, emf, motor)))
    return found
