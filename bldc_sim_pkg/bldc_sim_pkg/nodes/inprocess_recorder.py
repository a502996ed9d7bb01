"""In-process recorder: the drive's own messages written to a bag as its nodes publish them.

A recorder over DDS can lose messages (a reader held off the CPU while a keep-last writer
moves on); this one has no DDS between the drive and the file, as rosbag2's composable
recorder in a component container: every publisher of the nodes it is given (but /rosout and
/parameter_events) writes each message into the bag in the same call that publishes it, as
the CDR bytes it publishes (a message object is serialised once, and those bytes go out on
the wire too). A volatile publisher with no reader over DDS (the composed lock-step topics, as
a rule) writes into the bag only: DDS would deliver to no one, and its publish call cost
about 30 us a message, more than the stop itself (whether it has readers is looked at every
WATCH_PERIOD, as the composed nodes look at theirs). So the bag holds every message the drive
published, by construction, in lock-step or real time, loaded or not, and its loss report
counts each publisher apart: nothing lost, with the number of the drive's publishers on each
topic.

The bag is the one `bldc_bag record` writes (bldc_sim_pkg.bag.BagWriter): the same topics as
the drive publishes them, types, definitions, offered QoS (each publisher's), loss counts in
custom_data; log_time and publish_time are the system time of the publish call (the recorder
over DDS takes the receive time, a few microseconds to milliseconds later), the sequence
numbers count each publisher's messages from 1, as the rmw's do. Messages other processes
publish (a command sent with bldc_topic pub) are not recorded: only the drive's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import serialize_message

from bldc_commutator_pkg.interface.specs import ParameterError, Spec
from bldc_commutator_pkg.node.spin import DriveNode

from ..bag import BagError, BagWriter
from ..bag.metadata import dump_counts
from ..bag.reader import LOSS_KEY, LOSSLESS_KEY
from .recorder_node import HIDDEN, qos_dict

FLUSH_PERIOD = 1.0      # s of wall time between chunk flushes, as bldc_bag record's default
WATCH_PERIOD = 0.1      # s of wall time between looks for DDS readers of each publisher
# rosbag2's composable recorder takes the bag directory as `storage.uri`.
STORAGE_URI = Spec('storage.uri', '-', 'record the run into this new bag directory from '
                   'inside the process, every message the drive publishes (no DDS between '
                   'the drive and the file); empty: no recording', kind=str, default='',
                   read_only=True)


def type_name(msg_type: Any) -> str:
    """'pkg/msg/Type' of a generated message class."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


class InProcessRecorder(DriveNode):
    """Records what the publishers of `nodes` send into the new bag directory `path`
    (ParameterError naming STORAGE_URI if it cannot be made); the bag is finished in
    `finish()`, after the nodes listed before it in the process have finished."""

    def __init__(self, path: str, nodes: Iterable[Any], **kwargs: Any) -> None:
        try:
            self.writer = BagWriter(Path(path))
        except (BagError, OSError) as exc:
            raise ParameterError(f'parameter {STORAGE_URI.name}: {exc}') from None
        super().__init__('bldc_bag_recorder', **kwargs)
        self._lock = threading.Lock()     # publishers may be called from other threads
        self._counts: dict[str, list[int]] = {}      # topic -> messages per publisher
        # Per volatile publisher, whether DDS has a reader for it: [publisher, readers?].
        self._watched: list[list[Any]] = []
        by_topic: dict[str, list[Publisher]] = {}
        for node in nodes:
            for pub in node.publishers:
                if pub.topic_name not in HIDDEN:
                    by_topic.setdefault(pub.topic_name, []).append(pub)
        for topic, pubs in sorted(by_topic.items()):
            self.writer.add_topic(topic, type_name(pubs[0].msg_type),
                                  offered_qos=[qos_dict(p.qos_profile) for p in pubs])
            self._counts[topic] = [0] * len(pubs)
            for index, pub in enumerate(pubs):
                self._tap(pub, index)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(FLUSH_PERIOD, self._flush, clock=steady)
        self.create_timer(WATCH_PERIOD, self._watch, clock=steady)
        self._watch()
        self._closed = False

    @property
    def topics(self) -> list[str]:
        return list(self._counts)

    def _tap(self, pub: Publisher, index: int) -> None:
        """pub.publish now also writes what it publishes."""
        publish: Callable[[Any], None] = pub.publish
        topic = pub.topic_name
        counts = self._counts[topic]
        write, lock, now_ns = self.writer.write, self._lock, time.time_ns
        live = [pub, True]
        if pub.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL:
            self._watched.append(live)     # transient local: kept for late joiners, always

        def recorded(msg: Any) -> None:
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            if live[1]:
                publish(data)
            with lock:
                if self._closed:
                    return
                counts[index] += 1
                t = now_ns()
                write(topic, data, t, t, counts[index])
        pub.publish = recorded          # type: ignore[method-assign]

    def _watch(self) -> None:
        for live in self._watched:
            live[1] = live[0].get_subscription_count() > 0

    def _flush(self) -> None:
        with self._lock:
            if not self._closed:
                self.writer.flush()

    def loss_report(self) -> dict[str, dict[str, int | str]]:
        """Per topic, as the recorder over DDS reports it: nothing lost, each publisher's
        messages counted apart."""
        return {topic: {'received': sum(c), 'published': sum(c), 'lost': 0,
                        'publishers': len(c)} for topic, c in self._counts.items()}

    def close(self) -> int:
        """Finish the bag (its summary, metadata.yaml, the loss counts); the messages written."""
        with self._lock:
            if self._closed:
                return sum(map(sum, self._counts.values()))
            self._closed = True
            self.writer.custom_data[LOSS_KEY] = dump_counts(self.loss_report())
            self.writer.custom_data[LOSSLESS_KEY] = 'true'
            self.writer.close()
            return sum(map(sum, self._counts.values()))

    def finish(self) -> None:
        total = self.close()
        print(f'wrote {total} messages on {len(self._counts)} topics to {self.writer.path} '
              '(recorded in process)', flush=True)

    def destroy_node(self) -> None:
        self.close()                     # also when the spin ended without finish()
        super().destroy_node()
