"""How the plant is simulated (PlantOptions; the physics is in PlantParams): one Spec per
option, and the docs' table of them."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from bldc_commutator_pkg.interface.specs import (
    Spec,
    by_name,
    default_field,
    markdown_table,
    validate_dataclass,
)

from .hall_sensors import HALL_COUNTS

PWM_MODES = ('averaged', 'switching')
# Above this the buffers of one RK4 step alone (200 us) would hold thousands of rows, and
# nothing downstream resolves more: 10 MHz samples a 20 kHz carrier 500 times per period.
MAX_SAMPLE_RATE_HZ = 10e6


# How the plant is simulated, one Spec per PlantOptions field (gate_table, a mapping, is
# checked by _gate_duties_by_code); the ROS plant node declares hall_count, pwm and
# sample_rate_hz from these. All are chosen when the plant is built (read-only).
OPTION_SPECS: tuple[Spec, ...] = tuple(dataclasses.replace(spec, read_only=True) for spec in (
    Spec('hall_count', '-', 'Hall sensors: 3, or 6 (a second set 30 deg el. later); 6, as the '
         "commutator's hall_count", kind=int, default=6, choices=HALL_COUNTS),
    Spec('pwm', '-', 'bridge model: averaged (duty-weighted leg voltages) or switching '
         '(a carrier)', kind=str, default='averaged', choices=PWM_MODES),
    Spec('carrier_hz', 'Hz', 'PWM carrier (switching mode)', default=20e3, low=0.0,
         low_open=True),
    Spec('sample_rate_hz', 'Hz', 'output sample rate', default=20e3, low=0.0, low_open=True,
         high=MAX_SAMPLE_RATE_HZ),
    Spec('control_rate_hz', 'Hz', 'advance() also returns at ticks of this rate; none: no ticks',
         default=None, low=0.0, low_open=True, optional=True),
    Spec('stop_at_hall_edges', '-', 'advance() returns at every Hall edge', kind=bool,
         default=True),
    Spec('max_step', 's', 'longest RK4 step; none: min(200 us, 0.08 L/R)', default=None,
         low=0.0, low_open=True, optional=True),
    Spec('event_tolerance', 's', 'event location accuracy', default=1e-12, low=0.0,
         low_open=True),
    Spec('max_speed', 'rad/s', 'over-speed limit on abs(omega_m) (OverspeedError; not checked in '
         'fixed_speed mode); none: 3 x the no-load speed Ud / (2 ke)', default=None, low=0.0,
         low_open=True, optional=True),
))
OPTION_SPECS_BY_NAME = by_name(OPTION_SPECS)


@dataclass(frozen=True)
class PlantOptions:
    """How the plant is simulated (the physics is in PlantParams); see OPTION_SPECS."""

    hall_count: int = default_field(OPTION_SPECS_BY_NAME['hall_count'])
    pwm: str = default_field(OPTION_SPECS_BY_NAME['pwm'])
    carrier_hz: float = default_field(OPTION_SPECS_BY_NAME['carrier_hz'])
    sample_rate_hz: float = default_field(OPTION_SPECS_BY_NAME['sample_rate_hz'])
    control_rate_hz: float | None = default_field(OPTION_SPECS_BY_NAME['control_rate_hz'])
    stop_at_hall_edges: bool = default_field(OPTION_SPECS_BY_NAME['stop_at_hall_edges'])
    max_step: float | None = default_field(OPTION_SPECS_BY_NAME['max_step'])
    event_tolerance: float = default_field(OPTION_SPECS_BY_NAME['event_tolerance'])
    # Hall code -> six duties (Q1..Q6), applied inside the engine at every Hall edge, as a
    # gate driver with a commutation table does; for batch runs without a controller in the loop.
    gate_table: Mapping[int, Sequence[float]] | None = None
    max_speed: float | None = default_field(OPTION_SPECS_BY_NAME['max_speed'])

    def __post_init__(self) -> None:
        validate_dataclass(self, {**OPTION_SPECS_BY_NAME, 'gate_table': _ANY}, 'PlantOptions')


GATE_TABLE_ROW = ('| `gate_table` | - | none | Hall code -> six duties | applied inside the '
                  'engine at every Hall edge (a gate driver with a commutation table): batch '
                  'runs without a controller in the loop |')


def option_table_markdown() -> str:
    """docs/plant-model.md's options table, from OPTION_SPECS (gate_table is not a Spec)."""
    return markdown_table(OPTION_SPECS) + '\n' + GATE_TABLE_ROW


class _AnySpec:
    """gate_table's stand-in: checked against the Hall codes when the plant is built."""

    def check(self, value: object, source: str = '') -> object:
        return value


_ANY: Any = _AnySpec()
