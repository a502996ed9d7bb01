"""Recorder node: subscribes raw (CDR bytes as received, no re-serialisation) to a chosen set
of topics and writes them to a rosbag2 MCAP bag (bldc_sim_pkg.bag).

Topics: explicit names, a regex (`--regex`) or all (`--all`); types come from the graph, which
is polled so topics that appear later are picked up. log_time = receive time on this node's
clock (sim time with use_sim_time), publish_time = the publisher's source timestamp.
SIGINT and SIGTERM finish the bag (summary, metadata.yaml); SIGUSR1 or the `~/resume`
std_srvs/Trigger service starts a recording begun with `--start-paused` (`~/pause` pauses).
Loss: the rmw publication sequence number of each message; a gap is counted as lost.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import re
import signal
import sys
import time
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from ..argtypes import (
    OneLineParser,
    nonnegative_float,
    positive_float,
    positive_int,
    split_ros_args,
)
from ..bag import BagError, BagWriter
from ..bag.qos import INFINITE, default_qos
from ..bag.reader import LOSS_KEY, LOSSLESS_KEY

HIDDEN = ('/rosout', '/parameter_events')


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
    def __init__(self, writer: BagWriter, *, topics: list[str], regex: str | None,
                 record_all: bool, reliability: str, durability: str, depth: int,
                 start_paused: bool, flush_interval: float, discovery_interval: float = 0.25):
        super().__init__('bldc_bag_recorder')
        self.writer = writer
        self.wanted = set(topics)
        self.regex = re.compile(regex) if regex else None
        self.record_all = record_all
        self.reliability = reliability
        self.durability = durability
        self.depth = depth
        self.paused = start_paused
        self.stats: dict[str, TopicStats] = {}
        self._subs: dict[str, Any] = {}
        self._sim_time = self.get_parameter('use_sim_time').value
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_timer(discovery_interval, self.discover)
        if flush_interval > 0:
            self.create_timer(flush_interval, self.writer.flush)
        self.discover()

    # -- control ----------------------------------------------------------------------------
    def resume(self) -> None:
        if self.paused:
            for stats in self.stats.values():
                stats.last_seq = None
            self.paused = False
            self.get_logger().info('recording resumed')

    def _on_resume(self, request, response):
        self.resume()
        response.success, response.message = True, 'recording'
        return response

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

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
            self._subs[name] = self.create_subscription(
                cls, name, self._callback(name, stats), qos, raw=True)
            self.get_logger().info(f'subscribed to {name} ({msgtype})')

    def _callback(self, name: str, stats: TopicStats):
        write = self.writer.write
        clock = self.get_clock()
        sim = self._sim_time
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
            log_time = clock.now().nanoseconds if sim else now_ns()
            write(name, data, log_time, info.get('source_timestamp') or log_time, seq or 0)

        return on_message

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
    ap.add_argument('--max-duration', type=positive_float, default=0.0, metavar='S',
                    help='start a new .mcap file every S seconds of log time')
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
    ap.add_argument('--qos-depth', type=positive_int, default=1000,
                    help='subscription KEEP_LAST depth (default 1000)')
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
        signal.signal(signal.SIGUSR1, lambda signum, frame: node.resume())
        # SingleThreadedExecutor: rclpy 7.1's EventsExecutor fails (SystemError) on raw
        # subscriptions whose callback takes the message info.
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        print(f'recording to {writer.path}' + (' (paused)' if opts.start_paused else ''),
              file=sys.stderr, flush=True)
        never = rclpy.task.Future()
        while not stop['now'] and rclpy.ok():
            executor.spin_until_future_complete(never, timeout_sec=0.1)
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
