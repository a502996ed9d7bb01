"""The one in-process driver: the plant advanced from stop to stop of the lock-step protocol.

    lockstep = LockstepPlant(plant)
    stop = lockstep.stop_now()                   # t = 0
    while stop is not None:
        ... send the stop, receive the reply for that seq ...
        lockstep.take_reply(stop.seq, reply)
        stop = lockstep.next_stop(t_end)         # None once t_end is reached

A stop is a Hall edge, the wake time of the last reply, or t_end; the protocol's plant side
(bldc_commutator_pkg.interface.lockstep.PlantSide) says which stops a prediction or the shadow
commutator answers at once. The plant advances to exactly the wake time the clock carries, so
the result depends only on the numbers exchanged, never on when they arrive.

`run_in_process` runs the loop with a commutator side in this process: the plant node over DDS
(the nodes move the same stops and replies as bytes), the composed process, the closed loop
of the analysis (ClosedLoop, unrounded times) and the tests all go through this class.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from bldc_commutator_pkg.control.commutator import Commutator
from bldc_commutator_pkg.interface.lockstep import (
    NS_CLOCK,
    Clock,
    CommutatorSide,
    ExactClock,
    PlantSide,
    PlantStop,
)
from bldc_commutator_pkg.interface.wire import GatesMessage, Reply

from ..plant import Measurement, Plant

OFF = (0.0,) * 6


class InputHarness(Protocol):
    """Wires between the plant's sensors and the commutator's inputs (faults injected)."""

    def apply(self, t: float, code: int) -> int: ...

    def next_event(self, t: float) -> float: ...


class LockstepPlant:
    """The plant's half of the lock-step loop over any transport.

    commutation_delay: sim time from a stop to applying its reply; delegation: offer to run
    the commutator's current loop on a shadow (the commutator decides); clock: how times
    cross (the wire's nanoseconds, or unrounded for the in-process closed loop).
    """

    def __init__(self, plant: Plant, commutation_delay: float = 0.0, *, delegation: bool = True,
                 clock: Clock = NS_CLOCK) -> None:
        if not (math.isfinite(commutation_delay) and commutation_delay >= 0.0):
            raise ValueError(f'commutation_delay must be >= 0 s, got {commutation_delay!r}')
        self.plant = plant
        self.delay = commutation_delay
        self.clock = clock
        self.side = PlantSide(delegation=delegation, load_state=Commutator.from_state,
                              clock=clock)
        self._pending: deque[tuple[float, Sequence[float]]] = deque()
        self.bridge_on = True
        self.measurement: Measurement = plant.measurement()
        self._wake_s = math.inf               # s: the side's wake time, as the plant runs to it

    @property
    def awaiting(self) -> int | None:
        return self.side.awaiting

    def _stop(self, m: Measurement, t_end: float) -> PlantStop:
        self.measurement = m
        t = m.t
        stop = self.side.stop(self.clock.stamp(t), m.hall_code, (m.ia, m.ib, m.ic),
                              hall_edge=m.reason == 'hall_edge', at_wake=t >= self._wake_s,
                              at_end=t >= t_end)
        if stop.apply is not None:
            self._apply(*stop.apply)
        return stop

    def stop_now(self) -> PlantStop:
        """A stop at the present time (t = 0 for a fresh plant)."""
        return self._stop(self.plant.measurement(), math.inf)

    def next_stop(self, t_end: float = math.inf) -> PlantStop | None:
        """Advance to the next Hall edge, wake time or t_end; None if t_end is already reached.

        Delayed replies are applied on the way at their exact times.
        """
        if self.side.awaiting is not None:
            raise RuntimeError(f'stop {self.side.awaiting} has not been answered yet')
        plant = self.plant
        pending = self._pending
        while plant.t < t_end:
            wake = self._wake_s
            target = min(t_end, wake)
            if pending:
                target = min(target, pending[0][0])
            if not math.isfinite(target):
                raise ValueError('no wake time and no t_end: give a finite t_end')
            if target <= plant.t:
                target = self._next_instant(plant.t)
            m = plant.advance(target)
            while pending and pending[0][0] <= plant.t:
                plant.set_duties(pending.popleft()[1])
            if m.reason == 'hall_edge' or plant.t >= wake or plant.t >= t_end:
                return self._stop(m, t_end)
        return None

    def _next_instant(self, now: float) -> float:
        """The first time after `now` the clock can carry (a wake rounded onto the present
        must not stall the loop)."""
        clock, step = self.clock, 1e-12
        while True:
            later = clock.seconds(clock.stamp(now + step))
            if later > now:
                return later
            step *= 2.0
            if step > 1.0:
                raise ValueError(f'the clock maps every time in [{now!r}, {now + 1.0!r}] s '
                                 'onto the present: the loop cannot advance')

    def take_reply(self, seq: int | None, reply: Reply) -> bool:
        """Apply the reply to stop `seq`; False if it was not awaited (a repeat)."""
        got = self.side.take_reply(seq, reply)
        if got is None:
            return False
        self._apply(*got)
        return True

    def receive_gates(self, msg: GatesMessage) -> bool:
        """A gates message from the wire; True if it was the awaited reply, now applied."""
        got = self.side.receive_gates(msg)
        if got is None:
            return False
        self._apply(*got)
        return True

    def _apply(self, duties: Sequence[float], wake: Any) -> None:
        clock = self.clock
        self._wake_s = math.inf if wake == clock.never else clock.seconds(wake)
        if not self.bridge_on:
            return
        if self.delay > 0.0:
            self._pending.append((self.plant.t + self.delay, tuple(duties)))
        else:
            self.plant.set_duties(duties)

    def bridge_off(self) -> None:
        """All six switches off for good (watchdog, fault): pending replies are dropped."""
        self.bridge_on = False
        self._pending.clear()
        self.side.drop()
        self.plant.set_duties(OFF)


def run_in_process(lockstep: LockstepPlant, side: CommutatorSide, t_end: float, *,
                   stop_here: bool = False, harness: InputHarness | None = None,
                   on_stop: Callable[[PlantStop], None] | None = None,
                   on_reply: Callable[[PlantStop, Reply], None] | None = None) -> int:
    """The lock-step loop with the commutator side called directly, up to t_end (on from
    where the last call ended; first a stop at the present if none was made yet, or if
    `stop_here`); the number of stops the commutator answered.

    harness: the wires from the plant's sensors to the commutator's inputs (the commutator
    sees harness.apply(t, code), and is woken at its events); on_stop / on_reply: called
    with each stop sent (one the plant waits for: the stops predictions answered travel in
    it) / with the stop and the reply applied."""
    clock = lockstep.clock
    started = lockstep.side.seq >= 0
    if (started and not stop_here and harness is None and on_stop is None and on_reply is None
            and type(clock) is ExactClock and lockstep.delay == 0.0 and side.depth == 0
            and not side.delegate and side.gates_on and not side.deferred):
        return _run_plain(lockstep, side, t_end)
    stop = lockstep.next_stop(t_end) if started and not stop_here else lockstep.stop_now()
    stops = 0
    while stop is not None:
        if not stop.awaited:
            stops += stop.predicted
            stop = lockstep.next_stop(t_end)
            continue
        if on_stop is not None:
            on_stop(stop)
        message = stop.message()
        if harness is not None:
            message = message._replace(code=harness.apply(lockstep.measurement.t, stop.code))
        if not side.needs_currents:
            message = message._replace(currents=None)
        reply = side.on_stop(message)
        if reply is not None and harness is not None:
            event = harness.next_event(lockstep.measurement.t)
            if math.isfinite(event):
                wake = clock.wake(event)
                if reply.wake == clock.never or wake < reply.wake:
                    reply = reply._replace(wake=wake)
        if reply is not None:
            lockstep.take_reply(stop.seq, reply)
            if on_reply is not None:
                on_reply(stop, reply)
        stops += 1
        stop = lockstep.next_stop(t_end)
    return stops


def _run_plain(lockstep: LockstepPlant, side: CommutatorSide, t_end: float) -> int:
    """run_in_process with unrounded times and nothing else to do: the protocol's work with
    the steps that then do nothing left out (the current loop stops the plant 20,000 times a
    simulated second). Leaves both sides as the general loop would."""
    plant = lockstep.plant
    advance, set_duties, update = plant.advance, plant.set_duties, side.commutator.update
    wants_currents = side.needs_currents
    wake = lockstep._wake_s
    updates = 0
    m = lockstep.measurement
    t = plant.t
    try:
        while t < t_end:
            target = wake if wake < t_end else t_end
            m = advance(target if target > t else lockstep._next_instant(t))
            t = m.t
            if wants_currents:
                out = update(t, m.hall_code, (m.ia, m.ib, m.ic))
            else:
                out = update(t, m.hall_code)
            set_duties(out.duties)
            wake = out.wake_time
            updates += 1
    finally:
        lockstep._wake_s = wake
        lockstep.measurement = m
        plant_side = lockstep.side
        plant_side.seq += updates
        plant_side.code = m.hall_code
        plant_side.wake = wake
        side.updates += updates
        side.last_stamp = t
    return updates
