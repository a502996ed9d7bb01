"""The bridge as the commutator sees it: the paper's switch numbering, legs and duty-vector order.

A duty vector holds six floats in [0, 1] ordered Q1..Q6 (index 0 = Q1). The numbering is the
convention shared with the plant, read from conventions.py.
"""

from __future__ import annotations

from .conventions import PHASES, switch_label
from .conventions import SWITCHES as SWITCH_TABLE

# name -> (phase, side). Paper: Q1 A+, Q4 A-, Q3 B+, Q6 B-, Q5 C+, Q2 C-.
SWITCHES = {name: (leg, side) for name, leg, side in SWITCH_TABLE}
SWITCH_NAMES = tuple(SWITCHES)            # duty-vector order Q1..Q6
__all__ = ['PHASES', 'SWITCHES', 'SWITCH_NAMES']


def index(name: str) -> int:
    """Position of switch `name` ('Q1'..'Q6') in a duty vector."""
    try:
        return SWITCH_NAMES.index(name)
    except ValueError:
        raise ValueError(f'unknown switch {name!r}; expected one of {SWITCH_NAMES}') from None


def phase(name: str) -> str:
    return SWITCHES[name][0]


def is_high(name: str) -> bool:
    return SWITCHES[name][1] == 'high'


def partner(name: str) -> str:
    """The other switch of the same leg (the one that must never be on together with `name`)."""
    leg, side = SWITCHES[name]
    return next(n for n, (lg, sd) in SWITCHES.items() if lg == leg and sd != side)


def label(name: str) -> str:
    """'Q1 (A+)' style label for messages and docs."""
    return switch_label(index(name))


# Leg partners as duty-vector index pairs: (A+, A-), (B+, B-), (C+, C-).
LEGS = tuple((index(n), index(partner(n))) for n in SWITCH_NAMES if is_high(n))
