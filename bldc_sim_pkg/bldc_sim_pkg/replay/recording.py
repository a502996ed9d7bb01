"""A bag's lock-step traffic of one drive, read back for a replay, no rclpy.

A lock-step recording holds every stop the plant waited for (`hall`: each with the stops
predictions answered before it and the current-loop ticks its shadow ran) and every reply
(`gates`), plus the commutator's description (its parameters and set-point). `Recording`
reads them back, recordings made before bldc_interfaces too (interface/legacy.py: a stop per
`hall` message, `current_ticks` for a stop that ends a delegated current loop):

- every stop one by one in the order of the sequence numbers (not of their arrival: a
  reorder buffer of REORDER_WINDOW stops), a stop sent twice (a re-send) once, a new run (seq
  0 at t = 0 published after later stops: a restarted plant) as the plant numbered it;
- the recorded answer of each stop: its reply's duties and wake time, or, for a stop the
  plant answered from a prediction (no reply sent), the prediction the plant applied, found
  as the plant finds it (PlantSide: the predictions of the last reply, in order, each for its
  wake time and the same Hall code).
"""

from __future__ import annotations

import bisect
import heapq
import json
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.cdr import CdrError, codec
from bldc_commutator_pkg.interface.legacy import STATE_TOPIC, TICKS_TOPIC
from bldc_commutator_pkg.interface.wire import (
    COMMUTATOR_DESCRIPTION,
    GATES_TOPIC,
    HALL_TOPIC,
    HALL_TYPE,
    NO_WAKE,
    GatesMessage,
    StopMessage,
    WireError,
)

from ..bag.drive_runs import GATES_TYPES, HALL_TYPES, DriveRun, drive_namespaces, drive_runs
from ..bag.errors import BagError
from ..bag.reader import Bag, open_bag
from .answer import Answer, state_bytes

K = TypeVar('K')
V = TypeVar('V')
REORDER_WINDOW = 4096        # stops held back to put them in seq order (they arrive nearly so)
STRING = codec('std_msgs/msg/String')
REGULATED_MODES = ('current', 'torque')


class ByPublishTime(Generic[K, V]):
    """Recorded answers (replies, commutator states) under their stop's key, matched to a
    stop by publish time: an answer is published after its stop. A bag of several runs holds
    one per run under each key, and a recorder that falls behind may store an answer before
    its stop, so arrival order cannot tell them apart."""

    def __init__(self) -> None:
        self._held: dict[K, list[tuple[int, V]]] = {}

    def add(self, key: K, published: int, value: V) -> None:
        self._held.setdefault(key, []).append((published, value))

    def take(self, key: K, published: int) -> V | None:
        """The first answer published at or after `published` (else the earliest: the
        clocks of two hosts may disagree), removed; None if there is none."""
        held = self._held.get(key)
        if not held:
            return None
        after = [k for k, (p, _) in enumerate(held) if p >= published]
        chosen = min(after or range(len(held)), key=lambda k: held[k][0])
        value = held.pop(chosen)[1]
        if not held:
            del self._held[key]
        return value


class Runs:
    """The runs in a recording (a plant restarted against the same commutator), told apart
    by publish time: a run's stops are published after its stop 0 (seq 0 at t = 0) and before
    the next run's. A stop 0 begins a new run when a later stop of the run it falls in was
    published before it; a stop 0 the recorder stored late, or a re-sent one, was published
    before every later stop of its run. A run is named by its stop 0's publish time (the
    first run: -1)."""

    FIRST = -1

    def __init__(self) -> None:
        self.starts: list[int] = []                 # the stop 0 publish times of runs 1, 2, ...
        self._earliest_later: dict[int, int] = {}   # run -> earliest publish of a later stop

    def of(self, published: int) -> int:
        """The run a stop published at `published` belongs to."""
        k = bisect.bisect_right(self.starts, published)
        return self.starts[k - 1] if k else self.FIRST

    def number(self, run: int) -> int:
        """0 for the first run, 1 for the next, ..."""
        return 0 if run == self.FIRST else bisect.bisect_left(self.starts, run) + 1

    def place(self, seq: int, stamp: int, published: int) -> tuple[int, bool]:
        """The run of a stop, and whether the stop begins it (a new run)."""
        run = self.of(published)
        if seq == 0 and stamp == 0:
            if self._earliest_later.get(run, published) < published:
                bisect.insort(self.starts, published)
                return published, True
        elif published < self._earliest_later.get(run, published + 1):
            self._earliest_later[run] = published
        return run, False


@dataclass(frozen=True)
class RecordedStop:
    """A stop as recorded: decoded (on its own: the stops predictions answered before it
    are stops of their own), the answer the plant applied, whether a prediction answered it
    (no reply was sent), and the Hall sensors the plant has (0: not said)."""

    seq: int
    stop: StopMessage
    recorded: Answer | None
    run: int = 0
    published: int = 0          # ns, the stop's publish time in the bag
    predicted: bool = False
    hall_count: int = 0


@dataclass
class DriveTopics:
    """The topics of the one drive a replay takes from a bag (absolute names)."""

    namespace: str                       # '' for the root
    hall: str
    gates: str
    ticks: str | None
    state: str | None
    description: str | None


def _relative(namespace: str, name: str) -> str:
    return f'{namespace}/{name}'


def drive_topics(topics: Mapping[str, Any], namespace: str | None, source: str) -> DriveTopics:
    """The drive's topics: under `namespace`, or of the one drive the bag holds."""
    if namespace is not None:
        ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    else:
        drives = drive_namespaces(topics)
        if len(drives) > 1:
            raise BagError(f'{source}: {len(drives)} drives ('
                           f'{", ".join(d or "/" for d in drives)}): say which with --namespace')
        ns = drives[0] if drives else ''
    hall, gates = _relative(ns, HALL_TOPIC), _relative(ns, GATES_TOPIC)
    missing = [name for name in (hall, gates) if name not in topics]
    if missing:
        has = ', '.join(sorted(topics)) or 'none'
        raise BagError(f'{source}: no {" or ".join(missing)} topic to replay (its topics: {has}); '
                       f'a replay needs the lock-step {HALL_TOPIC} and {GATES_TOPIC} traffic: '
                       'record them too (bldc_bag record -a, or --topics including them; the '
                       'reference bags in bags/ carry them)')
    for name, wanted in ((hall, HALL_TYPES), (gates, GATES_TYPES)):
        if topics[name].type not in wanted:
            raise BagError(f'{source}: topic {name} is a {topics[name].type}, not a '
                           f'{wanted[0]}')
    ticks, state = _relative(ns, TICKS_TOPIC), _relative(ns, STATE_TOPIC)
    description = _relative(ns, COMMUTATOR_DESCRIPTION)
    return DriveTopics(ns, hall, gates,
                       ticks if ticks in topics else None,
                       state if state in topics else None,
                       description if description in topics else None)


class Recording:
    """A bag's lock-step traffic of one drive (see the module docstring)."""

    def __init__(self, path: str | Path, namespace: str | None = None, *,
                 described: bool = True) -> None:
        """described: the commutator's description is needed (a replay in process starts
        its commutator from it); without it, a recording of a commutator that publishes none
        (one of the user's own) is read too, with the parameters' defaults."""
        self.path = Path(path)
        self.source = str(path)
        self.bag: Bag = open_bag(path)
        self.bag.require_complete()              # a damaged bag is refused, as everywhere
        self.topics = drive_topics(self.bag.topics, namespace, self.source)
        info = self.bag.info()
        self.run = self._run(info)
        if not info.counts.get(self.topics.gates):
            raise BagError(f'{self.source}: {self.topics.gates} holds no message: no recorded '
                           'answer to compare the replayed ones with (record the commutator\'s '
                           'replies too)')
        self.descriptions = self._descriptions()
        self.described = bool(self.descriptions)
        if not self.descriptions and not described:
            self.descriptions = [{'parameters': {}}]
        if not self.descriptions:
            name = _relative(self.topics.namespace, COMMUTATOR_DESCRIPTION)
            raise BagError(f'{self.source}: no {name} topic: the replay starts the '
                           'commutator from the parameters and set-point it describes; record '
                           'it too')
        self.description = self.descriptions[0]
        mode = self.description.get('control_mode', 'voltage')
        self.regulated = mode in REGULATED_MODES
        delegated = self.description.get('current_loop_in_plant', True)
        self.legacy = self.bag.topics[self.topics.hall].type != HALL_TYPE
        if self.regulated and delegated and self.legacy and self.topics.ticks is None:
            raise BagError(f'{self.source}: the run is in control_mode {mode} with the current '
                           f'loop run by the plant, but the bag has no '
                           f'{_relative(self.topics.namespace, TICKS_TOPIC)} topic (the stops '
                           'that end a delegation travel there): record it too')
        # What reading the stops found (after stops() has run).
        self.refused: list[str] = []             # recorded messages the decoders refused
        self.without_seq = 0                     # stops from a tool: no seq to order by
        self.duplicates = 0                      # stops recorded twice (re-sends)
        self.gaps = 0                            # stops missing between recorded ones
        self.late = 0                            # stops that came too late to be put in order
        # seq -> the commutator state a reply carried (today's recordings: the legacy ones'
        # pickles are not read), as bytes of the one codec.
        self.states: ByPublishTime[int, bytes] = ByPublishTime()

    def _run(self, info: Any) -> DriveRun:
        """The drive's run as the bag tells it; BagError if its lock-step topics had more
        than one publisher (two drives, or runs, mixed their stops and replies)."""
        runs = {run.namespace: run for run in drive_runs(self.bag, info.recorded, self.source,
                                                         stops=False)}
        run = runs.get(self.topics.namespace, DriveRun(self.topics.namespace))
        mixed = run.mixed()
        if mixed:
            raise BagError(f'{self.source}: {mixed[0]}; a replay needs one run of one drive '
                           '(record each drive on a domain of its own)')
        return run

    def _descriptions(self) -> list[dict[str, Any]]:
        topic = self.topics.description
        if topic is None:
            return []
        found = []
        for m in self.bag.messages(topics=[topic]):
            try:
                document = json.loads(STRING.decode(m.data, topic).data)
            except RecursionError:
                raise BagError(f'{self.source}: the {topic} message at log time {m.log_time} '
                               'is JSON nested too deeply to be a description') from None
            except (CdrError, ValueError) as exc:
                raise BagError(f'{self.source}: {topic} is not a JSON description ({exc})') \
                    from None
            if not isinstance(document, dict) or not isinstance(document.get('parameters'),
                                                                dict):
                raise BagError(f'{self.source}: {topic} holds no "parameters" mapping')
            found.append(document)
        return found

    def stops(self) -> Iterator[RecordedStop]:
        """Every stop in seq order, with the answer the plant applied (None: not in the bag)."""
        t = self.topics
        wanted = [name for name in (t.hall, t.ticks, t.gates) if name is not None]
        types = {name: self.bag.topics[name].type for name in wanted}
        replies: ByPublishTime[tuple[int, int], GatesMessage] = ByPublishTime()  # (seq, stamp)
        held: list[tuple[int, int, int, legacy.LegacyStop, int]] = []
        runs, order = Runs(), 0
        emitted: tuple[int, int] | None = None
        # The predictions of the last reply, as the plant keeps them: (at, code, answer).
        pending: deque[tuple[int, int, Answer]] = deque()

        def emit(entry: tuple[int, int, int, legacy.LegacyStop, int]) -> RecordedStop | None:
            nonlocal emitted
            run_of, seq, _, read, published = entry
            stop = read.stop
            key = (run_of, seq)
            if emitted is not None and key <= emitted:
                if key == emitted:
                    self.duplicates += 1
                else:
                    self.late += 1
                return None
            if emitted is not None and emitted[0] == run_of and seq > emitted[1] + 1:
                self.gaps += seq - emitted[1] - 1
            elif (emitted is None or emitted[0] != run_of) and seq != 0:
                self.gaps += seq
            if self.run.first_stop is None:
                self.run.first_stop = seq
            self.run.last_stop = seq                 # of the last run, at the end
            emitted = key
            reply = replies.take((seq, stop.stamp), published)
            recorded = None
            if read.predicted and pending and pending[0][0] == stop.stamp \
                    and pending[0][1] == stop.code:
                recorded = pending.popleft()[2]         # what the plant applied
            elif read.predicted and reply is not None:
                recorded = Answer(reply.duties, reply.wake)
            else:
                pending.clear()
                if reply is not None:
                    recorded = Answer(reply.duties, reply.wake)
                    at = reply.wake
                    for duties, wake in reply.predictions:
                        if at == NO_WAKE:
                            break
                        pending.append((at, stop.code, Answer(duties, wake)))
                        at = wake
            return RecordedStop(seq, stop, recorded, runs.number(run_of), published,
                                read.predicted, read.hall_count)

        for m in self.bag.messages(topics=wanted):
            published = m.publish_time or m.log_time      # 0: a writer that left it out
            try:
                if m.topic == t.gates:
                    got = legacy.read_gates(types[m.topic], m.data, m.topic)
                    if got.seq is not None and got.stamp_ns is not None:
                        replies.add((got.seq, got.stamp_ns), published, got)
                        state = got.delegation.state if got.delegation is not None else None
                        if state is not None:
                            self.states.add(got.seq, published, state_bytes(state))
                    continue
                read = legacy.read_stops(types[m.topic], m.data, m.topic)
            except (WireError, RecursionError) as exc:
                if len(self.refused) < 100:
                    text = 'nested too deep' if isinstance(exc, RecursionError) else exc
                    self.refused.append(f'log time {m.log_time}: {text}')
                continue
            for one in read:
                stop = one.stop
                if stop.seq is None:
                    self.without_seq += 1
                    continue
                run, new = runs.place(stop.seq, stop.stamp, published)
                if new:       # the new run's stops stored before its stop 0 move to it
                    held = [(runs.of(e[4]), *e[1:]) for e in held]
                    heapq.heapify(held)
                order += 1
                heapq.heappush(held, (run, stop.seq, order, one, published))
                if len(held) > REORDER_WINDOW:
                    out = emit(heapq.heappop(held))
                    if out is not None:
                        yield out
        while held:
            out = emit(heapq.heappop(held))
            if out is not None:
                yield out

    def notes(self) -> list[str]:
        """What reading the stops found that a reader of the report should know."""
        said = []
        if len(self.descriptions) > 1:
            said.append(f'the commutator described itself {len(self.descriptions)} times (a '
                        'command or a parameter changed during the run): the replay starts '
                        'from the first description and replays no command')
        if self.refused:
            said.append(f'{len(self.refused)} recorded messages refused by the decoders '
                        f'(first: {self.refused[0]})')
        if self.without_seq:
            said.append(f'{self.without_seq} stops without a seq (not from a plant) left out')
        if self.duplicates:
            said.append(f'{self.duplicates} stops recorded twice (re-sent) replayed once')
        if self.gaps:
            said.append(f'{self.gaps} stops missing from the recording (gaps in seq)')
        if self.late:
            said.append(f'{self.late} stops recorded more than {REORDER_WINDOW} stops late '
                        'left out')
        ends = self.run.early_end()
        if ends:
            said.append(f'the recording is not the whole run ({"; ".join(ends)}): the stops '
                        'after its end are not replayed')
        return said
