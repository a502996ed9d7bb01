"""What a bag says about the drive runs it recorded, no rclpy: where each recording starts and
ends in its run, and whether its lock-step topics had one publisher.

A drive is the namespace of a `hall` topic of stops (HallStop, or a legacy JointState).

- **Where it starts.** A run's stops are numbered from 0 (`seq`, predicted stops included).
  The first stop recorded is the earliest seq of the first `hall` message (a HallStop carries
  the stops predictions answered before it); one above 0 means the recorder subscribed after
  the run began.
- **Where it ends.** The plant's last status on /diagnostics (hardware_id `bldc_plant`, its
  node in the drive's namespace) counts the stops it sent (`stops`). The recording ends inside
  the run if its last stop (of its last run: after the last stop 0) is below that count, or if
  that status is older than the last stop and says the plant was still running (no later
  status was recorded). Without a plant status the end is not known, and not claimed.
- **One drive.** The recorder counts each topic's publishers while it recorded it (bag/
  metadata.py, docs/bags.md#loss); `hall` or `gates` with more than one mixes two drives (or a
  leftover run) on one domain, and the bag is no one run's record.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.cdr import CdrError, codec
from bldc_commutator_pkg.interface.wire import (
    GATES_TOPIC,
    GATES_TYPE,
    HALL_TOPIC,
    HALL_TYPE,
    WireError,
)

from .errors import BagError
from .metadata import BagLoss


class Bag(Protocol):
    """What this module reads of a bag (reader.Bag, which imports this module, is one)."""

    @property
    def topics(self) -> Mapping[str, Any]: ...

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[Any]: ...


DIAGNOSTICS = '/diagnostics'
PLANT_HARDWARE_ID = 'bldc_plant'
DIAGNOSTIC_ARRAY = codec('diagnostic_msgs/msg/DiagnosticArray')
# The types a drive's lock-step topics are recorded as: today's, and before bldc_interfaces.
HALL_TYPES = (HALL_TYPE, legacy.JOINT_STATE)
GATES_TYPES = (GATES_TYPE, legacy.FLOAT64_MULTIARRAY)
LOCKSTEP_TOPICS = (HALL_TOPIC, GATES_TOPIC)
PARTIAL_HINT = ('start the recorder before the plant, with the plant\'s hall_readers counting '
                'it (bldc_launch --record does), and stop it after the plant')


def drive_namespaces(topics: Mapping[str, Any]) -> list[str]:
    """The namespaces ('' for the root) of the bag's `hall` topics, sorted."""
    return sorted(t[:-len(HALL_TOPIC) - 1] for t in topics
                  if t == f'/{HALL_TOPIC}' or t.endswith(f'/{HALL_TOPIC}'))


def node_namespace(status_name: str) -> str:
    """The namespace of the node a diagnostic status names ('/left/bldc_plant: plant' ->
    '/left', '/bldc_plant: plant' -> '')."""
    node = status_name.split(': ', 1)[0]
    return node.rsplit('/', 1)[0] if '/' in node else ''


def statuses(bag: Bag, source: str) -> Iterator[Any]:
    """Every status of the bag's /diagnostics messages, in log order; BagError if one does
    not decode."""
    if DIAGNOSTICS not in bag.topics:
        return
    for message in bag.messages([DIAGNOSTICS]):
        try:
            array = DIAGNOSTIC_ARRAY.decode(message.data, message.topic)
        except (CdrError, RecursionError) as exc:
            raise BagError(f'{source}: the {DIAGNOSTICS} message at log time '
                           f'{message.log_time} is unreadable ({exc})') from None
        yield from array.status


def last_statuses(bag: Bag, namespace: str | None, source: str) -> dict[str, dict[str, str]]:
    """The last /diagnostics status of each of the drive's nodes, by hardware id
    (bldc_plant, bldc_commutator): its key-value pairs and, under 'message', its message.
    Only nodes under `namespace` if given."""
    found: dict[str, dict[str, str]] = {}
    prefix = None if namespace is None else namespace.rstrip('/') + '/'
    for status in statuses(bag, source):
        if prefix is not None and not status.name.startswith(prefix):
            continue
        found[status.hardware_id] = {**dict(status.values), 'message': status.message}
    return found


def _count(text: str | None) -> int | None:
    try:
        value = int(text) if text is not None else None
    except ValueError:
        return None
    return value if value is not None and value >= 0 else None


@dataclass
class DriveRun:
    """One drive's recording, as far as the bag tells (see the module docstring)."""

    namespace: str                       # '' for the root
    first_stop: int | None = None        # None: no readable stop with a seq
    last_stop: int | None = None         # of the last run
    plant_stops: int | None = None       # the stops the plant's last status says it sent
    plant_state: str = ''                # that status's state ('' without one)
    publishers: dict[str, int] = field(default_factory=dict)   # topic -> more than one
    refused: int = 0                     # hall messages the decoder refused
    first_refusal: str = ''

    @property
    def hall(self) -> str:
        return f'{self.namespace}/{HALL_TOPIC}'

    def partial(self) -> list[str]:
        """Why the recording is a part of its run only (empty: from its first stop to its
        end, as far as the bag tells)."""
        return self.late_start() + self.early_end()

    def late_start(self) -> list[str]:
        """Why the recording does not start at the run's first stop."""
        if self.first_stop is None and not self.refused:
            return [f'{self.hall}: none of the {self.plant_stops} stops the plant sent (its '
                    'last status) was recorded' if self.plant_stops else
                    f'{self.hall} holds no stop: the run is not in the recording']
        if self.first_stop is not None and self.first_stop > 0:
            return [f'{self.hall} starts at stop {self.first_stop}, not 0: the recorder '
                    'subscribed after the run began']
        return []

    def early_end(self) -> list[str]:
        """Why the recording ends before the run did."""
        out = []
        if self.last_stop is not None and self.plant_stops is not None:
            if self.plant_stops > self.last_stop + 1:
                out.append(f'{self.hall} ends at stop {self.last_stop}, but the plant sent '
                           f'{self.plant_stops} stops (its last status)')
            elif self.plant_stops < self.last_stop + 1 and self.plant_state == 'running':
                out.append(f'{self.hall} ends while the plant was still running: its last '
                           f'status in the bag ({self.plant_stops} stops, running) is older '
                           f'than the last stop, {self.last_stop}')
        return out

    def mixed(self) -> list[str]:
        """Why the recording mixes more than one drive or run (empty: one publisher each)."""
        return [f'{topic} had {n} publishers while it was recorded (the recorder\'s count): two '
                'drives or runs on one domain mixed their messages, so the bag is no one run\'s'
                ' record' for topic, n in sorted(self.publishers.items())]

    def unreadable(self) -> list[str]:
        if not self.refused:
            return []
        return [f'{self.hall}: {self.refused} messages the decoder refuses (first: '
                f'{self.first_refusal})']

    def summary(self) -> str:
        """One line: the stops recorded and what the plant said."""
        if self.first_stop is None:
            stops = 'no stop with a seq'
        else:
            stops = f'stops {self.first_stop} to {self.last_stop}'
        if self.plant_stops is not None:
            stops += f'; the plant sent {self.plant_stops} (its last status: ' + (
                self.plant_state or 'no state') + ')'
        else:
            stops += '; no plant status (the run\'s end is not known)'
        return f'{self.hall}: {stops}'


def _stops(bag: Bag, run: DriveRun) -> None:
    """The first stop, and the last of the last run, from the drive's hall messages."""
    msgtype = bag.topics[run.hall].type
    highest: int | None = None
    for message in bag.messages([run.hall]):
        try:
            seqs = [one.stop.seq for one in legacy.read_stops(msgtype, message.data, run.hall)]
        except (WireError, RecursionError) as exc:
            run.refused += 1
            if not run.first_refusal:
                text = 'nested too deep' if isinstance(exc, RecursionError) else exc
                run.first_refusal = f'log time {message.log_time}: {text}'
            continue
        known = [s for s in seqs if s is not None]
        if not known:
            continue
        low, high = min(known), max(known)
        if run.first_stop is None:
            run.first_stop = low
        if low == 0 and highest is not None and highest > 0:
            highest = high                               # a new run: a restarted plant
        else:
            highest = high if highest is None else max(highest, high)
    run.last_stop = highest


def drive_runs(bag: Bag, recorded: BagLoss, source: str, *,
               stops: bool = True) -> list[DriveRun]:
    """Each drive of the bag: where its recording starts and ends (`stops`: its first and
    last stop, read from its hall messages; the plant's last status), and the publishers of
    its lock-step topics that had more than one. BagError if /diagnostics does not decode."""
    topics = bag.topics
    runs = [DriveRun(ns) for ns in drive_namespaces(topics)
            if topics[f'{ns}/{HALL_TOPIC}'].type in HALL_TYPES]
    if not runs:
        return []
    for run in runs:
        if stops:
            _stops(bag, run)
        for name in LOCKSTEP_TOPICS:
            topic = f'{run.namespace}/{name}'
            n = (recorded.loss or {}).get(topic, {}).get('publishers', 0)
            if n > 1:
                run.publishers[topic] = n
    by_namespace = {run.namespace: run for run in runs}
    for status in statuses(bag, source):
        plant = by_namespace.get(node_namespace(status.name))
        if plant is None or status.hardware_id != PLANT_HARDWARE_ID:
            continue
        values = dict(status.values)
        plant.plant_stops = _count(values.get('stops'))
        plant.plant_state = str(values.get('state', ''))[:40]
    return runs


__all__ = ['DIAGNOSTICS', 'GATES_TYPES', 'HALL_TYPES', 'LOCKSTEP_TOPICS', 'PARTIAL_HINT',
           'DriveRun', 'drive_namespaces', 'drive_runs', 'last_statuses', 'node_namespace',
           'statuses']
