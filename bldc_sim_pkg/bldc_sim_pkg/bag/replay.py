"""Replaying a recorded drive into a fresh commutator, and comparing its answers with the
recorded ones (`bldc_bag replay`), no rclpy.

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

`InProcessCommutator` answers the stops with the code the commutator node runs
(control.drive.CommutatorDrive, which wraps the protocol's CommutatorSide), started at
power-on from the recorded description and any overrides (`starting_values`, every value
checked by the node's specs). Each stop is handed over on its own, so the answer to a
predicted stop is returned (the node runs the same updates, the predicted ones first, when
they come with the stop after them). The ticks a plant ran on its shadow commutator are
replayed by that same code and checked against what the plant applied; the first tick that
differs is found again from a snapshot of the commutator taken before the stop.

`compare` joins the two: one `StopComparison` per stop; `Summary` counts them. Another
commutator (a running commutator_node over DDS: nodes/replay_node.py) answers through the
same `Answerer` protocol.
"""

from __future__ import annotations

import bisect
import difflib
import heapq
import json
import math
from collections import deque
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.cdr import CdrError, codec
from bldc_commutator_pkg.interface.legacy import STATE_TOPIC, TICKS_TOPIC
from bldc_commutator_pkg.interface.lockstep import NS_CLOCK, ProtocolError, timed_update
from bldc_commutator_pkg.interface.specs import ParameterError, check_mapping
from bldc_commutator_pkg.interface.wire import (
    COMMUTATOR_DESCRIPTION,
    GATES_TOPIC,
    HALL_TOPIC,
    HALL_TYPE,
    NO_WAKE,
    GatesMessage,
    StopMessage,
    WireError,
    encode_state,
)

from .drive import GATES_TYPES, HALL_TYPES, DriveRun, drive_namespaces, drive_runs
from .errors import BagError
from .reader import Bag, open_bag

__all__ = ['REORDER_WINDOW', 'Answer', 'Answerer', 'InProcessCommutator', 'Outcome',
           'RecordedStop', 'Recording', 'StopComparison', 'Summary', 'TickDifference',
           'check_overrides', 'compare', 'starting_values']

K = TypeVar('K')
V = TypeVar('V')
REORDER_WINDOW = 4096        # stops held back to put them in seq order (they arrive nearly so)
STRING = codec('std_msgs/msg/String')
STATE = codec('bldc_interfaces/msg/CommutatorState')
REGULATED_MODES = ('current', 'torque')


# -- what is compared -------------------------------------------------------------------------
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


# -- the recording ----------------------------------------------------------------------------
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


# -- the starting parameters --------------------------------------------------------------------
def close_names(name: str) -> str:
    near = difflib.get_close_matches(name, list(COMMUTATOR_PARAMETER_SPECS), n=3)
    return f' (did you mean {" or ".join(near)}?)' if near else ''


def check_overrides(values: Iterable[tuple[str, Any, str]]) -> dict[str, Any]:
    """Checked parameter values (name, value, where it came from), as the node checks them:
    an unknown name, a value of the wrong type or out of its spec's range is a
    ParameterError naming it."""
    checked: dict[str, Any] = {}
    for name, value, source in values:
        spec = COMMUTATOR_PARAMETER_SPECS.get(name)
        if spec is None:
            raise ParameterError(f'{source}: unknown parameter {name!r}{close_names(name)}; '
                                 'the commutator node declares: '
                                 + ', '.join(COMMUTATOR_PARAMETER_SPECS))
        checked[name] = spec.check(value, source)
    return checked


def starting_values(description: Mapping[str, Any], overrides: Mapping[str, Any],
                    source: str) -> dict[str, Any]:
    """Every parameter of the commutator node: the recorded description's (its parameters,
    current_loop_in_plant and the set-point in force), then the overrides, the node's
    defaults for the rest (the node's own parameters the description does not carry:
    pretorque, prediction_depth, ...)."""
    recorded = dict(description['parameters'])
    for name in ('current_loop_in_plant', 'speed_setpoint', 'torque_setpoint'):
        if description.get(name) is not None:
            recorded[name] = description[name]
    values = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    values.update(check_mapping(COMMUTATOR_PARAMETER_SPECS, recorded,
                                source=f'{source}: the recorded commutator_description',
                                require_all=False))
    values.update(overrides)
    return values


# -- who answers ------------------------------------------------------------------------------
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


def state_bytes(state: Any) -> bytes:
    """A commutator state (Commutator.state(), or one decoded from a reply) as the bytes of
    its message, so two states compare as the wire would carry them."""
    return encode_state(state)


# -- the comparison ---------------------------------------------------------------------------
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
