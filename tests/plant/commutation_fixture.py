"""Explicit test fixture: gates from the TRUE rotor angle with the paper's two tables.

The physics tests use it so that they test the plant alone; the Hall-driven commutator lives in
bldc_commutator_pkg. Switches are named as in the paper (Q1 A+, Q4 A-, Q3 B+, Q6 B-, Q5 C+, Q2 C-).
"""

from __future__ import annotations

import math

SIX_STATE = ('Q1Q6', 'Q1Q2', 'Q3Q2', 'Q3Q4', 'Q5Q4', 'Q5Q6')               # 60 deg from 30 deg
TWELVE_STATE = ('Q5Q6Q1', 'Q1Q6', 'Q1Q6Q2', 'Q1Q2', 'Q1Q2Q3', 'Q2Q3',      # 30 deg from 30 deg
                'Q2Q3Q4', 'Q3Q4', 'Q3Q4Q5', 'Q4Q5', 'Q4Q5Q6', 'Q5Q6')
HIGH_SWITCHES = {1, 3, 5}
FIRST_STATE_DEG = 30.0


def state_at(theta_e: float, table) -> str:
    width = 360.0 / len(table)
    sector = math.floor(((math.degrees(theta_e) - FIRST_STATE_DEG) % 360.0) / width)
    return table[sector % len(table)]


def duties_for(state: str, high_duty: float = 1.0) -> list[float]:
    """H-PWM-L-ON: the high switches chop at high_duty, the low switches are on."""
    duties = [0.0] * 6
    for number in (int(c) for c in state[1::2]):
        duties[number - 1] = high_duty if number in HIGH_SWITCHES else 1.0
    return duties


def run_angle_driven(plant, t_end: float, table=SIX_STATE, high_duty: float = 1.0,
                     direction: int = 1, on_stop=None):
    """Commutate from the true angle at every Hall edge (which falls on a state boundary).

    direction -1 drives the mirrored sequence (each state shifted by 180 deg), for reverse
    rotation. on_stop(plant, measurement) may return new duties to override the table.
    """
    nudge = 1e-9 * direction
    shift = 0.0 if direction > 0 else math.pi
    m = plant.measurement()
    while True:
        duties = duties_for(state_at(m.theta_e + nudge + shift, table), high_duty)
        if on_stop is not None:
            duties = on_stop(plant, m) or duties
        plant.set_duties(duties)
        if plant.t >= t_end:
            return m
        m = plant.advance(t_end)
