"""Commutator and speed-loop parameters: name, unit, default, range and meaning in one table.

The dataclasses take their defaults from SPECS and validate themselves against it, so a
parameter's name, unit and range are written only here; docs, the ROS node and the terminal
commands read the same table. The Spec type is shared with the plant (specs.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any

from ..interface.conventions import HALL_COUNTS, PWM_SCHEMES
from ..interface.specs import (
    ParameterError,
    Spec,
    by_name,
    default_field,
    markdown_table,
    validate_dataclass,
)
from .emf_shape import EMF_SHAPES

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
    Spec('chatter_edges', 'edges', 'back-and-forth steps across one sector boundary, while '
         'the command asks for more than two sectors of travel, that mean miswired Halls '
         '(latched fault)',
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
    Spec('gain_schedule_speed', 'rad/s', 'below this speed set-point (the ramped one, either '
         'way) the integral gain ki scales down in proportion to it, to ki / 4 at a quarter of '
         'it and below: the Hall edges that measure the rotor come in proportion to its speed, '
         'and a loop as fast as at speed limit-cycles between them (docs/commutator.md, speed '
         'loop); 0: ki at every speed', default=33.5, low=0.0, high=1e4),
    Spec('reverse_braking', '-', 'let the loop command the reverse table to brake (plugging, '
         'no current limit); false: output stays on the set-point side of zero',
         kind=bool, default=False),
))

# The current-regulated drive (control modes, the inner current loop, its feedback, the cascade
# speed loop and the controller's model of the motor for the torque estimate). Kept apart from
# SPECS so the voltage-mode parameter set, its docs and its node declarations stay as they were.
CONTROL_MODES = ('voltage', 'current', 'torque')
CURRENT_FEEDBACKS = ('dc_link', 'phase_peak', 'torque_estimate')

# The current-regulated drive is chosen at start-up: none of these change at run time.
CURRENT_LOOP_SPECS: dict[str, Spec] = by_name(dataclasses.replace(spec, read_only=True)
                                              for spec in (
    Spec('control_mode', '-', 'voltage: the speed loop sets the duty (no current loop); '
         'current: the speed loop asks the current loop for a current; torque: a torque '
         'command asks the current loop, no speed loop', kind=str, default='voltage',
         choices=CONTROL_MODES),
    Spec('current_feedback', '-', 'what the current loop regulates: dc_link (a single '
         'low-side shunt during the on-time), phase_peak (largest phase current magnitude) or '
         'torque_estimate (ke sum f(theta_hat) i_k / (2 ke)); a feedback function passed to '
         'Commutator overrides it', kind=str, default='dc_link', choices=CURRENT_FEEDBACKS),
    Spec('current_kp', '1/A', 'current-loop proportional gain: duty per A of error (default: '
         '1 kHz bandwidth on the default motor, 2L/Ud * 2 pi 1000)',
         default=0.1309, low=0.0, high=100.0),
    Spec('current_ki', '1/(A*s)', 'current-loop integral gain: duty per A*s of accumulated '
         'error (default: the PI zero on the line R/L pole, 2R/Ud * 2 pi 1000)',
         default=52.36, low=0.0, high=1e7),
    Spec('current_rate_hz', 'Hz', 'current-loop rate (control ticks), synchronous with the '
         'PWM carrier; a whole multiple of the speed loop\'s control_rate_hz',
         default=20e3, low=1.0, high=1e6, read_only=True),
    Spec('current_limit', 'A', 'largest current reference (cascade speed-loop output or '
         'torque command / (2 ke)); larger torque commands are clipped (status.torque_clipped)',
         default=30.0, low=0.0, high=1e4, low_open=True),
    Spec('speed_kp_current', 'A/(rad/s)', 'cascade speed loop, proportional gain: A of '
         'current reference per rad/s (mechanical) of error. Default: design_speed_gains on '
         'the default motor. With an ideal inner loop the speed plant is 2 ke / (J s + B); the '
         'Hall speed estimate averages one electrical revolution, a delay of about half of it '
         'plus half an edge interval, tau = pi / (p w_min) (1 + 1 / (2 hall_count)) = 22.9 ms '
         'at w_min = 40 rad/s, 3 Halls. Crossover wc = 1 / (3 tau) = 14.5 rad/s, '
         'kp = J wc / (2 ke) = 0.0218', default=0.0218, low=0.0, high=1e4),
    Spec('speed_ki_current', 'A/rad', 'cascade speed loop, integral gain: A per rad of '
         'accumulated speed error. Default: the PI zero a quarter of the crossover below it, '
         'ki = kp wc / 4 = 0.0794 (phase margin atan(4) - wc tau = 57 deg at 40 rad/s, more '
         'at higher speed)', default=0.0794, low=0.0, high=1e6),
    Spec('speed_rate_limit_current', 'rad/s^2', 'cascade speed loop: fastest change of the '
         'speed set-point it follows (replaces setpoint_rate_limit in control_mode current). '
         'Default: a ramp the soft loop tracks, 400 rad/s^2 = 27 rad/s of tracking lag at '
         'wc and 0.6 A of acceleration current J a / (2 ke) on the default motor',
         default=400.0, low=1e-3, high=1e7),
    Spec('ke', 'V*s/rad', 'the controller\'s back-EMF constant (torque estimate and torque '
         'command: T = 2 ke I in two-phase conduction)', default=0.1, low=0.0, low_open=True,
         high=100.0),
    Spec('emf_shape', '-', 'the controller\'s back-EMF shape f for the torque estimate',
         kind=str, default='trapezoidal', choices=EMF_SHAPES),
    Spec('flat_top_deg', 'deg (el.)', 'flat top of the trapezoidal back-EMF the torque '
         'estimate assumes', default=120.0, low=0.0, high=180.0, low_open=True,
         high_open=True),
))

__all__ = ['CONTROL_MODES', 'CURRENT_FEEDBACKS', 'CURRENT_LOOP_SPECS', 'SPECS',
           'CommutatorParams', 'CurrentLoopParams', 'ParameterError', 'SpeedLoopParams',
           'parameter_table_markdown']


# One typed field per spec, its default the spec's (the fields look alike by design: mypy and
# the readers see the types, the specs hold the rest).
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
    gain_schedule_speed: float = default_field(SPECS['gain_schedule_speed'])

    def __post_init__(self) -> None:
        validate_dataclass(self, SPECS)


@dataclass(frozen=True)
class CurrentLoopParams:
    """The current-regulated drive; the default (control_mode 'voltage') leaves the
    commutator exactly as it is without these parameters."""

    control_mode: str = default_field(CURRENT_LOOP_SPECS['control_mode'])
    current_feedback: str = default_field(CURRENT_LOOP_SPECS['current_feedback'])
    current_kp: float = default_field(CURRENT_LOOP_SPECS['current_kp'])
    current_ki: float = default_field(CURRENT_LOOP_SPECS['current_ki'])
    current_rate_hz: float = default_field(CURRENT_LOOP_SPECS['current_rate_hz'])
    current_limit: float = default_field(CURRENT_LOOP_SPECS['current_limit'])
    speed_kp_current: float = default_field(CURRENT_LOOP_SPECS['speed_kp_current'])
    speed_ki_current: float = default_field(CURRENT_LOOP_SPECS['speed_ki_current'])
    speed_rate_limit_current: float = default_field(
        CURRENT_LOOP_SPECS['speed_rate_limit_current'])
    ke: float = default_field(CURRENT_LOOP_SPECS['ke'])
    emf_shape: str = default_field(CURRENT_LOOP_SPECS['emf_shape'])
    flat_top_deg: float = default_field(CURRENT_LOOP_SPECS['flat_top_deg'])

    def __post_init__(self) -> None:
        validate_dataclass(self, CURRENT_LOOP_SPECS)

    @property
    def regulated(self) -> bool:
        """True in the current and torque modes (an inner current loop runs)."""
        return self.control_mode != 'voltage'


def parameter_table_markdown(cls: Any) -> str:
    """The docs table of a parameter dataclass's fields, from SPECS or
    CURRENT_LOOP_SPECS."""
    specs = {**SPECS, **CURRENT_LOOP_SPECS}
    return markdown_table(specs[field.name] for field in fields(cls))
