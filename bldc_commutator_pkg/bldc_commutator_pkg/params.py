"""Commutator and speed-loop parameters: name, unit, default, range and meaning in one table.

The dataclasses take their defaults from SPECS and validate themselves against it, so a
parameter's name, unit and range are written only here; docs and CLIs read the same table.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Spec:
    name: str
    unit: str
    default: object
    doc: str
    low: float | None = None          # inclusive bounds for numbers
    high: float | None = None
    choices: tuple | None = None      # allowed values instead of a range
    integer: bool = False
    optional: bool = False            # None allowed (meaning given in doc)

    def check(self, value, owner: str) -> None:
        where = f'{owner}.{self.name}'
        if value is None:
            if self.optional:
                return
            raise ValueError(f'{where} must be given, got None')
        if self.choices is not None:
            if value not in self.choices:
                raise ValueError(f'{where} must be one of {self.choices}, got {value!r}')
            return
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f'{where} [{self.unit}] must be a number, got {value!r}')
        if self.integer and int(value) != value:
            raise ValueError(f'{where} must be an integer, got {value!r}')
        if not math.isfinite(value):
            raise ValueError(f'{where} [{self.unit}] must be finite, got {value!r}')
        if (self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            raise ValueError(
                f'{where} = {value!r} {self.unit} is outside [{self.low}, {self.high}]')


SPECS = {s.name: s for s in (
    # Commutator (Hall decoding, tables, PWM, safety, speed estimate).
    Spec('hall_count', '-', 6, 'commutation mode: 3 = 6-state table, 6 = 12-state table',
         choices=(3, 6)),
    Spec('sensors_fitted', '-', None, 'Hall sensors in the input code (3 or 6); None = '
         'hall_count. 6 with hall_count 3 runs a 6-Hall set in 3-Hall mode (code >> 3)',
         choices=(3, 6), optional=True),
    Spec('pole_pairs', '-', 4, 'pole pairs, to turn electrical speed into rad/s mechanical',
         low=1, high=100, integer=True),
    Spec('pwm_scheme', '-', 'h_pwm_l_on', 'h_pwm_l_on: high switch chops, low stays on; '
         'h_on_l_pwm: the reverse; both_pwm: both chop',
         choices=('h_pwm_l_on', 'h_on_l_pwm', 'both_pwm')),
    Spec('dead_time', 's', 1e-6, 'time a switch must have been off before its leg partner '
         'may turn on', low=0.0, high=1e-3),
    Spec('speed_edges', 'edges', None, 'Hall edges averaged by the speed estimate; None = one '
         'electrical revolution (6 or 12), which cancels sensor mounting errors',
         low=1, high=96, integer=True, optional=True),
    Spec('standstill_timeout', 's', 0.05, 'no Hall edge for this long means speed 0',
         low=1e-6, high=10.0),
    Spec('recovery_hold', 's', 5e-4, 'after a Hall fault, gates stay off until the code has '
         'been valid this long', low=0.0, high=1.0),
    Spec('chatter_edges', 'edges', 4, 'back-and-forth steps across one sector boundary under a '
         'steady command that mean miswired Halls (latched fault)', low=2, high=100,
         integer=True),
    Spec('retry_limit', 'faults', 3, 'gates-off Hall faults recovered automatically without a '
         'clean electrical revolution between them; one more latches a wiring fault',
         low=0, high=1000, integer=True),
    # Speed loop.
    Spec('kp', '1/(rad/s)', 2e-3, 'proportional gain: duty per rad/s (mechanical) of error',
         low=0.0, high=10.0),
    Spec('ki', '1/rad', 0.2, 'integral gain: duty per rad of accumulated speed error',
         low=0.0, high=1e4),
    Spec('duty_max', '-', 1.0, 'largest duty the loop or the open-loop mode may command',
         low=0.0, high=1.0),
    Spec('setpoint_rate_limit', 'rad/s^2', 2000.0, 'fastest change of the speed set-point the '
         'loop follows', low=1e-3, high=1e7),
    Spec('control_rate_hz', 'Hz', 2000.0, 'speed-loop update rate (control ticks)',
         low=1.0, high=1e6),
    Spec('reverse_braking', '-', False, 'let the loop command the reverse table to brake '
         '(plugging, no current limit); False: output stays on the set-point side of zero',
         choices=(False, True)),
)}


def _default(name: str):
    return dataclasses.field(default=SPECS[name].default)


def _validate(instance) -> None:
    owner = type(instance).__name__
    for field in dataclasses.fields(instance):
        SPECS[field.name].check(getattr(instance, field.name), owner)


@dataclass(frozen=True)
class CommutatorParams:
    hall_count: int = _default('hall_count')
    sensors_fitted: int | None = _default('sensors_fitted')
    pole_pairs: int = _default('pole_pairs')
    pwm_scheme: str = _default('pwm_scheme')
    dead_time: float = _default('dead_time')
    speed_edges: int | None = _default('speed_edges')
    standstill_timeout: float = _default('standstill_timeout')
    recovery_hold: float = _default('recovery_hold')
    chatter_edges: int = _default('chatter_edges')
    retry_limit: int = _default('retry_limit')

    def __post_init__(self):
        _validate(self)
        if self.sensors_fitted is not None and self.sensors_fitted < self.hall_count:
            raise ValueError(f'CommutatorParams.sensors_fitted={self.sensors_fitted} cannot '
                             f'feed hall_count={self.hall_count}')

    @property
    def inputs(self) -> int:
        """Sensors in the code handed to update()."""
        return self.hall_count if self.sensors_fitted is None else self.sensors_fitted

    @property
    def edges_per_revolution(self) -> int:
        return 2 * self.hall_count

    @property
    def averaged_edges(self) -> int:
        return self.edges_per_revolution if self.speed_edges is None else self.speed_edges


@dataclass(frozen=True)
class SpeedLoopParams:
    kp: float = _default('kp')
    ki: float = _default('ki')
    duty_max: float = _default('duty_max')
    setpoint_rate_limit: float = _default('setpoint_rate_limit')
    control_rate_hz: float = _default('control_rate_hz')
    reverse_braking: bool = _default('reverse_braking')

    def __post_init__(self):
        _validate(self)


def parameter_table_markdown(cls) -> str:
    """A Markdown table of a parameter dataclass's fields, from SPECS."""
    rows = ['| parameter | unit | default | range | meaning |', '| --- | --- | --- | --- | --- |']
    for field in dataclasses.fields(cls):
        s = SPECS[field.name]
        allowed = (', '.join(repr(c) for c in s.choices) if s.choices is not None
                   else f'[{s.low:g}, {s.high:g}]')
        rows.append(f'| `{s.name}` | {s.unit} | {s.default!r} | {allowed} | {s.doc} |')
    return '\n'.join(rows)
