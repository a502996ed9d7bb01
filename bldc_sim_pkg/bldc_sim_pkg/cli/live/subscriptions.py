"""The ROS side of bldc_live: the drive's topics in, the server's channels out.

A topic is subscribed (raw, best effort: a slow viewer loses messages, it never holds the drive
back) only while a client subscribes its channel, and taken from one wait set. joint_states,
gates and /diagnostics are served as the messages they are: the bytes received, decoded only to
check them and read their stamps, logged at their sim time when the decimation keeps them.
Telemetry batches are decimated and their kept samples served one message each (samples.py).
Nothing is served while bldc_live is over its CPU share (cpu_share.py).
"""

from __future__ import annotations

import importlib
import json
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from bldc_commutator_pkg.interface import cdr, wire
from bldc_commutator_pkg.node.discovery import keep_discovery_local
from bldc_commutator_pkg.node.spin import Taker

from .cpu_share import CpuShare
from .decimation import Decimator
from .samples import SAMPLE_TYPE, SampleEncoder
from .server import Demand, cdr_channel
from .sim_time import SimClock
from .throttle import Throttle

NS = 1_000_000_000
POLL_S = 0.05                # longest wait before the subscriptions and the clock are looked at
QUIET_NOTICE_S = 5.0         # wall time after a client subscribes before "nothing yet"
DEPTH = 100                  # best-effort reader history per topic (telemetry: 1 s of sim time)
RESET_PERIOD_S = 2.0         # wall time between two resets of the clients' session
SHED_NOTICE_S = 10.0         # wall time between two notices of messages not served
TURN_S = 0.1                 # wall time a turn may spend serving what one wait brought; a
                             # bldc_live left little CPU time takes longer per message, and
                             # the rest of a turn is dropped unread (so a stop is prompt too)
DEFAULT_SAMPLE_RATE = 20000.0
JOINT_STATE = 'sensor_msgs/msg/JointState'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
STRING = 'std_msgs/msg/String'
T_AT = wire.TELEMETRY_COLUMNS.index('t')


@dataclass(frozen=True)
class Served:
    """A drive topic and the channel it is served on."""

    key: str
    topic: str              # relative to the node's namespace, or absolute
    ros_type: str           # the topic's type
    served_type: str        # the channel's


SERVED = (
    Served('telemetry', wire.TELEMETRY_TOPIC, wire.TELEMETRY_TYPE, SAMPLE_TYPE),
    Served('joint_states', 'joint_states', JOINT_STATE, JOINT_STATE),
    Served('gates', wire.GATES_TOPIC, wire.GATES_TYPE, wire.GATES_TYPE),
    Served('diagnostics', '/diagnostics', DIAGNOSTIC_ARRAY, DIAGNOSTIC_ARRAY),
)
# The order the topics are taken in, so what the CPU share leaves goes to the rare and then to
# the main channels first: a status or a joint state costs little, telemetry is what is
# plotted, and the replies come last.
TAKE_ORDER = ('diagnostics', 'joint_states', 'telemetry', 'gates')


def ros_class(msgtype: str) -> Any:
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def say(text: str) -> None:
    print(f'bldc_live: {text}', flush=True)


class Feed:
    """One drive topic served on one channel: its ROS subscription exists only while a client
    subscribes the channel."""

    def __init__(self, served: Served, topic: str, handle: Callable[[bytes], None],
                 channel: Any) -> None:
        self.served, self.topic, self.handle, self.channel = served, topic, handle, channel
        self.msg_type = ros_class(served.ros_type)
        self.subscription: Any = None
        self.received = self.sent = 0
        self.shed = 0                  # dropped unread: over the CPU share, or behind
        self.samples = 0               # telemetry: the samples in the batches received
        self.subscribed_at = 0.0
        self.said_quiet = False


class LiveView:
    """The node and its feeds."""

    def __init__(self, node: Any, context: Any, server: Any, demand: Demand,
                 max_rate: float, share: CpuShare, server_log: Throttle,
                 stopped: threading.Event) -> None:
        self.node, self.server, self.demand, self.stopped = node, server, demand, stopped
        self.new_turn()
        self.max_rate, self.share = max_rate, share
        self.samples = SampleEncoder()
        self.clock = SimClock()
        self.sample_rate: float | None = None
        self.said_rate = False
        self.restarts = 0
        self.said_publishers = False
        self.next_reset = 0.0
        self.refusals = Throttle(say)
        self.shedding = Throttle(say, SHED_NOTICE_S)
        self.throttles = (self.refusals, self.shedding, server_log)
        self.decimators = {s.key: Decimator(max_rate) for s in SERVED}
        self.codecs = {s.key: cdr.codec(s.ros_type) for s in SERVED if s.key != 'telemetry'}
        self.qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
        handlers = {'telemetry': self.on_telemetry, 'joint_states': self.on_joint_state,
                    'gates': self.on_gates, 'diagnostics': self.on_diagnostics}
        self.feeds: dict[str, Feed] = {}
        for served in SERVED:
            topic = node.resolve_topic_name(served.topic)
            self.feeds[served.key] = Feed(served, topic, handlers[served.key],
                                          cdr_channel(context, topic, served.served_type))
        # The plant's description (transient local) says its Hall count and sample rate.
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.description = node.create_subscription(
            ros_class(STRING), node.resolve_topic_name(wire.PLANT_DESCRIPTION),
            lambda _: None, latched, raw=True)
        self.changed = True

    # the subscriptions -------------------------------------------------------------------------
    def reconcile(self) -> bool:
        """Subscribe the topics whose channels a client subscribes, drop the others; True if
        anything changed (the wait set is then rebuilt)."""
        changed, self.changed = self.changed, False
        for feed in self.feeds.values():
            clients = self.demand.count(feed.channel.id())
            if clients and feed.subscription is None:
                feed.subscription = self.node.create_subscription(
                    feed.msg_type, feed.topic, lambda _: None, self.qos, raw=True)
                feed.subscribed_at, feed.said_quiet = time.monotonic(), False
                say(f'{feed.topic}: a client subscribed; serving it')
                changed = True
            elif not clients and feed.subscription is not None:
                self.node.destroy_subscription(feed.subscription)
                feed.subscription = None
                say(f'{feed.topic}: no client subscribes; not serving it '
                    f'({feed.sent} messages sent so far)')
                changed = True
        return changed

    def taken(self) -> list[tuple[Any, Callable[[bytes], None]]]:
        pairs = [(self.description, self.on_description)]
        feeds = [self.feeds[key] for key in TAKE_ORDER]
        return pairs + [(f.subscription, self.counted(f)) for f in feeds
                        if f.subscription is not None]

    def new_turn(self) -> None:
        """Before a wait: the messages it brings start a turn of TURN_S."""
        self.turn_started: float | None = None

    def behind(self) -> bool:
        """Whether to drop a message unread: over the CPU share, past the turn's time, or
        stopping (decoding it would cost as much as serving a few)."""
        now = time.monotonic()
        if self.turn_started is None:
            self.turn_started = now
        return self.share.over() or now - self.turn_started > TURN_S or self.stopped.is_set()

    def counted(self, feed: Feed) -> Callable[[bytes], None]:
        """The feed's handler, counting what arrives and dropping it unread when behind."""
        notice = (f'over its CPU share ({100 * self.share.share:g} % of a core, --max-cpu) or '
                  'left too little CPU time: messages are dropped, not served')

        def handle(raw: bytes) -> None:
            feed.received += 1
            if self.behind():
                feed.shed += 1
                self.shedding.report('shed', notice)
                return
            feed.handle(raw)
        return handle

    def failed(self, exc: Exception) -> None:
        """A message that is not what its topic carries: said (throttled), never served."""
        text = str(exc) or type(exc).__name__
        self.refusals.report(text.split(':', 1)[0], f'refused a message: {text}')

    def tick(self) -> None:
        """After every wait: the server's clock, the throttled notices, and a word where a
        subscribed topic is silent."""
        now = time.monotonic()
        due = self.clock.due(now)
        if due is not None:
            self.server.broadcast_time(due)
        for throttle in self.throttles:
            throttle.flush()
        for feed in self.feeds.values():
            if (feed.subscription is not None and not feed.received and not feed.said_quiet
                    and now - feed.subscribed_at >= QUIET_NOTICE_S):
                feed.said_quiet = True
                say(f'nothing on {feed.topic} yet (ROS_DOMAIN_ID '
                    f'{os.environ.get("ROS_DOMAIN_ID", "0")}): is a drive running?')

    # sim time ----------------------------------------------------------------------------------
    def seen(self, key: str, first_ns: int, last_ns: int) -> None:
        """A stream's stamps: sim time going back on it is a new run (the telemetry's resets
        the clients' session, at most every RESET_PERIOD_S)."""
        went_back_from = self.clock.seen(key, first_ns, last_ns)
        if went_back_from is None:
            return
        self.decimators[key].reset()
        if key != 'telemetry':
            return
        self.restarts += 1
        feed = self.feeds[key]
        publishers = self.node.count_publishers(feed.topic)
        if self.restarts == 1 or publishers > 1 and not self.said_publishers:
            why = (f'{publishers} publishers on {feed.topic}: two drives in one namespace? '
                   'the view mixes them' if publishers > 1 else 'a new run')
            self.said_publishers = publishers > 1
            say(f'sim time went back ({went_back_from / NS:.3f} s -> {first_ns / NS:.3f} s): '
                f'{why}; the clients start again')
        now = time.monotonic()
        if now >= self.next_reset:
            self.server.clear_session()
            self.next_reset = now + RESET_PERIOD_S
        self.clock.restart(last_ns)

    # the handlers ------------------------------------------------------------------------------
    def on_description(self, raw: bytes) -> None:
        text = cdr.decode(STRING, raw, wire.PLANT_DESCRIPTION).data
        try:
            document = json.loads(text)
        except ValueError:
            raise wire.WireError(f'{wire.PLANT_DESCRIPTION}: not JSON') from None
        options = document.get('options', {}) if isinstance(document, dict) else {}
        if not isinstance(options, dict):
            return
        if options.get('hall_count') in (3, 6):
            self.samples.hall_count = int(options['hall_count'])
        if isinstance(options.get('sample_rate_hz'), int | float):
            self.sample_rate = float(options['sample_rate_hz'])

    def on_telemetry(self, raw: bytes) -> None:
        feed = self.feeds['telemetry']
        _, table = wire.decode_telemetry(raw, feed.topic)
        if not table.shape[0]:
            return
        feed.samples += table.shape[0]
        stamps = np.rint(table[:, T_AT] * NS).astype(np.int64)
        self.seen('telemetry', int(stamps[0]), int(stamps[-1]))
        codes = table[:, self.samples.code_at].astype(np.int64)
        keep = self.decimators['telemetry'].keep(stamps, codes)
        if not self.said_rate:
            self.said_rate = True
            self.say_rate(stamps)
        kept = int(np.count_nonzero(keep))
        if not kept or not feed.channel.has_sinks():
            return
        log = feed.channel.log
        for ns, message in self.samples.encode(table[keep], stamps[keep]):
            log(message, log_time=ns)
        feed.sent += kept

    def say_rate(self, stamps: np.ndarray) -> None:
        rate = self.sample_rate
        if rate is None and stamps.size > 1:
            rate = NS / float(np.median(np.diff(stamps)))
        rate = rate or DEFAULT_SAMPLE_RATE
        every = max(1.0, rate / self.max_rate)
        say(f'telemetry: {rate:g} samples per sim second in; kept: the first of every '
            f'{self.decimators["telemetry"].period_ns / 1e6:g} ms of sim time (1 in '
            f'{every:.3g}) and every Hall edge')

    def relay(self, key: str, raw: bytes, ns: int) -> None:
        """A message served as it came, if the decimation keeps it."""
        feed = self.feeds[key]
        if self.decimators[key].keep_one(ns) and feed.channel.has_sinks():
            feed.channel.log(raw, log_time=ns)
            feed.sent += 1

    def on_joint_state(self, raw: bytes) -> None:
        stamp = self.codecs['joint_states'].decode(raw, self.feeds['joint_states'].topic) \
            .header.stamp
        ns = wire.checked_stamp(stamp.sec * NS + stamp.nanosec, 'joint_states')
        self.seen('joint_states', ns, ns)
        self.relay('joint_states', raw, ns)

    def on_gates(self, raw: bytes) -> None:
        gates = self.codecs['gates'].decode(raw, self.feeds['gates'].topic)
        if gates.reply:                     # stamped with the stop it answers
            stamp = gates.header.stamp
            ns = wire.checked_stamp(stamp.sec * NS + stamp.nanosec, 'gates')
            self.seen('gates', ns, ns)
        else:                               # plain duties: at the latest sim time seen
            ns = self.clock.latest_ns or 0
        self.relay('gates', raw, ns)

    def on_diagnostics(self, raw: bytes) -> None:
        """Every status is served (a few per second: one per node per wall second, and
        one per node at its end), at its stamp: the nodes stamp theirs with sim time."""
        feed = self.feeds['diagnostics']
        stamp = self.codecs['diagnostics'].decode(raw, feed.topic).header.stamp
        ns = wire.checked_stamp(stamp.sec * NS + stamp.nanosec, feed.topic)
        if feed.channel.has_sinks():
            feed.channel.log(raw, log_time=ns)
            feed.sent += 1

    def summary(self) -> str:
        """What was served: per channel, messages sent of those received."""
        parts = []
        for key, feed in self.feeds.items():
            shed = f', {feed.shed} dropped unread' if feed.shed else ''
            if key == 'telemetry':
                parts.append(f'{feed.topic} {feed.sent} samples of {feed.samples} read (in '
                             f'{feed.received} batches{shed})')
            else:
                parts.append(f'{feed.topic} {feed.sent} of {feed.received}{shed}')
        return ', '.join(parts)


def serve(prog: str, ros_args: list[str], server: Any, context: Any, demand: Demand,
          max_rate: float, share: CpuShare, server_log: Throttle, stopped: threading.Event,
          started: Callable[[LiveView], None]) -> int | str:
    """Run the ROS side until `stopped`: 0, or a bad --ros-args' one line."""
    keep_discovery_local(prog)
    try:
        rclpy.init(args=[prog, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:                     # a malformed --ros-args
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
        return f'bad ROS arguments ({type(exc).__name__}): {text}'
    node = None
    try:
        node = rclpy.create_node(prog, start_parameter_services=False)
        live = LiveView(node, context, server, demand, max_rate, share, server_log, stopped)
        started(live)
        taker = Taker([], node.context)
        while not stopped.is_set() and rclpy.ok():
            if live.reconcile():
                taker = Taker(live.taken(), node.context, on_error=live.failed)
            wait = share.wait_s()
            if wait > 0.0:                 # over its CPU share: let the messages wait
                time.sleep(min(wait, POLL_S))
            else:
                live.new_turn()
                taker.take(POLL_S)
            live.tick()
        for throttle in live.throttles:
            throttle.flush(everything=True)
        say(f'stopped; sent: {live.summary()}'
            + (f'; over its CPU share for {share.over_s:.1f} s' if share.over_s else ''))
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
