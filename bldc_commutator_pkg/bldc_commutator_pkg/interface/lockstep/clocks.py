"""How times cross between the two sides: as the wire's integer nanoseconds, unrounded (the
in-process closed loop), or quantised; and one timed commutator update on such a clock."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from ..wire import (
    NO_WAKE,
    ns_to_s,
    stop_ns,
    wake_ns,
)
from .protocol import Currents


class NanosecondClock:
    """Times as the wire carries them: stops rounded to the nearest ns, wakes rounded up."""

    never = NO_WAKE
    stamp = staticmethod(stop_ns)
    seconds = staticmethod(ns_to_s)
    wake = staticmethod(wake_ns)


class ExactClock:
    """Times unrounded (float seconds both ways): the in-process closed loop."""

    never = math.inf

    @staticmethod
    def stamp(t: float) -> float:
        return t

    @staticmethod
    def seconds(t: float) -> float:
        return t

    @staticmethod
    def wake(t: float) -> float:
        return t


class QuantisedClock(ExactClock):
    """Every time that crosses mapped by a monotone `quantise` (e.g. a coarser clock), stops
    and wakes alike; the driver steps on where a wake falls onto the present."""

    def __init__(self, quantise: Callable[[float], float]) -> None:
        self.quantise = quantise

    def stamp(self, t: float) -> float:        # type: ignore[override]
        return self.quantise(t)

    def wake(self, t: float) -> float:         # type: ignore[override]
        return self.quantise(t) if math.isfinite(t) else t


class Clock(Protocol):
    """How times cross between the two sides."""

    never: Any                                 # the wake time that means none

    def stamp(self, t: float) -> Any: ...      # a stop time as it travels

    def seconds(self, stamp: Any) -> float: ...    # a travelled time as the plant runs to it

    def wake(self, t: float) -> Any: ...       # a wake time as it travels


NS_CLOCK = NanosecondClock()
EXACT_CLOCK = ExactClock()


def timed_update(commutator: Any, stamp: Any, code: int, currents: Currents | None = None,
                 clock: Clock = NS_CLOCK) -> tuple[Sequence[float], Any]:
    """The commutator's duties and wake time for a stop: the one place every run computes
    them, so every run sees the same floats. currents: the phase currents at the stop (None:
    not measured; the commutator then needs only update(t, code))."""
    if currents is None:
        out = commutator.update(clock.seconds(stamp), code)
    else:
        out = commutator.update(clock.seconds(stamp), code, currents)
    return out.duties, clock.wake(out.wake_time)
