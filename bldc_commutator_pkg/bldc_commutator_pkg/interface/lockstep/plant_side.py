"""The lock-step protocol's plant side: numbering the stops, the awaited reply, the predictions
of the last reply and the stops they answered (sent with the next awaited stop), the shadow
commutator of the delegated current loop and its ticks, and re-sends."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from ..wire import (
    MAX_BATCHED_TICKS,
    MAX_PREDICTED_STOPS,
    NO_STATE,
    NOT_DELEGATING,
    GatesMessage,
    PredictedRow,
    Reply,
    StopMessage,
    TickRow,
)
from .clocks import NS_CLOCK, Clock, timed_update
from .protocol import Currents, ProtocolError


class PlantStop(NamedTuple):
    """What the plant does at one of its stops (`PlantSide.stop`)."""

    seq: int                 # 0, 1, 2, ... in the order of the stops; -1: a local tick
    stamp: Any               # the stop time as the clock carries it
    code: int
    currents: Currents
    predicted: bool = False  # answered by a prediction: sent with the next awaited stop
    local: bool = False      # a tick run on the shadow: sent with the next awaited stop
    state_version: int = NOT_DELEGATING     # the shadow the plant holds (NO_STATE: none)
    ticks: tuple[TickRow, ...] = ()         # the ticks run on the shadow since the last stop
    apply: tuple[Sequence[float], Any] | None = None    # (duties, wake) to apply now
    predicted_stops: tuple[PredictedRow, ...] = ()      # answered by predictions before it

    @property
    def awaited(self) -> bool:
        """A stop to send and to wait for the reply of."""
        return not (self.predicted or self.local)

    def message(self) -> StopMessage:
        """The stop as the commutator receives it."""
        return StopMessage(self.stamp, self.code, self.seq, self.currents, self.state_version,
                           self.predicted_stops, self.ticks)


class PlantSide:
    """The plant's half of the protocol (see the module docstring).

    delegation: offer to run the commutator's current loop (the commutator decides);
    load_state: a delegated reply's state -> shadow commutator (Commutator.from_state).
    """

    def __init__(self, *, delegation: bool = True,
                 load_state: Callable[[Any], Any] | None = None,
                 clock: Clock = NS_CLOCK) -> None:
        self.clock = clock
        self.seq = -1
        self.awaiting: int | None = None      # seq of the stop whose reply is missing
        self.wake: Any = clock.never          # the last reply's wake time
        self.code = -1                        # Hall code of the last stop sent
        self._predicted: deque[tuple[Any, int, tuple[float, ...], Any]] = deque()
        self._answered: list[PredictedRow] = []   # stops answered by predictions, to send
        self.predicted_stops = 0
        self.delegation = delegation and load_state is not None
        self.load_state = load_state
        self.shadow: Any = None
        self.shadow_version = NO_STATE
        self._ticks: list[TickRow] = []
        self._awaited: tuple[Any, int, Currents] = (0, 0, (0.0, 0.0, 0.0))
        self.local_ticks = 0                  # ticks run on the shadow
        self.states_received = 0
        self.shadow_mismatches = 0            # shadow replies unlike the commutator's (0)
        self.sent_at = 0.0                    # wall time the awaited stop was last sent
        self.resends = 0
        self._resends_of_stop = 0

    def stop(self, stamp: Any, code: int, currents: Currents, *, hall_edge: bool,
             at_wake: bool, at_end: bool) -> PlantStop:
        """The plant stopped: a tick for the shadow (local), a stop a prediction answers, or
        a stop whose reply is awaited (a Hall edge, predictions used up, and the end of the
        run, so that the stops predictions answered before it reach the commutator)."""
        shadow = self.shadow
        if (shadow is not None and code == self.code and not hall_edge and at_wake
                and not at_end and len(self._ticks) < MAX_BATCHED_TICKS):
            try:
                duties, wake = timed_update(shadow, stamp, code, currents, self.clock)
            except ValueError:        # a shadow that cannot go on: ask the commutator instead
                self.shadow, self.shadow_version = None, NO_STATE
                self.shadow_mismatches += 1
            else:
                self._ticks.append((float(stamp), float(code), *currents, *duties,
                                    float(wake)))
                self.wake = wake
                self.local_ticks += 1
                return PlantStop(-1, stamp, code, currents, local=True, apply=(duties, wake))
        self.seq += 1
        self.code = code
        predicted = self._predicted
        if (predicted and predicted[0][0] == stamp and predicted[0][1] == code
                and not at_end and len(self._answered) < MAX_PREDICTED_STOPS):
            _, _, duties, wake = predicted.popleft()
            self._answered.append((self.seq, stamp, code, currents))
            self.predicted_stops += 1
            self.wake = wake
            return PlantStop(self.seq, stamp, code, currents, predicted=True,
                             apply=(duties, wake))
        predicted.clear()
        self.awaiting = self.seq
        self._resends_of_stop = 0
        ticks = tuple(self._ticks)
        self._ticks.clear()
        answered = tuple(self._answered)
        self._answered.clear()
        self._awaited = (stamp, code, currents)
        version = self.shadow_version if self.delegation else NOT_DELEGATING
        return PlantStop(self.seq, stamp, code, currents, state_version=version, ticks=ticks,
                         predicted_stops=answered)

    def take_reply(self, seq: int | None, reply: Reply) -> tuple[Sequence[float], Any] | None:
        """The (duties, wake) to apply for the reply to stop `seq`, whose predictions or
        delegation are kept; None if it is not the awaited reply (a repeat)."""
        if seq is None or seq != self.awaiting:
            return None
        self.awaiting = None
        self._predicted.clear()
        at = reply.wake
        for d, w in reply.predictions:
            if at == self.clock.never:
                break
            self._predicted.append((at, self.code, tuple(d), w))
            at = w
        if self.delegation:
            self._take_shadow(reply)
        self.wake = reply.wake
        return reply.duties, reply.wake

    def _take_shadow(self, reply: Reply) -> None:
        """The shadow after a reply: the state sent, or ours run on the stop and checked, or
        none (not delegated, or a version we do not hold)."""
        delegation = reply.delegation
        if delegation is not None and delegation.state is not None:
            if delegation.shared:
                self.shadow = delegation.state
            else:
                assert self.load_state is not None
                try:
                    self.shadow = self.load_state(delegation.state)
                except (ValueError, LookupError, TypeError, OverflowError) as exc:
                    # A state this code cannot build (not one it made): no shadow.
                    self.shadow, self.shadow_version = None, NO_STATE
                    raise ProtocolError(f'commutator state refused: {exc}') from None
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
        if delegation.shared:                 # the commutator itself: it ran the stop
            self.shadow, self.shadow_version = shadow, delegation.version
            return
        stamp, code, currents = self._awaited
        got, got_wake = timed_update(shadow, stamp, code, currents, self.clock)
        if got_wake != reply.wake or tuple(got) != tuple(reply.duties):
            self.shadow_mismatches += 1
            return
        self.shadow, self.shadow_version = shadow, delegation.version

    def receive_gates(self, msg: GatesMessage) -> tuple[Sequence[float], Any] | None:
        """A decoded gates message: the (duties, wake) to apply, or None (a reply not
        awaited). A state it carries that the plant cannot build a shadow from raises (the
        caller's fault: the bridge off)."""
        return self.take_reply(msg.seq, Reply(msg.duties, msg.wake, msg.predictions,
                                              msg.delegation))

    def resend_due(self, now: float, period: float) -> bool:
        """Whether the awaited stop should be sent again (a reply lost before the two sides
        matched): after `period`, then 2 `period`, ... of wall time since it was sent."""
        if self.awaiting is None or now - self.sent_at <= period * (1 + self._resends_of_stop):
            return False
        self.resends += 1
        self._resends_of_stop += 1
        return True

    def drop(self) -> None:
        """Forget predictions and the shadow (the bridge went off for good)."""
        self._predicted.clear()
        self.shadow, self.shadow_version = None, NO_STATE
