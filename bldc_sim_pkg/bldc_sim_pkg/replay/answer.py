"""What a replay compares, stop by stop: the answer the plant applied and the replayed one,
a differing current-loop tick, the comparison of one stop and the counts of a whole replay.
No rclpy."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bldc_commutator_pkg.interface.wire import NO_WAKE, encode_state


@dataclass(frozen=True)
class Answer:
    """What the plant applies for a stop: the six duties Q1..Q6 and the wake time [ns]
    (NO_WAKE: none, ask again at the next Hall edge)."""

    duties: tuple[float, ...]
    wake_ns: int

    def duties_text(self, sep: str = ',') -> str:
        return sep.join(_number(d) for d in self.duties)

    def wake_text(self) -> str:
        return 'none' if self.wake_ns == NO_WAKE else f'{seconds_text(self.wake_ns)} s'

    def text(self) -> str:
        return f'Q1..Q6 {self.duties_text()} wake {self.wake_text()}'


def _number(value: float) -> str:
    """A duty as the shortest text that reads back as the same float ('0', '1', '0.862...')."""
    return '0' if value == 0.0 else '1' if value == 1.0 else repr(value)


def seconds_text(ns: int) -> str:
    """Integer ns as seconds with 9 decimals, exactly."""
    sign = '-' if ns < 0 else ''
    whole, frac = divmod(abs(ns), 1_000_000_000)
    return f'{sign}{whole}.{frac:09d}'


@dataclass(frozen=True)
class TickDifference:
    """A current-loop tick the plant ran on its shadow commutator (a row of a current_ticks
    message) whose replayed answer differs from the one the plant applied."""

    stamp_ns: int
    code: int
    recorded: Answer
    replayed: Answer


@dataclass(frozen=True)
class StopComparison:
    """One stop: what it was, the recorded answer and the replayed one (None: no answer;
    `refused` says why the replayed commutator gave none)."""

    seq: int
    stamp_ns: int
    code: int
    sector: int | None
    recorded: Answer | None
    replayed: Answer | None
    refused: str = ''
    ticks: int = 0                       # shadow ticks replayed before this stop
    ticks_differing: int = 0
    first_tick: TickDifference | None = None
    run: int = 0                         # 0, then 1, 2, ... after each plant restart

    @property
    def t(self) -> float:
        return self.stamp_ns / 1e9

    @property
    def equal(self) -> bool:
        return self.recorded == self.replayed and not self.ticks_differing


@dataclass
class Summary:
    """The counts of a replay (`add` each comparison)."""

    stops: int = 0
    differing: int = 0
    without_record: int = 0              # stops whose recorded answer is not in the bag
    ticks: int = 0
    ticks_differing: int = 0
    first: StopComparison | None = None  # the first stop that differs
    runs: int = 0
    seconds: float = 0.0                 # the time the replay took (the caller's clock)

    def add(self, c: StopComparison) -> None:
        self.stops += 1
        self.runs = max(self.runs, c.run + 1)
        self.ticks += c.ticks
        self.ticks_differing += c.ticks_differing
        if c.recorded is None and c.refused == '':
            self.without_record += 1
        if not c.equal:
            self.differing += 1
            if self.first is None:
                self.first = c

    @property
    def identical(self) -> bool:
        return self.stops > 0 and self.differing == 0

    @property
    def stops_per_s(self) -> float:
        return self.stops / self.seconds if self.seconds > 0 else math.inf


def state_bytes(state: Any) -> bytes:
    """A commutator state (Commutator.state(), or one decoded from a reply) as the bytes of
    its message, so two states compare as the wire would carry them."""
    return encode_state(state)
