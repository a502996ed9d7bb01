"""The lock-step protocol's commutator side: replies (with predictions, or a delegation), the
outstanding predictions and their check, the predicted stops and the shadow's ticks run again,
repeated stops, commands held back while a prediction or a delegation is outstanding, and a
restart when sim time goes back."""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from ..wire import (
    MAX_PREDICTIONS,
    NOT_DELEGATING,
    Delegation,
    Prediction,
    Reply,
    StopMessage,
    TickRow,
)
from .clocks import NS_CLOCK, Clock, timed_update
from .protocol import MAX_STOP_GAP_S, OFF_DUTIES, Currents, ProtocolError

# Predictions are made up to this many sectors' time after the last Hall edge at most (the
# commutator's estimate of when the next one is due, with room for a rotor slowing down): the
# next edge is a stop no prediction covers, so predicting past it is work thrown away.
PREDICTION_HORIZON_SECTORS = 1.25


def predictions(commutator: Any, code: int, wake: Any, depth: int,
                clock: Clock = NS_CLOCK) -> list[Prediction]:
    """The replies at `wake`, then at each next wake, for `code` (no Hall edge): at most
    `depth`, none past `clock.never` and, after the first, none past the horizon; the
    commutator's state is left as it was. Empty where the commutator cannot predict (current
    and torque modes: their ticks need currents)."""
    if depth <= 0 or wake == clock.never or commutator.current_params.regulated:
        return []
    due = getattr(commutator, 'next_edge_due', None)
    horizon = math.inf if due is None else due(PREDICTION_HORIZON_SECTORS)
    found: list[Prediction] = []
    saved = commutator.snapshot()
    try:
        while len(found) < depth and wake != clock.never:
            if found and clock.seconds(wake) > horizon:
                break
            duties, wake = timed_update(commutator, wake, code, None, clock)
            found.append((tuple(duties), wake))
    finally:
        commutator.restore(saved)
    return found


class CommutatorSide:
    """Replies to stops (see the module docstring).

    commutator: a Commutator (the attribute may be replaced); depth: the most predictions per
    reply (0: one round trip per stop); delegate: in the current and torque modes, let a
    plant that offers it run the current loop between Hall edges (the reply then carries
    commutator.state() when the plant's shadow lacks it); power_on: makes a fresh commutator
    when sim time goes back (a restarted plant); shared: the plant is in this process and
    takes the replies directly, so its shadow is this commutator itself: no state copied, and
    the ticks it ran are not run again here (each tick computed once).
    """

    def __init__(self, commutator: Any, *, depth: int = 0, delegate: bool = False,
                 clock: Clock = NS_CLOCK, power_on: Callable[[], Any] | None = None,
                 shared: bool = False) -> None:
        if not (isinstance(depth, int) and 0 <= depth <= MAX_PREDICTIONS):
            raise ValueError(f'prediction depth must be a whole number in [0, '
                             f'{MAX_PREDICTIONS}], got {depth!r}')
        self.shared = shared
        self.commutator = commutator
        self.depth = depth
        self.delegate = delegate
        self.clock = clock
        self.power_on = power_on
        self.gates_on = True               # False: every reply all off (the enable service)
        # (stamp, code, duties, wake) of each prediction the plant may apply, in order.
        self.outstanding: deque[tuple[Any, int, tuple[float, ...], Any]] = deque()
        self.deferred: list[Callable[[], None]] = []
        # The state version changes whenever something other than update() may have changed
        # the commutator (a command, a restart, a replay that disagreed).
        self.version = 0
        self.delegated = False             # the plant may be running ticks on our state
        self.last_seq: int | None = None
        self.last_stamp: Any = -1
        self.last_reply: Reply | None = None
        self.updates = 0                   # stops updated on (repeats not counted)
        self.repeats = 0                   # stops asked again: the same reply sent again
        self.refused = 0                   # stops refused (no currents where needed)
        self.restarts = 0                  # new runs (a plant restarted: seq 0 at t = 0)
        self.stale = 0                     # stops refused: before the last one
        self.future = 0                    # stops refused: past the last one by MAX_STOP_GAP_S
        self.missed = 0                    # stops that never came (a gap in seq)
        self.recovered = 0                 # of those, predicted ones run here all the same
        self.covered = 0                   # stops the plant answered from a prediction
        self.mispredicted = 0              # of them, where update() disagreed (a bug: 0)
        self.replayed = 0                  # ticks the plant ran, replayed here
        self.replay_mismatches = 0         # of them, replies unlike the plant's (a bug: 0)
        self.states_sent = 0
        self.update_s = 0.0                # wall seconds in on_stop
        self.last_stop_at: float | None = None     # time.monotonic() of the last stop

    @property
    def needs_currents(self) -> bool:
        """The commutator runs a current loop (read once per commutator: a hot path)."""
        if self._needs_currents_of is not self.commutator:
            params = getattr(self.commutator, 'current_params', None)
            self._needs_currents = bool(getattr(params, 'regulated', False))
            self._needs_currents_of = self.commutator
        return self._needs_currents

    _needs_currents_of: Any = None
    _needs_currents = False

    def covers(self, stamp: Any, code: int) -> bool:
        """Whether the next outstanding prediction is the reply to this stop."""
        pending = self.outstanding
        return bool(pending) and pending[0][0] == stamp and pending[0][1] == code

    def on_stop(self, stop: StopMessage) -> Reply | None:
        """The reply to a stop, after the stops the plant answered from predictions since
        the last one (stop.predicted: each updated here and checked). A stop asked again (the
        seq of the last one) gets the same reply again; seq 0 at t = 0 is a new run (a
        restarted plant): the commutator starts again from power-on, the commands in force
        kept. ProtocolError for a stop that cannot be answered: before the last one,
        implausibly far after it, or without the currents a current loop needs."""
        if stop.seq is not None and stop.seq == self.last_seq and self.last_reply is not None:
            self.repeats += 1
            return self.last_reply
        if stop.currents is None and self.needs_currents:
            self.refused += 1
            raise ProtocolError(f'control_mode {self.commutator.current_params.control_mode!r}'
                                ' needs the phase currents (entries ia, ib, ic)')
        first = stop.predicted[0] if stop.predicted else None
        first_seq = first[0] if first is not None else stop.seq
        first_stamp = first[1] if first is not None else stop.stamp
        new_run = (first_seq == 0 and self.clock.seconds(first_stamp) == 0.0
                   and bool(self.updates))
        if self.updates and not new_run:
            self._check_time(first_seq, first_stamp)
        if stop.predicted or stop.ticks:
            self._check_batch(stop, new_run)
        t0 = time.perf_counter()
        self.last_stop_at = time.monotonic()
        if new_run:
            self.restart()
        for seq, stamp, code, currents in stop.predicted:
            self._gap(seq, stamp)
            self._update(stamp, code, currents)
            self.last_seq, self.last_stamp = seq, stamp
            self.updates += 1
        self._gap(stop.seq, stop.stamp)
        reply = self.reply(stop.stamp, stop.code, stop.currents, stop.ticks,
                           stop.state_version)
        self.update_s += time.perf_counter() - t0
        self.last_seq, self.last_stamp = stop.seq, stop.stamp
        self.updates += 1
        self.last_reply = reply
        return reply

    def _gap(self, seq: int | None, stamp: Any) -> None:
        if seq is not None and self.last_seq is not None and seq > self.last_seq + 1:
            self._catch_up(seq - self.last_seq - 1, stamp)

    def _catch_up(self, lost: int, before: Any) -> None:
        """Stops that never came (a gap in seq: a recording that lost some, replayed) before
        a stop at `before`. A stop the plant answered with a prediction is known here exactly,
        its time and code being the prediction's: its update runs now, as it would have. What
        no prediction covers is counted as missed."""
        while lost and self.outstanding and self.outstanding[0][0] <= before:
            stamp, code, _, _ = self.outstanding[0]
            self._update(stamp, code, None)
            self.recovered += 1
            lost -= 1
        self.missed += lost

    def _check_batch(self, stop: StopMessage, new_run: bool) -> None:
        """The predicted stops and the shadow's ticks lie between the last stop and this
        one, in order (ticks strictly after the stop before them; predicted stops, like any
        stops, at or after)."""
        seconds = self.clock.seconds(stop.stamp)
        at = self.clock.seconds(self.last_stamp) if self.updates and not new_run else -math.inf
        seq = self.last_seq if self.updates and not new_run else None
        for p in stop.predicted:
            when = self.clock.seconds(p[1])
            if not at <= when <= seconds or (seq is not None and p[0] <= seq) \
                    or (stop.seq is not None and p[0] >= stop.seq):
                self.stale += 1
                raise ProtocolError(f'stop {stop.seq}: predicted stop {p[0]} at t = '
                                    f'{when:.9f} s is not in order between the one before it '
                                    f'({at:.9f} s) and the stop ({seconds:.9f} s)')
            at, seq = when, p[0]
        for row in stop.ticks:
            tick = self.clock.seconds(row[0])
            if not at < tick <= seconds:
                self.stale += 1
                raise ProtocolError(f'stop {stop.seq}: a tick at t = {tick:.9f} s is not '
                                    f'after the one before it ({at:.9f} s) and at most the '
                                    f'stop\'s ({seconds:.9f} s)')
            at = tick

    def _check_time(self, seq: int | None, stamp: Any) -> None:
        seconds, last = self.clock.seconds(stamp), self.clock.seconds(self.last_stamp)
        if seconds < last:
            self.stale += 1
            raise ProtocolError(f'stop {seq} at t = {seconds:.9f} s is before the last one '
                                f'({last:.9f} s): stale (a restarted plant begins at seq 0, '
                                't = 0)')
        if seconds > last + MAX_STOP_GAP_S:
            self.future += 1
            raise ProtocolError(f'stop {seq} at t = {seconds:.9f} s is {seconds - last:.3g} '
                                f's after the last one: no plant leaves its commutator that '
                                f'long (at most {MAX_STOP_GAP_S:g} s)')

    def reply(self, stamp: Any, code: int, currents: Currents | None = None,
              ticks: Sequence[TickRow] = (), plant_version: int = NOT_DELEGATING) -> Reply:
        """The reply to a stop: the ticks the plant ran since the last reply replayed first
        (each checked against what the plant applied), then held commands run, then the
        update; delegated again where allowed, with the state attached if the plant's shadow
        (plant_version) is not this one."""
        if ticks:
            if self.shared:                   # run on this commutator already, by the plant
                self.replayed += len(ticks)
            else:
                self.replay(ticks)
        self.delegated = False
        reply = self._update(stamp, code, currents)
        if not (self.delegate and plant_version != NOT_DELEGATING and self.gates_on
                and self.needs_currents and not self.outstanding):
            return reply
        self.delegated = True
        state = None
        if plant_version != self.version:
            state = self.commutator if self.shared else self.commutator.state()
            self.states_sent += 1
        return Reply(reply.duties, reply.wake, (), Delegation(self.version, state, self.shared))

    def _update(self, stamp: Any, code: int, currents: Currents | None) -> Reply:
        pending = self.outstanding
        clock = self.clock
        if self.covers(stamp, code):
            _, _, promised, promised_wake = pending.popleft()
            got, got_wake = timed_update(self.commutator, stamp, code, currents, clock)
            self.covered += 1
            if got_wake != promised_wake or (tuple(got) != promised and self.gates_on):
                self.mispredicted += 1
            if not pending:
                self.run_deferred()
            return Reply(promised, promised_wake)
        pending.clear()
        self.delegated = False
        self.run_deferred()
        duties, wake = timed_update(self.commutator, stamp, code, currents, clock)
        found = predictions(self.commutator, code, wake, self.depth, clock)
        if not self.gates_on:
            duties = OFF_DUTIES
            found = [(OFF_DUTIES, w) for _, w in found]
        at = wake
        for d, w in found:
            pending.append((at, code, d, w))
            at = w
        return Reply(duties, wake, found)

    def replay(self, ticks: Sequence[TickRow]) -> int:
        """Run the updates the plant ran on its shadow, from their rows; the number whose
        reply differs from what the plant applied (each a bug, counted; the state then goes
        to the plant again)."""
        bad = 0
        for row in ticks:
            duties, wake = timed_update(self.commutator, int(row[0]), int(row[1]),
                                        (row[2], row[3], row[4]), self.clock)
            if wake != int(row[11]) or tuple(duties) != tuple(row[5:11]):
                bad += 1
        self.replayed += len(ticks)
        if bad:
            self.replay_mismatches += bad
            self.version += 1
        return bad

    def defer(self, action: Callable[[], None]) -> bool:
        """Run `action` (a change of the commutator's commands or state) now if no prediction
        or delegation is outstanding, else at the next stop not covered; True if it ran
        now."""
        if self.outstanding or self.delegated:
            self.deferred.append(action)
            return False
        action()
        self.version += 1
        return True

    def run_deferred(self) -> None:
        actions, self.deferred = self.deferred, []
        for action in actions:
            action()
        if actions:
            self.version += 1

    def restart(self) -> None:
        """A fresh commutator (the plant restarted): predictions and delegation dropped, held
        commands run on the new one."""
        if self.power_on is not None:
            self.commutator = self.power_on()
        self.restarts += 1
        self.outstanding.clear()
        self.delegated = False
        self.last_reply = None
        self.version += 1
        self.run_deferred()
