"""Lock-step co-simulation, plant side: stop where the commutator acts, wait for its answer.

    ls = LockstepPlant(plant)
    stop = ls.first_stop()                       # t = 0
    while stop is not None:
        ... send stop (seq, stamp_ns, code), receive (duties, wake_ns) for that seq ...
        ls.answer(stop.seq, duties, wake)
        stop = ls.next_stop(t_end)               # None once t_end is reached

A stop is a Hall edge, the wake time of the last answer, or t_end. Stop times travel rounded
to the nearest ns, wake times rounded up (bldc_commutator_pkg.protocol), and the plant
advances to exactly ns_to_s(wake_ns), so the result depends only on the numbers exchanged,
never on when they arrive.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bldc_commutator_pkg.protocol import NO_WAKE, answer, ns_to_s, stop_ns

from ..plant import Measurement, Plant

OFF = (0.0,) * 6


@dataclass(frozen=True)
class Stop:
    seq: int                 # 0, 1, 2, ... in the order of the stops
    stamp_ns: int            # stop time rounded to the nearest ns
    code: int                # Hall code at the stop
    measurement: Measurement


class LockstepPlant:
    """The plant's half of the lock-step loop (transport-free)."""

    def __init__(self, plant: Plant, commutation_delay: float = 0.0):
        if not (math.isfinite(commutation_delay) and commutation_delay >= 0.0):
            raise ValueError(f'commutation_delay must be >= 0 s, got {commutation_delay!r}')
        self.plant = plant
        self.delay = commutation_delay
        self.seq = -1
        self.awaiting: int | None = None      # seq of the stop whose answer is missing
        self.wake = math.inf                  # s, exactly ns_to_s(wake_ns) of the last answer
        self._pending: deque[tuple[float, Sequence[float]]] = deque()
        self.bridge_on = True

    def _stop(self, m: Measurement) -> Stop:
        self.seq += 1
        self.awaiting = self.seq
        return Stop(self.seq, stop_ns(m.t), m.hall_code, m)

    def first_stop(self) -> Stop:
        """The stop at the present time (t = 0 for a fresh plant)."""
        return self._stop(self.plant.measurement())

    def next_stop(self, t_end: float = math.inf) -> Stop | None:
        """Advance to the next Hall edge, wake time or t_end; None if t_end is already reached.

        Pending delayed answers are applied on the way at their exact times.
        """
        if self.awaiting is not None:
            raise RuntimeError(f'stop {self.awaiting} has not been answered yet')
        plant = self.plant
        while plant.t < t_end:
            target = min(t_end, self.wake)
            if self._pending:
                target = min(target, self._pending[0][0])
            if not math.isfinite(target):
                raise ValueError('no wake time and no t_end: give a finite t_end')
            m = plant.advance(target)
            while self._pending and self._pending[0][0] <= plant.t:
                plant.set_duties(self._pending.popleft()[1])
            if m.reason == 'hall_edge' or plant.t >= self.wake or plant.t >= t_end:
                return self._stop(m)
        return None

    def answer(self, seq: int, duties: Sequence[float], wake: int) -> bool:
        """Apply the answer to stop `seq` (wake in ns, NO_WAKE for none); False if not awaited."""
        if seq != self.awaiting:
            return False
        self.awaiting = None
        self.wake = math.inf if wake == NO_WAKE else ns_to_s(wake)
        if not self.bridge_on:
            return True
        if self.delay > 0.0:
            self._pending.append((self.plant.t + self.delay, tuple(duties)))
        else:
            self.plant.set_duties(duties)
        return True

    def bridge_off(self) -> None:
        """All six switches off for good (watchdog, fault): pending answers are dropped."""
        self.bridge_on = False
        self._pending.clear()
        self.plant.set_duties(OFF)


def run_in_process(lockstep: LockstepPlant, commutator, t_end: float,
                   on_stop: Callable[[Stop], None] | None = None) -> int:
    """The lock-step loop with the commutator called directly; returns the number of stops."""
    stop: Stop | None = lockstep.first_stop()
    stops = 0
    while stop is not None:
        if on_stop is not None:
            on_stop(stop)
        duties, wake = answer(commutator, stop.stamp_ns, stop.code)
        lockstep.answer(stop.seq, duties, wake)
        stops += 1
        stop = lockstep.next_stop(t_end)
    return stops
