"""Checks of a state handed to a control part's restore(): it must be one this code could have
made (a state decoded from the network, say), or StateError names the field and its range."""

from __future__ import annotations

import math

__all__ = ['StateError', 'deadline', 'finite', 'require', 'time_or_never']


class StateError(ValueError):
    """A commutator state this code would not have made (names the field and its range)."""


def require(ok: bool, field: str, rule: str, value: object) -> None:
    """StateError naming `field` unless `ok`."""
    if not ok:
        raise StateError(f'{field} must be {rule}, got {value!r}')


def finite(value: float) -> bool:
    return value - value == 0.0


def time_or_never(value: float) -> bool:
    """A time, or -inf (never yet)."""
    return finite(value) or value == -math.inf


def deadline(value: float) -> bool:
    """A time, or inf (not scheduled)."""
    return finite(value) or value == math.inf
