"""Recorder node: subscribes raw (CDR bytes as received, no re-serialisation) to a chosen set
of topics and writes them to a rosbag2 MCAP bag (bldc_sim_pkg.bag).

Topics: explicit names, a regex (`--regex`) or all (`--all`); types come from the graph, which
is polled so topics that appear later are picked up. log_time = the system time when the
message is taken (with use_sim_time: the latest /clock taken before it, 0 before the first),
publish_time = the publisher's source timestamp. Messages are taken from one reused rcl wait
set (`RecorderNode.run`), not by an executor.
SIGINT and SIGTERM finish the bag (summary, metadata.yaml); SIGUSR1 or the `~/resume`
std_srvs/Trigger service starts a recording begun with `--start-paused` (`~/pause` pauses).
Loss: the rmw publication sequence number of each message; a gap is counted as lost.
The numbers are per publisher and the message info does not say which publisher sent a
message, so the count is exact only for topics with one publisher.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import re
import signal
import sys
import time
from collections.abc import Callable
from typing import Any, cast

import rclpy
from rclpy._rclpy_pybind11 import WaitSet
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from ..argtypes import (
    OneLineParser,
    at_most,
    nonnegative_float,
    positive_float,
    positive_int,
    split_ros_args,
)
from ..bag import BagError, BagWriter
from ..bag.qos import INFINITE, default_qos
from ..bag.reader import LOSS_KEY, LOSSLESS_KEY

HIDDEN = ('/rosout', '/parameter_events')
POLL = 0.05            # s: longest wait between turns of the services and stop checks
CONTROL_TURNS = 3      # executor turns (service requests, parameters) per POLL
DRAIN_LIMIT = 10_000   # messages taken from one subscription before looking at the others
MAX_DEPTH = 1_000_000  # subscription/publisher KEEP_LAST depth accepted on the command line
MAX_DURATION = 1e9     # s: --max-duration in integer nanoseconds stays far inside int64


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
    __slots__ = ('received', 'lost', 'last_seq')

    def __init__(self) -> None:
        self.received = 0
        self.lost = 0
        self.last_seq = None


class RecorderNode(Node):
    """Subscriptions, services and bag writing; `run()` is the recording loop.

    The loop waits on one reused rcl wait set holding every recording subscription (and the
    /clock subscription with use_sim_time) and drains each ready one with `take_message` until
    it is empty: no executor per message. Between waits it polls the graph for new topics,
    closes the chunk in progress every `flush_interval` and gives the services (~/resume,
    ~/pause, parameters) a turn of an ordinary executor."""

    def __init__(self, writer: BagWriter, *, topics: list[str], regex: str | None,
                 record_all: bool, reliability: str, durability: str, depth: int,
                 start_paused: bool, flush_interval: float,
                 discovery_interval: float = 0.25) -> None:
        super().__init__('bldc_bag_recorder')
        self.writer = writer
        self.wanted = set(topics)
        self.regex = re.compile(regex) if regex else None
        self.record_all = record_all
        self.reliability = reliability
        self.durability = durability
        self.depth = depth
        self.paused = start_paused
        self.flush_interval = flush_interval
        self.discovery_interval = discovery_interval
        self.stats: dict[str, TopicStats] = {}
        self._subs: dict[str, Any] = {}
        # (subscription, handler(msg, info)) of everything the loop waits on; the wait set is
        # rebuilt when this list changes.
        self._taken: list[tuple[Subscription, Callable[[Any, dict], None]]] = []
        self._wait_set: WaitSet | None = None
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_now = 0
        if self._sim_time:
            # log_time is the latest /clock taken by the loop itself (the node clock would
            # only follow /clock when an executor turns).
            clock_sub = self.create_subscription(
                Clock, '/clock', self._on_clock,
                QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.BEST_EFFORT))
            self._taken.append((clock_sub, self._on_clock))
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.discover()

    # -- control ----------------------------------------------------------------------------
    def resume(self) -> None:
        if self.paused:
            for stats in self.stats.values():
                stats.last_seq = None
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

    def _on_clock(self, msg: Clock, info: dict | None = None) -> None:
        self._sim_now = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    # -- topics -----------------------------------------------------------------------------
    def _selected(self, name: str) -> bool:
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

    def discover(self) -> None:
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
            stats = self.stats[name] = TopicStats()
            handler = self._callback(name, stats)
            # rclpy's annotation names one-argument callbacks only; it calls two-argument
            # ones with (message, message info).
            sub = self.create_subscription(cls, name, cast(Callable[[Any], None], handler),
                                           qos, raw=True)
            self._subs[name] = sub
            self._taken.append((sub, handler))
            self._wait_set = None
            self.get_logger().info(f'subscribed to {name} ({msgtype})')

    def _callback(self, name: str, stats: TopicStats) -> Callable[[Any, dict], None]:
        write = self.writer.write
        now_ns = time.time_ns

        def on_message(data: bytes, info: dict) -> None:
            if self.paused:
                return
            seq = info.get('publication_sequence_number')
            if seq is not None:
                last = stats.last_seq
                if last is not None and seq > last + 1:
                    stats.lost += seq - last - 1
                stats.last_seq = seq
            stats.received += 1
            log_time = self._sim_now if self._sim_time else now_ns()
            write(name, data, log_time, info.get('source_timestamp') or log_time, seq or 0)

        return on_message

    # -- the recording loop -----------------------------------------------------------------
    def take_ready(self, timeout: float) -> int:
        """Wait up to `timeout` s for messages, then take every message of every ready
        subscription (each drained until empty, up to `DRAIN_LIMIT`); the number taken."""
        if not self._taken:                       # rcl refuses to wait on an empty set
            time.sleep(max(timeout, 0.0))
            return 0
        if self._wait_set is None:
            self._wait_set = WaitSet(len(self._taken), 0, 0, 0, 0, 0, self.context.handle)
        wait_set = self._wait_set
        wait_set.clear_entities()
        for sub, _ in self._taken:
            wait_set.add_subscription(sub.handle)
        wait_set.wait(int(max(timeout, 0.0) * 1e9))
        ready = wait_set.get_ready_entities('subscription')
        if not ready:
            return 0
        taken = 0
        for sub, handler in self._taken:
            if sub.handle.pointer not in ready:
                continue
            take, cls, raw = sub.handle.take_message, sub.msg_type, sub.raw
            for _ in range(DRAIN_LIMIT):
                got = take(cls, raw)
                if got is None:
                    break
                handler(*got)
                taken += 1
        return taken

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
                next_discovery = t + self.discovery_interval
            if self.flush_interval > 0 and t >= next_flush:
                self.writer.flush()
                next_flush = t + self.flush_interval
            deadline = min(next_control, next_discovery,
                           next_flush if self.flush_interval > 0 else next_control)
            self.take_ready(deadline - now())

    def loss_report(self) -> dict[str, dict[str, int]]:
        return {name: {'received': s.received, 'published': s.received + s.lost,
                       'lost': s.lost} for name, s in self.stats.items()}


def build_parser(prog: str = 'bldc_bag record') -> OneLineParser:
    ap = OneLineParser(prog=prog, description='Record topics into a rosbag2 MCAP bag.')
    ap.add_argument('topics', nargs='*', help='topic names to record')
    ap.add_argument('-a', '--all', action='store_true', help='record every topic')
    ap.add_argument('-e', '--regex', help='record the topics matching this regular expression')
    ap.add_argument('-o', '--output', help='bag directory to create (default: '
                    'rosbag2_YYYY_MM_DD-HH_MM_SS); an existing one is refused')
    ap.add_argument('--max-duration', type=at_most(positive_float, MAX_DURATION), default=0.0,
                    metavar='S', help='start a new .mcap file every S seconds of log time')
    ap.add_argument('--max-size', type=positive_int, default=0, metavar='BYTES',
                    help='start a new .mcap file when the current one reaches BYTES')
    ap.add_argument('--compression', choices=('none', 'zstd'), default='none',
                    help='chunk compression (default none)')
    ap.add_argument('--chunk-size', type=positive_int, default=1 << 20, metavar='BYTES',
                    help='MCAP chunk size (default 1 MiB): a SIGKILL loses at most one chunk')
    ap.add_argument('--flush-interval', type=nonnegative_float, default=1.0, metavar='S',
                    help='also close the chunk in progress every S seconds (default 1; 0: never)')
    ap.add_argument('--qos-reliability', choices=('match', 'reliable', 'best_effort'),
                    default='match', help='subscription reliability (default: match the '
                    'publishers: best_effort if any publisher is)')
    ap.add_argument('--qos-durability', choices=('match', 'volatile', 'transient_local'),
                    default='match', help='subscription durability (default: match the '
                    'publishers: transient_local if all are)')
    ap.add_argument('--qos-depth', type=at_most(positive_int, MAX_DEPTH), default=10000,
                    help='subscription KEEP_LAST depth (default 10000: 0.5 s at 20k msg/s, '
                    'so a stall of the recorder loses nothing; memory is only used while '
                    'messages wait)')
    ap.add_argument('--start-paused', action='store_true',
                    help='subscribe but write nothing until SIGUSR1 or the ~/resume service')
    ap.add_argument('--use-sim-time', action='store_true',
                    help='log_time from /clock (the use_sim_time parameter)')
    ap.add_argument('--discovery-interval', type=nonnegative_float, default=0.25,
                    metavar='S', help=argparse.SUPPRESS)
    return ap


def main(args: list[str] | None = None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    ours, ros_args = split_ros_args(argv)
    ap = build_parser()
    opts = ap.parse_args(ours)
    if not (opts.topics or opts.all or opts.regex):
        ap.error('name topics, or give --all or --regex')
    if opts.regex:
        try:
            re.compile(opts.regex)
        except re.error as exc:
            ap.error(f'--regex {opts.regex!r}: {exc}')
    output = opts.output or datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    try:
        writer = BagWriter(output, compression=opts.compression, chunk_size=opts.chunk_size,
                           max_bytes=opts.max_size,
                           max_duration_ns=int(opts.max_duration * 1e9))
    except (BagError, OSError) as exc:
        print(f'bldc_bag record: error: {exc}', file=sys.stderr)
        return 2
    if opts.use_sim_time:
        ros_args = (ros_args or ['--ros-args']) + ['-p', 'use_sim_time:=true']
    stop = {'now': False}

    def on_stop(signum, frame):
        stop['now'] = True

    rclpy.init(args=['bldc_bag_recorder'] + ros_args,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        signal.signal(signal.SIGINT, on_stop)
        signal.signal(signal.SIGTERM, on_stop)
        node = RecorderNode(writer, topics=opts.topics, regex=opts.regex,
                            record_all=opts.all, reliability=opts.qos_reliability,
                            durability=opts.qos_durability, depth=opts.qos_depth,
                            start_paused=opts.start_paused, flush_interval=opts.flush_interval,
                            discovery_interval=opts.discovery_interval or 0.25)
        recorder = node
        signal.signal(signal.SIGUSR1, lambda signum, frame: recorder.resume())
        # The executor only serves the services and parameters; messages are taken by
        # node.run() from its own wait set (rclpy 7.1's EventsExecutor fails with a
        # SystemError on raw subscriptions whose callback takes the message info, and the
        # SingleThreadedExecutor manages about 3k messages/s).
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        print(f'recording to {writer.path}' + (' (paused)' if opts.start_paused else ''),
              file=sys.stderr, flush=True)
        node.run(executor, lambda: stop['now'])
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            report = node.loss_report()
            writer.custom_data[LOSS_KEY] = _yaml(report)
            writer.custom_data[LOSSLESS_KEY] = str(
                all(r['lost'] == 0 for r in report.values())).lower()
        writer.close()
        total = sum(t.count for t in writer.topics.values())
        print(f'wrote {total} messages on {len(writer.topics)} topics to {writer.path}',
              file=sys.stderr, flush=True)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def _yaml(data: Any) -> str:
    import yaml
    return yaml.safe_dump(data, default_flow_style=True, sort_keys=True).strip()


if __name__ == '__main__':
    sys.exit(main())
