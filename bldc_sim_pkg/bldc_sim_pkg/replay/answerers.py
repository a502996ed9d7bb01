"""Who answers a recording's stops in a replay: the `Answerer` protocol and the commutator
node's own logic in this process (another, a running commutator_node over DDS, is
nodes/replay_node.py). No rclpy.

`InProcessCommutator` answers the stops with the code the commutator node runs
(control.drive.CommutatorDrive, which wraps the protocol's CommutatorSide), started at
power-on from the recorded description and any overrides (start.starting_values). Each stop
is handed over on its own, so the answer to a predicted stop is returned (the node runs the
same updates, the predicted ones first, when they come with the stop after them). The ticks a
plant ran on its shadow commutator are replayed by that same code and checked against what
the plant applied; the first tick that differs is found again from a snapshot of the
commutator taken before the stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from bldc_commutator_pkg.control.drive import CommutatorDrive
from bldc_commutator_pkg.interface.lockstep import NS_CLOCK, ProtocolError, timed_update
from bldc_commutator_pkg.interface.wire import StopMessage

from .answer import Answer, TickDifference, state_bytes
from .recording import RecordedStop


@dataclass(frozen=True)
class Outcome:
    """A commutator's answer to a stop."""

    answer: Answer | None
    refused: str = ''                    # why there is no answer
    sector: int | None = None
    ticks_differing: int = 0
    first_tick: TickDifference | None = None
    state: bytes | None = None           # the state sent for the plant's shadow, if any
                                         # (state_bytes)


class Answerer(Protocol):
    """Something that answers stops in order, as a commutator does."""

    def answer(self, recorded: RecordedStop) -> Outcome: ...


class InProcessCommutator:
    """The commutator node's own logic (CommutatorDrive) in this process, from `values`
    (every parameter, checked: starting_values)."""

    def __init__(self, values: dict[str, Any]) -> None:
        self.drive = CommutatorDrive(values)
        self.side = self.drive.side

    def answer(self, recorded: RecordedStop) -> Outcome:
        side, stop = self.side, recorded.stop
        commutator, snapshot, before = side.commutator, None, side.replay_mismatches
        if stop.ticks:
            snapshot = commutator.snapshot()
        try:
            reply = self.drive.on_stop(stop)
        except ProtocolError as exc:
            return Outcome(None, refused=str(exc), sector=self._sector())
        assert reply is not None                  # a stop on its own is answered
        differing = side.replay_mismatches - before
        first = None
        if differing and snapshot is not None and side.commutator is commutator:
            first = self._first_tick(commutator, snapshot, stop)
        delegation = reply.delegation
        state = None
        if delegation is not None and delegation.state is not None:
            state = state_bytes(delegation.state)
        return Outcome(Answer(tuple(reply.duties), int(reply.wake)), sector=self._sector(),
                       ticks_differing=differing, first_tick=first, state=state)

    def _sector(self) -> int | None:
        tracker = self.side.commutator.tracker
        return tracker.sector if tracker.fault is None else None

    @staticmethod
    def _first_tick(commutator: Any, snapshot: object, stop: StopMessage
                    ) -> TickDifference | None:
        """The first of the stop's ticks whose answer differs, run again from the state
        before the stop (the state after it is put back)."""
        after = commutator.snapshot()
        commutator.restore(snapshot)
        try:
            for row in stop.ticks:
                duties, wake = timed_update(commutator, int(row[0]), int(row[1]),
                                            (row[2], row[3], row[4]), NS_CLOCK)
                got = Answer(tuple(duties), int(wake))
                applied = Answer(tuple(row[5:11]), int(row[11]))
                if got != applied:
                    return TickDifference(int(row[0]), int(row[1]), applied, got)
            return None
        finally:
            commutator.restore(after)
