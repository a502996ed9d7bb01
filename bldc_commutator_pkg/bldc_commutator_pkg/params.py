"""Commutator and speed-loop parameters: name, unit, default, range and meaning in one table.

The dataclasses take their defaults from SPECS and validate themselves against it, so a
parameter's name, unit and range are written only here; docs, the ROS node and the terminal
commands read the same table. The Spec type is shared with the plant (specs.py).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .conventions import HALL_COUNTS, PWM_SCHEMES
from .specs import ParameterError, Spec, by_name, default_field, markdown_table, validate_dataclass

SPECS: dict[str, Spec] = by_name((
    # Commutator (Hall decoding, tables, PWM, safety, speed estimate). What the hardware is
    # (sensors, pole pairs) is read-only: the node takes it at start-up only.
    Spec('hall_count', '-', 'commutation mode: 3 = 6-state table, 6 = 12-state table',
         kind=int, default=6, choices=HALL_COUNTS, read_only=True),
    Spec('sensors_fitted', '-', 'Hall sensors in the input code (3 or 6); None = hall_count. '
         '6 with hall_count 3 runs a 6-Hall set in 3-Hall mode (code >> 3)',
         kind=int, default=None, choices=HALL_COUNTS, optional=True, read_only=True),
    Spec('pole_pairs', '-', 'pole pairs, to turn electrical speed into rad/s mechanical',
         kind=int, default=4, low=1, high=100, read_only=True),
    Spec('pwm_scheme', '-', 'h_pwm_l_on: high switch chops, low stays on; h_on_l_pwm: the '
         'reverse; both_pwm: both chop', kind=str, default='h_pwm_l_on', choices=PWM_SCHEMES),
    Spec('dead_time', 's', 'time a switch must have been off before its leg partner may turn '
         'on', default=1e-6, low=0.0, high=1e-3),
    Spec('speed_edges', 'edges', 'Hall edges averaged by the speed estimate; None = one '
         'electrical revolution (6 or 12), which cancels sensor mounting errors',
         kind=int, default=None, low=1, high=96, optional=True, read_only=True),
    Spec('standstill_timeout', 's', 'no Hall edge for this long means speed 0',
         default=0.05, low=1e-6, high=10.0),
    Spec('recovery_hold', 's', 'after a Hall fault, gates stay off until the code has been '
         'valid this long', default=5e-4, low=0.0, high=1.0),
    Spec('chatter_edges', 'edges', 'back-and-forth steps across one sector boundary under a '
         'steady command that mean miswired Halls (latched fault)',
         kind=int, default=4, low=2, high=100),
    Spec('retry_limit', 'faults', 'gates-off Hall faults recovered automatically without a '
         'clean electrical revolution between them; one more latches a wiring fault',
         kind=int, default=3, low=0, high=1000),
    # Speed loop.
    Spec('kp', '1/(rad/s)', 'proportional gain: duty per rad/s (mechanical) of error',
         default=2e-3, low=0.0, high=10.0),
    Spec('ki', '1/rad', 'integral gain: duty per rad of accumulated speed error',
         default=0.2, low=0.0, high=1e4),
    Spec('duty_max', '-', 'largest duty the loop or the open-loop mode may command',
         default=1.0, low=0.0, high=1.0),
    Spec('setpoint_rate_limit', 'rad/s^2', 'fastest change of the speed set-point the loop '
         'follows', default=2000.0, low=1e-3, high=1e7),
    Spec('control_rate_hz', 'Hz', 'speed-loop update rate (control ticks)',
         default=2000.0, low=1.0, high=1e6, read_only=True),
    Spec('reverse_braking', '-', 'let the loop command the reverse table to brake (plugging, '
         'no current limit); false: output stays on the set-point side of zero',
         kind=bool, default=False),
))

__all__ = ['SPECS', 'CommutatorParams', 'ParameterError', 'SpeedLoopParams',
           'parameter_table_markdown']


@dataclass(frozen=True)
class CommutatorParams:
    hall_count: int = default_field(SPECS['hall_count'])
    sensors_fitted: int | None = default_field(SPECS['sensors_fitted'])
    pole_pairs: int = default_field(SPECS['pole_pairs'])
    pwm_scheme: str = default_field(SPECS['pwm_scheme'])
    dead_time: float = default_field(SPECS['dead_time'])
    speed_edges: int | None = default_field(SPECS['speed_edges'])
    standstill_timeout: float = default_field(SPECS['standstill_timeout'])
    recovery_hold: float = default_field(SPECS['recovery_hold'])
    chatter_edges: int = default_field(SPECS['chatter_edges'])
    retry_limit: int = default_field(SPECS['retry_limit'])

    def __post_init__(self) -> None:
        validate_dataclass(self, SPECS)
        if self.sensors_fitted is not None and self.sensors_fitted < self.hall_count:
            raise ParameterError(f'CommutatorParams: sensors_fitted={self.sensors_fitted} '
                                 f'cannot feed hall_count={self.hall_count}')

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
    kp: float = default_field(SPECS['kp'])
    ki: float = default_field(SPECS['ki'])
    duty_max: float = default_field(SPECS['duty_max'])
    setpoint_rate_limit: float = default_field(SPECS['setpoint_rate_limit'])
    control_rate_hz: float = default_field(SPECS['control_rate_hz'])
    reverse_braking: bool = default_field(SPECS['reverse_braking'])

    def __post_init__(self) -> None:
        validate_dataclass(self, SPECS)


def parameter_table_markdown(cls: Any) -> str:
    """The README table of a parameter dataclass's fields, from SPECS."""
    return markdown_table(SPECS[field.name] for field in fields(cls))
