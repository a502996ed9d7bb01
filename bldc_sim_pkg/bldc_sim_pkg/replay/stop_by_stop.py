"""A replay: each recorded stop answered again and compared with the recorded answer, in seq
order, and the commutator states recorded for the plant's shadow against the replayed ones.
No rclpy."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from ..bag.errors import BagError
from .answer import StopComparison, Summary, seconds_text
from .answerers import Answerer
from .recording import Recording


@dataclass
class StateCheck:
    """The commutator states recorded for the plant's shadow against the replayed ones."""

    compared: int = 0
    differing: list[int] = field(default_factory=list)     # seqs

    def add(self, seq: int, recorded: bytes, replayed: bytes | None) -> None:
        self.compared += 1
        if replayed != recorded:
            self.differing.append(seq)


def compare(recording: Recording, answerer: Answerer, summary: Summary,
            states: StateCheck | None = None) -> Iterator[StopComparison]:
    """Each stop of the recording answered by `answerer` and compared with the recorded
    answer, in seq order; `summary` counts them, `states` (if given) compares the commutator
    states recorded for the plant's shadow with the replayed ones. BagError if the recording
    does not start at stop 0 (a fresh commutator cannot take up a run in the middle)."""
    started = False
    for recorded in recording.stops():
        stop, seq = recorded.stop, recorded.seq
        if not started:
            if seq != 0 or stop.stamp != 0:
                raise BagError(f'{recording.source}: the recording starts at stop {seq} '
                               f'(t = {seconds_text(stop.stamp)} s), not at stop 0 (t = 0): a '
                               'fresh commutator replays a run from its start only (start the '
                               'recorder before the plant, with the plant\'s hall_readers '
                               'counting it)')
            started = True
        outcome = answerer.answer(recorded)
        if states is not None:
            state = recording.states.take(seq, recorded.published)
            if state is not None:
                states.add(seq, state, outcome.state)
        comparison = StopComparison(
            seq=seq, stamp_ns=stop.stamp, code=stop.code, sector=outcome.sector,
            recorded=recorded.recorded, replayed=outcome.answer, refused=outcome.refused,
            ticks=len(stop.ticks), ticks_differing=outcome.ticks_differing,
            first_tick=outcome.first_tick, run=recorded.run)
        summary.add(comparison)
        yield comparison
    if not started:
        raise BagError(f'{recording.source}: no stop on {recording.topics.hall} to replay')
