"""Recorder node: subscribes raw (CDR bytes as received, no re-serialisation) to a chosen set
of topics and writes them to a rosbag2 MCAP bag (bldc_sim_pkg.bag). Its command line is
`bldc_bag record` (bldc_sim_pkg.cli.record).

Topics: explicit names, a regex or all, less those matching an exclude regex; types come from
the graph, which is polled so topics that appear later are picked up. log_time = the system
time when the message is taken (with use_sim_time: the latest /clock taken before it, 0 before
the first), publish_time = the publisher's source timestamp. Messages are taken from one
reused rcl wait set (`RecorderNode.run`, through spin.Taker), not by an executor.
The `~/resume` std_srvs/Trigger service starts a recording begun paused (`~/pause` pauses).
Recording: the node says so once, in one line (`say`), when its topics are matched: each named
topic subscribed with a publisher matched; with a regex or all, once discovery has settled
(another node seen, every node with its endpoints and every endpoint with its node, unchanged
for SETTLE_S) and every selected topic with a publisher is subscribed and matched, or, with no
other node, after DISCOVERY_BOUND_S. Fast DDS finds the nodes already running within its
announcement period (3 s) on a loaded machine, so the graph is polled every POLL until then;
if the line is not there within SAY_WAITING_S, what it waits for is said in one line.
Loss: the rmw publication sequence number of each message; a gap is counted as lost. The
numbers are per publisher, so they are followed per publisher where the message info names it
(GID_KEY; rclpy 7.1, Jazzy's, gives source and received timestamps and the two sequence
numbers only). Where it does not, a topic is counted only if it had one publisher while it was
recorded: the publishers are read from the graph at every discovery poll and at the end
(publishers that came and went count too), and a sequence number that goes back (a second
publisher, or one that restarted and counts from 1 again: no loss) counts as a second one.
Any other topic's loss is reported unknown, with its number of publishers, never as lost.
A transient-local subscription first gets what the publishers kept from before it (their
history, where a message can be missing: it was replaced while the backlog was sent); a
message whose source timestamp is older than the subscription is recorded but its number is
not followed: counting starts at the first message published after the recorder subscribed,
as on a volatile subscription.
"""

from __future__ import annotations

import contextlib
import importlib
import re
import time
from collections.abc import Callable
from typing import Any, cast

import rclpy
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from bldc_commutator_pkg.node.spin import Taker

from ..bag import BagError, BagWriter
from ..bag.drive_runs import LOCKSTEP_TOPICS
from ..bag.metadata import UNKNOWN_LOSS, dump_counts
from ..bag.qos import INFINITE, default_qos
from ..bag.reader import LOSS_KEY, LOSSLESS_KEY

HIDDEN = ('/rosout', '/parameter_events')
POLL = 0.05            # s: longest wait between turns of the services and stop checks
CONTROL_TURNS = 3      # executor turns (service requests, parameters) per POLL
GID_KEY = 'publisher_gid'    # the sender in a message info, where an rclpy gives it
SETTLE_S = 0.3         # s: a complete graph unchanged this long counts as discovered
SAY_WAITING_S = 1.0    # s: not recording by then: say what it waits for
DISCOVERY_BOUND_S = 3.5    # s: Fast DDS's announcement period (3 s) and a margin: no other
                           # node seen by then means none is running
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # an endpoint whose node discovery has not named yet
LISTED = 12            # topics named in the recording line (then how many more)


def message_class(msgtype: str) -> Any:
    """The Python class of 'pkg/msg/Type'."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _duration(d: Any) -> dict[str, int]:
    ns = getattr(d, 'nanoseconds', 0)
    if ns <= 0 or ns >= 2**63 - 1 or ns >= INFINITE['sec'] * 10**9:
        return dict(INFINITE)
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def qos_dict(profile: QoSProfile) -> dict[str, Any]:
    """rclpy QoSProfile -> rosbag2's dict form."""
    return {
        'history': profile.history.name.lower(), 'depth': int(profile.depth),
        'reliability': profile.reliability.name.lower(),
        'durability': profile.durability.name.lower(),
        'deadline': _duration(profile.deadline), 'lifespan': _duration(profile.lifespan),
        'liveliness': profile.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


class TopicStats:
    """One recorded topic's counts. `last_seq` is the last sequence number per publisher: by
    GID where the message info names the sender, else under None for all of them."""
    __slots__ = ('received', 'lost', 'last_seq', 'gids', 'by_gid', 'went_back', 'backlog_before')

    def __init__(self, backlog_before: int = 0) -> None:
        # A message with an older source timestamp (ns, system clock) came from the
        # publishers' history: recorded, not counted; 0 once the first newer one came.
        self.backlog_before = backlog_before
        self.received = 0
        self.lost = 0
        self.last_seq: dict[bytes | None, int] = {}
        self.gids: set[bytes] = set()     # the publishers the graph showed while recording
        self.by_gid = False               # the message info named the sender
        self.went_back = False            # a sequence number lower than the one before it

    @property
    def publishers(self) -> int:
        """How many publishers the topic had while it was recorded, as far as seen."""
        seen = len(self.gids)
        if self.by_gid:
            seen = max(seen, sum(1 for gid in self.last_seq if gid is not None))
        elif self.went_back:
            seen = max(seen, 2)
        return max(seen, 1 if self.received else 0)

    @property
    def counted(self) -> bool:
        """Whether `lost` is the topic's loss: each publisher's numbers were followed apart,
        or there was only one."""
        return self.by_gid or self.publishers <= 1

    def report(self) -> dict[str, int | str]:
        if self.counted:
            return {'received': self.received, 'published': self.received + self.lost,
                    'lost': self.lost, 'publishers': self.publishers}
        return {'received': self.received, 'lost': UNKNOWN_LOSS,
                'publishers': self.publishers}


class RecorderNode(Node):
    """Subscriptions, services and bag writing; `run()` is the recording loop.

    The loop waits on one reused rcl wait set (a spin.Taker) holding every recording
    subscription (and the /clock subscription with use_sim_time) and drains each ready one
    until it is empty: no executor per message. Between waits it polls the graph for new
    topics, closes the chunk in progress every `flush_interval` and gives the services
    (~/resume, ~/pause, parameters) a turn of an ordinary executor."""

    def __init__(self, writer: BagWriter, *, topics: list[str], regex: str | None,
                 record_all: bool, exclude: str | None, reliability: str, durability: str,
                 depth: int, start_paused: bool, flush_interval: float,
                 discovery_interval: float = 0.25,
                 say: Callable[[str], None] = lambda line: None) -> None:
        super().__init__('bldc_bag_recorder')
        self.started = time.monotonic()
        self.writer = writer
        self.wanted = {self.resolve_topic_name(t) for t in topics}   # ValueError: no name
        self.say = say
        self.recording = False        # said: its topics are matched
        self._waiting_said = False
        self._view: Any = None        # the graph as last seen, and since when
        self._mixed_said: dict[str, int] = {}   # lock-step topic -> publishers said
        self._waiting = 'discovery'   # what keeps it from recording, as last seen
        self._view_since = self.started
        self.regex = re.compile(regex) if regex else None
        self.exclude = re.compile(exclude) if exclude else None
        self.record_all = record_all
        self.reliability = reliability
        self.durability = durability
        self.depth = depth
        self.paused = start_paused
        self.flush_interval = flush_interval
        self.discovery_interval = discovery_interval
        self.stats: dict[str, TopicStats] = {}
        self._subs: dict[str, Any] = {}
        # (raw subscription, handler(data, info)) of everything the loop waits on; the Taker
        # and its wait set are made again when this list changes.
        self._taken: list[tuple[Subscription, Callable[[bytes, dict], None]]] = []
        self._taker: Taker | None = None
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_now = 0
        if self._sim_time:
            # log_time is the latest /clock taken by the loop itself (the node clock would
            # only follow /clock when an executor turns). Raw, as the Taker takes everything.
            clock_sub = self.create_subscription(
                Clock, '/clock', cast(Callable[[Any], None], self._on_clock),
                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
            self._taken.append((clock_sub, self._on_clock))
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.discover()

    # -- control ----------------------------------------------------------------------------
    def resume(self) -> None:
        if self.paused:
            for stats in self.stats.values():
                stats.last_seq.clear()
            self.paused = False
            self.get_logger().info('recording resumed')

    def _on_resume(self, request: Trigger.Request,
                   response: Trigger.Response) -> Trigger.Response:
        self.resume()
        response.success, response.message = True, 'recording'
        return response

    def _on_pause(self, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

    def _on_clock(self, data: bytes, info: dict) -> None:
        clock = deserialize_message(data, Clock).clock
        self._sim_now = clock.sec * 1_000_000_000 + clock.nanosec

    # -- topics -----------------------------------------------------------------------------
    def _selected(self, name: str) -> bool:
        if self.exclude is not None and self.exclude.search(name):
            return False
        if name in self.wanted:
            return True
        if self.regex is not None and self.regex.search(name):
            return True
        return self.record_all and name not in HIDDEN

    def _qos(self, name: str) -> tuple[QoSProfile, list[dict[str, Any]]]:
        infos = self.get_publishers_info_by_topic(name)
        offered = [qos_dict(i.qos_profile) for i in infos] or [default_qos()]
        reliability = self.reliability
        if reliability == 'match':
            reliability = 'best_effort' if any(
                i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos) \
                else 'reliable'
        durability = self.durability
        if durability == 'match':
            durability = 'transient_local' if infos and all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos) \
                else 'volatile'
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy[reliability.upper()],
                         durability=DurabilityPolicy[durability.upper()])
        return qos, offered

    def note_publishers(self) -> None:
        """Add the publishers the graph shows now to each recorded topic's; say when a
        drive's lock-step topic has more than one (two drives, or runs, mix their messages
        and the bag will be no one run's record: bldc_bag check refuses it)."""
        for name, stats in self.stats.items():
            for info in self.get_publishers_info_by_topic(name):
                stats.gids.add(bytes(info.endpoint_gid))
            n = stats.publishers
            if name.rsplit('/', 1)[-1] in LOCKSTEP_TOPICS and n > self._mixed_said.get(name, 1):
                self._mixed_said[name] = n
                self.say(f'bldc_bag record: warning: {name} has had {n} publishers while '
                         'recorded: two drives (or runs) on this domain mix their messages, so '
                         'the bag will be no one run\'s record (bldc_bag check refuses it)')

    def discover(self) -> None:
        self.note_publishers()
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or not self._selected(name):
                continue
            if len(types) != 1:
                self.get_logger().warning(f'{name}: {len(types)} types {types}, not recorded')
                self._subs[name] = None
                continue
            if not self.get_publishers_info_by_topic(name):
                continue                          # only subscribers so far
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                qos, offered = self._qos(name)
                self.writer.add_topic(name, msgtype, offered_qos=offered)
            except (ImportError, AttributeError, ValueError, BagError) as exc:
                self.get_logger().warning(f'{name}: type {msgtype} not recordable ({exc})')
                self._subs[name] = None
                continue
            transient = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            stats = self.stats[name] = TopicStats(time.time_ns() if transient else 0)
            stats.gids.update(bytes(i.endpoint_gid)
                              for i in self.get_publishers_info_by_topic(name))
            handler = self._callback(name, stats)
            # rclpy's annotation names one-argument callbacks only; it calls two-argument
            # ones with (message, message info).
            sub = self.create_subscription(cls, name, cast(Callable[[Any], None], handler),
                                           qos, raw=True)
            self._subs[name] = sub
            self._taken.append((sub, handler))
            self._taker = None
            self.get_logger().info(f'subscribed to {name} ({msgtype})')

    def _callback(self, name: str, stats: TopicStats) -> Callable[[Any, dict], None]:
        write = self.writer.write
        now_ns = time.time_ns

        def on_message(data: bytes, info: dict) -> None:
            if self.paused:
                return
            seq = info.get('publication_sequence_number')
            if seq is not None and stats.backlog_before:
                if (info.get('source_timestamp') or 0) < stats.backlog_before:
                    seq = None                    # from the history sent to a late joiner
                else:
                    stats.backlog_before = 0
            if seq is not None:
                gid = info.get(GID_KEY)
                if gid is not None:
                    gid = bytes(gid)
                    stats.by_gid = True
                last = stats.last_seq.get(gid)
                if last is not None:
                    if seq > last + 1:
                        stats.lost += seq - last - 1
                    elif seq <= last:
                        stats.went_back = True
                stats.last_seq[gid] = seq
            stats.received += 1
            log_time = self._sim_now if self._sim_time else now_ns()
            write(name, data, log_time, info.get('source_timestamp') or log_time,
                  info.get('publication_sequence_number') or 0)

        return on_message

    # -- when it is recording -------------------------------------------------------------
    def _graph_view(self) -> tuple[Any, ...]:
        """The nodes and, per topic, its types and the nodes of its publishers and of its
        subscriptions."""
        def owners(infos: Any) -> tuple[tuple[str, str], ...]:
            return tuple(sorted((i.node_namespace, i.node_name) for i in infos))
        nodes = tuple(sorted((ns, name) for name, ns in self.get_node_names_and_namespaces()))
        topics = tuple(
            (name, tuple(types), owners(self.get_publishers_info_by_topic(name)),
             owners(self.get_subscriptions_info_by_topic(name)))
            for name, types in sorted(self.get_topic_names_and_types()))
        return nodes, topics

    def _unsettled(self, view: tuple[Any, ...], waited: float) -> str:
        """What discovery has not shown yet ('' if the graph is complete): another node,
        each node's endpoints and each endpoint's node, and (until DISCOVERY_BOUND_S) the
        publisher of a drive's lock-step topic that has subscribers (a commutator's hall
        before the plant is found, a plant's gates before the commutator is)."""
        nodes, topics = view
        me = (self.get_namespace(), self.get_name())
        others = [n for n in nodes if n != me]
        if not others:
            return f'no other node seen yet on ROS_DOMAIN_ID {self.context.get_domain_id()}'
        owners = {owner for _, _, pubs, subs in topics for owner in pubs + subs}
        if any(name == UNKNOWN_NODE for _, name in owners):
            return 'endpoints whose node discovery has not named yet'
        bare = [n for n in others if n not in owners]
        if bare:
            ns, name = bare[0]
            return f'the endpoints of {ns.rstrip("/")}/{name}'
        readers_only = [name for name, _, pubs, subs in topics
                        if name.rsplit('/', 1)[-1] in LOCKSTEP_TOPICS and not pubs
                        and any(s != me for s in subs) and self._selected(name)]
        if readers_only and waited < DISCOVERY_BOUND_S:
            return f'a publisher of {readers_only[0]}, which has subscribers'
        return ''

    def _unmatched(self) -> list[str]:
        """The selected topics not yet recording: named ones not on the graph, and those
        subscribed whose publishers are not matched yet."""
        out = [f'{name} (not on the graph yet)' for name in sorted(self.wanted)
               if name not in self._subs]
        for name, sub in sorted(self._subs.items()):
            if sub is not None and sub.get_publisher_count() == 0 \
                    and self.count_publishers(name) > 0:
                out.append(f'{name} (its publisher not matched yet)')
        return out

    def waiting_for(self) -> str:
        """What keeps it from recording ('' once it records)."""
        return '' if self.recording else self._waiting

    def _check_recording(self) -> None:
        """Say, once, that it records (its topics matched), or after SAY_WAITING_S what it
        waits for."""
        waited = time.monotonic() - self.started
        unmatched = self._unmatched()
        waiting = ', '.join(unmatched[:3]) + (f' and {len(unmatched) - 3} more'
                                              if len(unmatched) > 3 else '')
        if self.wanted:
            ready = not unmatched
        else:
            view = self._graph_view()
            if view != self._view:
                self._view, self._view_since = view, time.monotonic()
            unsettled = self._unsettled(view, waited)
            stable = time.monotonic() - self._view_since >= SETTLE_S
            ready = not unmatched and stable and (
                not unsettled or (unsettled.startswith('no other node')
                                  and waited >= DISCOVERY_BOUND_S))
            if not waiting and unsettled:
                waiting = f'discovery ({unsettled})'
            elif not waiting and not stable:
                waiting = 'discovery to settle'
        self._waiting = waiting
        if ready:
            self.recording = True
            self.say(self._recording_line(waited))
        elif waited >= SAY_WAITING_S and not self._waiting_said:
            self._waiting_said = True
            self.say(f'bldc_bag record: waiting for {waiting} ({waited:.1f} s after the '
                     'start; every topic is recorded from when it is matched)')

    def _recording_line(self, waited: float) -> str:
        names = sorted(n for n, sub in self._subs.items() if sub is not None)
        if names:
            listed = ', '.join(names[:LISTED]) + (f' and {len(names) - LISTED} more'
                                                  if len(names) > LISTED else '')
            what = f'{len(names)} topic{"s" if len(names) != 1 else ""} ({listed})'
        else:
            what = ('no topic yet (no other node on ROS_DOMAIN_ID '
                    f'{self.context.get_domain_id()}): every selected topic that appears')
        paused = ' (paused: nothing is written until resumed)' if self.paused else ''
        return f'recording to {self.writer.path}: {what}, {waited:.2f} s after the start{paused}'

    # -- the recording loop -----------------------------------------------------------------
    def run(self, executor: Executor, stopped: Callable[[], bool]) -> None:
        """Record until `stopped()` (checked at least every `POLL` s)."""
        now = time.monotonic
        next_discovery = now() + self.discovery_interval
        next_flush = now() + self.flush_interval
        next_control = now()
        while not stopped() and rclpy.ok(context=self.context):
            t = now()
            if t >= next_control:
                # Services and parameters: a few turns of the executor, never waiting.
                for _ in range(CONTROL_TURNS):
                    executor.spin_once(timeout_sec=0)
                next_control = t + POLL
            if t >= next_discovery:
                self.discover()
                if not self.recording:
                    self._check_recording()
                # Until it records, the graph is looked at every POLL (topics found sooner).
                next_discovery = t + (self.discovery_interval if self.recording else POLL)
            if self.flush_interval > 0 and t >= next_flush:
                self.writer.flush()
                next_flush = t + self.flush_interval
            deadline = min(next_control, next_discovery,
                           next_flush if self.flush_interval > 0 else next_control)
            if self._taker is None:
                self._taker = Taker(self._taken, self.context, with_info=True)
            self._taker.take(deadline - now())

    def loss_report(self) -> dict[str, dict[str, int | str]]:
        """Per topic: received, lost (or UNKNOWN_LOSS), publishers, and published where the
        loss was counted."""
        return {name: s.report() for name, s in self.stats.items()}

    def write_loss_report(self) -> None:
        """The loss counts into the bag's metadata (custom_data), for `bldc_bag info` and
        `check`; lossless is true if no counted topic lost a message."""
        # The last look at the graph; a failing one (a context already shut down) must not
        # cost the counts.
        with contextlib.suppress(Exception):
            self.note_publishers()
        report = self.loss_report()
        self.writer.custom_data[LOSS_KEY] = dump_counts(report)
        self.writer.custom_data[LOSSLESS_KEY] = str(
            all(r['lost'] in (0, UNKNOWN_LOSS) for r in report.values())).lower()
