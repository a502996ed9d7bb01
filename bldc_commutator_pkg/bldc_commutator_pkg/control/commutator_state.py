"""A Commutator's whole state as plain values: what a copy needs to answer every later update
as the original would, bit for bit (the plant's shadow of a delegated current loop, which
receives it as a bldc_interfaces/CommutatorState message whose fields these are).

Commutator.state() takes it, Commutator.from_state() builds the copy. Each part has its own
state (HallTrackerState, SpeedEstimatorState, SpeedLoopState, InterlockState); the current
loop's, and the bookkeeping of the current-regulated modes, are CurrentRegulationState's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .hall_tracker import HallTrackerState
from .interlock import InterlockState
from .speed_estimator import SpeedEstimatorState
from .speed_loop import SpeedLoopState

__all__ = ['NO_LEGS', 'CommutatorState', 'CurrentRegulationState', 'legs_bits', 'legs_of']

NO_LEGS = 255                      # legs_before: none yet


def legs_bits(legs: frozenset[int] | set[int] | None) -> int:
    """Legs (0 A, 1 B, 2 C) as bits; None as NO_LEGS."""
    return NO_LEGS if legs is None else sum(1 << k for k in legs)


def legs_of(bits: int) -> frozenset[int] | None:
    return None if bits == NO_LEGS else frozenset(k for k in range(3) if bits >> k & 1)


@dataclass(frozen=True)
class CurrentRegulationState:
    """The current-regulated modes' state (zeros in voltage mode)."""

    torque_command: float = 0.0
    reference: float = 0.0
    feedback: float = 0.0
    applied: tuple[float, ...] = (0.0,) * 6
    tick_count: int = 0
    current_ticks: int = 0
    saturated_ticks: int = 0
    commutations: int = 0
    saturated_commutations: int = 0
    legs_before: int = NO_LEGS
    has_last_commutation: bool = False
    last_commutation_sector: int = 0
    last_commutation_direction: int = 0
    window_open: bool = False
    window_saturated: bool = False
    window_released: int = 0
    loop_integral: float = 0.0
    loop_duty: float = 0.0
    loop_saturated: bool = False
    loop_has_last_tick: bool = False
    loop_last_tick: float = 0.0


@dataclass(frozen=True)
class CommutatorState:
    """parameters: every commutator, speed-loop and current-loop parameter by name (None:
    an optional one not set); the times are the commutator's [s]."""

    parameters: dict[str, Any]
    hall_rising_deg: tuple[float, ...]
    last_update: float
    tick_origin: float
    tick_index: int
    next_tick: float
    tick_due: float
    has_last_edge: bool
    last_edge_time: float
    last_edge_boundary: float
    last_edge_speed: float
    hall_tracker: HallTrackerState
    speed_estimator: SpeedEstimatorState
    speed_loop: SpeedLoopState
    interlock: InterlockState
    current_regulation: CurrentRegulationState

