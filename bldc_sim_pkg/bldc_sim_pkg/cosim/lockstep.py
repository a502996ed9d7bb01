"""Lock-step co-simulation, plant side: stop where the commutator acts, wait for its answer.

    ls = LockstepPlant(plant)
    stop = ls.first_stop()                       # t = 0
    while stop is not None:
        ... send stop (seq, stamp_ns, code), receive (duties, wake_ns) for that seq ...
        ls.answer(stop.seq, duties, wake)
        stop = ls.next_stop(t_end)               # None once t_end is reached

A stop is a Hall edge, the wake time of the last answer, or t_end. With the answer's
predictions (bldc_commutator_pkg.protocol), a stop at a predicted wake time with the same Hall
code is answered by the prediction at once: next_stop returns it with predicted=True and no
answer is awaited (the caller still sends it; its answer is only checked). Stop times travel
rounded to the nearest ns, wake times rounded up (bldc_commutator_pkg.protocol), and the plant
advances to exactly ns_to_s(wake_ns), so the result depends only on the numbers exchanged,
never on when they arrive.

Delegated current loop (`delegation=True`, the current and torque modes): an answer that
delegates comes with the commutator's state version and, when the plant does not hold that
version, the state itself. The plant keeps it as its shadow Commutator: at each later wake time
with the same Hall code it runs the shadow's update with the currents measured there, applies
its answer at once and keeps the row (next_stop returns such a tick with local=True: nothing
to send); the next Hall edge, t_end or the MAX_BATCHED_TICKS-th tick is a real stop, which
carries the rows (Stop.ticks) for the commutator to replay, and the version the shadow holds.
An answer without a state has the shadow run the stop itself, checked against the answer
(shadow_mismatches, 0 always); an answer that does not delegate drops the shadow.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bldc_commutator_pkg import Commutator
from bldc_commutator_pkg.protocol import (
    MAX_BATCHED_TICKS,
    NO_STATE,
    NO_WAKE,
    NOT_DELEGATING,
    Answerer,
    Delegation,
    Prediction,
    TickRow,
    answer,
    ns_to_s,
    stop_ns,
)
from bldc_commutator_pkg.state_transfer import load_state

from ..plant import Measurement, Plant

OFF = (0.0,) * 6


@dataclass(frozen=True)
class Stop:
    seq: int                 # 0, 1, 2, ... in the order of the stops
    stamp_ns: int            # stop time rounded to the nearest ns
    code: int                # Hall code at the stop
    measurement: Measurement
    predicted: bool = False  # answered by a prediction: no answer to wait for
    state_version: int = NOT_DELEGATING     # the shadow the plant holds (NO_STATE: none)
    ticks: tuple[TickRow, ...] = ()         # the ticks run on the shadow since the last stop
    local: bool = False      # a tick run on the shadow: nothing to send, nothing to wait for


class LockstepPlant:
    """The plant's half of the lock-step loop (transport-free)."""

    def __init__(self, plant: Plant, commutation_delay: float = 0.0, delegation: bool = False):
        if not (math.isfinite(commutation_delay) and commutation_delay >= 0.0):
            raise ValueError(f'commutation_delay must be >= 0 s, got {commutation_delay!r}')
        self.plant = plant
        self.delay = commutation_delay
        self.seq = -1
        self.awaiting: int | None = None      # seq of the stop whose answer is missing
        self.wake = math.inf                  # s, exactly ns_to_s(wake_ns) of the last answer
        self._pending: deque[tuple[float, Sequence[float]]] = deque()
        self.bridge_on = True
        self._code = -1                       # Hall code of the last stop
        # Predictions of the last awaited answer: (stamp_ns, code, duties, wake_ns) each.
        self._predicted: deque[tuple[int, int, tuple[float, ...], int]] = deque()
        self._applied: dict[int, tuple[tuple[float, ...], int]] = {}   # seq -> prediction
        self.predicted_stops = 0
        self.mispredictions = 0               # answers to predicted stops that differ (0)
        # The delegated current loop: accepted at all, the shadow and its version, the rows.
        self.delegation = delegation
        self.shadow: Commutator | None = None
        self.shadow_version = NO_STATE
        self._ticks: list[TickRow] = []
        self._awaited: tuple[int, int, tuple[float, float, float]] = (0, 0, (0.0, 0.0, 0.0))
        self.local_ticks = 0                  # ticks run on the shadow
        self.states_received = 0
        self.shadow_mismatches = 0            # shadow answers unlike the commutator's (0)

    def _stop(self, m: Measurement, t_end: float = math.inf) -> Stop:
        stamp, code = stop_ns(m.t), m.hall_code
        currents = (m.ia, m.ib, m.ic)
        shadow = self.shadow
        if (shadow is not None and code == self._code and m.reason != 'hall_edge'
                and self.plant.t >= self.wake and self.plant.t < t_end
                and len(self._ticks) < MAX_BATCHED_TICKS):
            duties, wake = answer(shadow, stamp, code, currents)
            self._ticks.append((float(stamp), float(code), *currents, *duties, float(wake)))
            self._apply(duties, wake)
            self.local_ticks += 1
            return Stop(-1, stamp, code, m, local=True)
        self.seq += 1
        self._code = code
        predicted = self._predicted
        if predicted and predicted[0][0] == stamp and predicted[0][1] == code:
            _, _, duties, wake = predicted.popleft()
            self._apply(duties, wake)
            self._applied[self.seq] = (duties, wake)
            if len(self._applied) > 4096:      # answers never checked (a lost message)
                self._applied.pop(next(iter(self._applied)))
            self.predicted_stops += 1
            return Stop(self.seq, stamp, code, m, True)
        predicted.clear()
        self.awaiting = self.seq
        ticks = tuple(self._ticks)
        self._ticks.clear()
        self._awaited = (stamp, code, currents)
        version = self.shadow_version if self.delegation else NOT_DELEGATING
        return Stop(self.seq, stamp, code, m, state_version=version, ticks=ticks)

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
                return self._stop(m, t_end)
        return None

    def answer(self, seq: int, duties: Sequence[float], wake: int,
               predictions: Sequence[Prediction] = (),
               delegation: Delegation | None = None) -> bool:
        """Apply the answer to stop `seq` (wake in ns, NO_WAKE for none) and keep its
        predictions or its delegation; False if not awaited (the answer to a predicted stop is
        only checked)."""
        if seq != self.awaiting:
            promised = self._applied.pop(seq, None)
            if promised is not None and promised != (tuple(duties), wake):
                self.mispredictions += 1
            return False
        self.awaiting = None
        self._predicted.clear()
        at = wake
        for d, w in predictions:
            if at == NO_WAKE:
                break
            self._predicted.append((at, self._code, tuple(d), w))
            at = w
        if self.delegation:
            self._take(delegation, duties, wake)
        self._apply(duties, wake)
        return True

    def _take(self, delegation: Delegation | None, duties: Sequence[float], wake: int) -> None:
        """The shadow after an answer: the state sent, or ours run on the stop and checked,
        or none (not delegated, or a version we do not hold)."""
        if delegation is not None and delegation.state is not None:
            self.shadow = load_state(delegation.state)
            self.shadow_version = delegation.version
            self.states_received += 1
            return
        shadow, held = self.shadow, self.shadow_version
        self.shadow, self.shadow_version = None, NO_STATE
        if delegation is None or shadow is None:
            return
        if delegation.version != held:
            self.shadow_mismatches += 1
            return
        stamp, code, currents = self._awaited
        got, got_wake = answer(shadow, stamp, code, currents)
        if got_wake != wake or tuple(got) != tuple(duties):
            self.shadow_mismatches += 1
            return
        self.shadow, self.shadow_version = shadow, delegation.version

    def _apply(self, duties: Sequence[float], wake: int) -> None:
        self.wake = math.inf if wake == NO_WAKE else ns_to_s(wake)
        if not self.bridge_on:
            return
        if self.delay > 0.0:
            self._pending.append((self.plant.t + self.delay, tuple(duties)))
        else:
            self.plant.set_duties(duties)

    def bridge_off(self) -> None:
        """All six switches off for good (watchdog, fault): pending answers are dropped."""
        self.bridge_on = False
        self._pending.clear()
        self._predicted.clear()
        self.shadow, self.shadow_version = None, NO_STATE
        self.plant.set_duties(OFF)


def run_in_process(lockstep: LockstepPlant, commutator, t_end: float,
                   on_stop: Callable[[Stop], None] | None = None,
                   prediction_depth: int = 0, delegate: bool = False) -> int:
    """The lock-step loop with the commutator called directly; returns the number of stops.
    prediction_depth > 0: the commutator sends predictions and the plant uses them, as over
    DDS; delegate: the commutator delegates its current loop to a plant that takes it
    (LockstepPlant(delegation=True)), as over DDS. The result is the same, number for number.
    The commutator gets the stop's currents if it has a current loop."""
    answerer = Answerer(commutator, prediction_depth, delegate=delegate)
    current_params = getattr(commutator, 'current_params', None)
    wants_currents = bool(getattr(current_params, 'regulated', False))
    stop: Stop | None = lockstep.first_stop()
    stops = 0
    while stop is not None:
        if stop.local:
            stop = lockstep.next_stop(t_end)
            continue
        if on_stop is not None:
            on_stop(stop)
        m = stop.measurement
        currents = (m.ia, m.ib, m.ic) if wants_currents else None
        got = answerer.answer_stop(stop.stamp_ns, stop.code, currents, stop.ticks,
                                   stop.state_version)
        lockstep.answer(stop.seq, got.duties, got.wake, got.predictions, got.delegation)
        stops += 1
        stop = lockstep.next_stop(t_end)
    return stops
