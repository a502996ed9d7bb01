"""Player node: publishes a bag's messages on their topics, with their recorded types and
QoS, paced by log_time (scaled by `--rate`).

`--clock HZ` also publishes /clock (rosgraph_msgs/Clock) with the bag time, so use_sim_time
nodes follow the replay. `--start-paused` waits for SIGUSR1 or the `~/resume`
std_srvs/Trigger service (`~/pause` pauses again). SIGINT and SIGTERM stop it.
"""

from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from ..argtypes import (
    OneLineParser,
    at_most,
    nonnegative_float,
    positive_float,
    positive_int,
    remap,
    split_ros_args,
)
from ..bag import BagError, open_bag
from ..bag.reader import Bag
from .recorder_node import MAX_DEPTH, message_class

ACK_TIMEOUT_S = 5.0        # s: how long the player waits for its readers to take the last messages
MAX_CLOCK_HZ = 10_000.0     # /clock faster than this would leave no time for the messages


class PlayerNode(Node):
    def __init__(self, bag: Bag, *, topics: list[str] | None, remaps: dict[str, str],
                 depth: int, clock_hz: float, start_paused: bool) -> None:
        super().__init__('bldc_bag_player')
        self.bag = bag
        self.paused = start_paused
        self.stop = False
        self.publishers_by_topic = {}
        known = bag.topics
        chosen = topics or list(known)
        for name in chosen:
            if name not in known:
                raise BagError(f'{bag.path}: no topic {name} (topics: {", ".join(known)})')
        for name in chosen:
            info = known[name]
            try:
                cls = message_class(info.type)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f'{name}: type {info.type} not installed, skipped')
                continue
            offered = info.offered_qos[0] if info.offered_qos else {}
            reliability = 'best_effort' if offered.get('reliability') == 'best_effort' \
                else 'reliable'
            durability = 'transient_local' if offered.get('durability') == 'transient_local' \
                else 'volatile'
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                             reliability=ReliabilityPolicy[reliability.upper()],
                             durability=DurabilityPolicy[durability.upper()])
            self.publishers_by_topic[name] = self.create_publisher(
                cls, remaps.get(name, name), qos)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)

    def _on_resume(self, request, response):
        self.paused = False
        response.success, response.message = True, 'playing'
        return response

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

    def publish_clock(self, bag_ns: int | float) -> None:
        if self.clock_pub is None:
            return
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 10**9)
        self.clock_pub.publish(msg)


def _wait(node: PlayerNode, executor, until: float) -> None:
    """Sleep until monotonic time `until`, serving the node's services meanwhile."""
    while not node.stop:
        remaining = until - time.monotonic()
        if remaining <= 0:
            return
        if remaining > 0.003:
            executor.spin_once(timeout_sec=min(remaining - 0.002, 0.05))
        elif remaining > 0.0005:
            time.sleep(remaining - 0.0004)


def play(node: PlayerNode, executor, *, rate: float, loop: bool, start_offset: float,
         clock_hz: float) -> int:
    """Publish every chosen message at its scaled log time; the number published."""
    count = 0
    info = node.bag.info()
    start = info.start + int(start_offset * 1e9)
    topics = list(node.publishers_by_topic)
    while not node.stop:
        wall0 = time.monotonic()
        paused_for = 0.0
        next_clock = wall0
        for msg in node.bag.messages(topics=topics, start_time=start):
            target = (msg.log_time - start) / 1e9 / rate
            while not node.stop:
                if node.paused:
                    t_pause = time.monotonic()
                    while node.paused and not node.stop:
                        executor.spin_once(timeout_sec=0.05)
                    paused_for += time.monotonic() - t_pause
                    continue
                due = wall0 + paused_for + target
                if node.clock_pub is not None and next_clock <= due:
                    _wait(node, executor, next_clock)
                    if node.paused:
                        continue
                    elapsed = time.monotonic() - wall0 - paused_for
                    node.publish_clock(start + elapsed * rate * 1e9)
                    next_clock += 1.0 / clock_hz
                    continue
                _wait(node, executor, due)
                if not node.paused:
                    break
            if node.stop:
                break
            node.publishers_by_topic[msg.topic].publish(msg.data)
            count += 1
        if not loop:
            break
    return count


def build_parser(prog: str = 'bldc_bag play') -> OneLineParser:
    ap = OneLineParser(prog=prog, description='Publish the messages of a bag.')
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('-r', '--rate', type=positive_float, default=1.0,
                    help='playback speed factor (default 1)')
    ap.add_argument('-l', '--loop', action='store_true', help='play again from the start')
    ap.add_argument('--start-offset', type=nonnegative_float, default=0.0, metavar='S',
                    help='skip the first S seconds of the bag')
    ap.add_argument('--topics', nargs='+', help='play only these topics')
    ap.add_argument('--remap', type=remap, action='append', default=[], metavar='OLD:=NEW',
                    help='publish topic OLD on NEW (repeatable)')
    ap.add_argument('--clock', type=at_most(positive_float, MAX_CLOCK_HZ), nargs='?',
                    const=100.0, default=0.0, metavar='HZ',
                    help='publish /clock from the bag time at HZ (default 100, at most '
                    f'{MAX_CLOCK_HZ:g})')
    ap.add_argument('--start-paused', action='store_true',
                    help='wait for SIGUSR1 or the ~/resume service before playing')
    ap.add_argument('--delay', type=nonnegative_float, default=0.0, metavar='S',
                    help='wait S seconds after creating the publishers')
    ap.add_argument('--wait-for-subscribers', action='store_true',
                    help='start only once every topic has a subscriber')
    ap.add_argument('--qos-depth', type=at_most(positive_int, MAX_DEPTH), default=1000,
                    help=f'publisher KEEP_LAST depth (default 1000, at most {MAX_DEPTH})')
    return ap


def main(args: list[str] | None = None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    ours, ros_args = split_ros_args(argv)
    opts = build_parser().parse_args(ours)
    try:
        bag = open_bag(opts.bag)
        bag.require_complete()
        duration = bag.info().duration / 1e9
        if opts.start_offset > duration:
            raise BagError(f'--start-offset {opts.start_offset:g} s is past the end of '
                           f'{opts.bag} (it lasts {duration:.6f} s)')
    except BagError as exc:
        print(f'bldc_bag play: error: {exc}', file=sys.stderr)
        return 2
    rclpy.init(args=['bldc_bag_player'] + ros_args,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = PlayerNode(bag, topics=opts.topics, remaps=dict(opts.remap),
                          depth=opts.qos_depth, clock_hz=opts.clock,
                          start_paused=opts.start_paused)

        def on_stop(signum, frame):
            node.stop = True

        signal.signal(signal.SIGINT, on_stop)
        signal.signal(signal.SIGTERM, on_stop)
        signal.signal(signal.SIGUSR1, lambda signum, frame: setattr(node, 'paused', False))
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        if opts.wait_for_subscribers:
            while not node.stop and not all(
                    p.get_subscription_count() > 0 for p in node.publishers_by_topic.values()):
                executor.spin_once(timeout_sec=0.02)
        _wait(node, executor, time.monotonic() + opts.delay)
        count = play(node, executor, rate=opts.rate, loop=opts.loop,
                     start_offset=opts.start_offset, clock_hz=opts.clock)
        # A reliable writer destroyed at once may take its last messages with it: wait until
        # the readers have acknowledged them (bounded).
        for publisher in node.publishers_by_topic.values():
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        print(f'published {count} messages', file=sys.stderr, flush=True)
    except BagError as exc:
        print(f'bldc_bag play: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
