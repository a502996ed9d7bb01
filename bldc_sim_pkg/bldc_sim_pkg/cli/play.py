"""bldc_bag play: publish a bag's messages with the player node
(bldc_sim_pkg.nodes.player_node), under the flags of Jazzy's `ros2 bag play` where they apply.

SIGINT and SIGTERM stop it; SIGUSR1 or the `~/resume` service starts a replay begun with
`--start-paused`. ROS arguments go after `--ros-args`.

A bag is played only if it is complete and every CRC checks out (the checks read the whole
bag first; `bldc_bag check` says what is wrong with one that is refused). A bag whose log times
span more than `--max-span` seconds (a day by default: a damaged log time can make a bag years
long) is refused, and a gap of more than GAP_WARN_S seconds between two messages is said on
stderr before it is waited.

Delivery (bldc_sim_pkg.nodes.player_node): a reliable topic's publisher keeps every message
until every subscriber acknowledged it; where a subscriber falls too far behind the player
waits for it, at most `--ack-timeout` seconds a message and at the end, and names each topic
whose messages it could not deliver, or could not confirm, with their count on stderr.
Best-effort topics, and a subscriber's own queue (played faster than recorded), cannot be
confirmed: that is said once.
"""

from __future__ import annotations

import signal
import sys
import time

from bldc_commutator_pkg.command_line import check_params_files
from bldc_commutator_pkg.yaml_input import InputError

from ..argtypes import (
    OneLineParser,
    at_most,
    nonnegative_float,
    positive_float,
    positive_int,
    remap,
    split_ros_args,
    user_error,
)
from ..bag import BagError, open_bag
from .options import MAX_QOS_DEPTH

PROG = 'bldc_bag play'
MAX_CLOCK_HZ = 10_000.0     # /clock faster than this would leave no time for the messages
ACK_TIMEOUT_S = 5.0         # s: the default --ack-timeout (player_node.ACK_TIMEOUT_S)
MAX_ACK_TIMEOUT_S = 3600.0  # s: an hour
MAX_SPAN_S = 86_400.0       # s of bag time: the default --max-span (a day)


def build_parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description='Publish the messages of a bag. The bag is '
                       'read through once first: one that is cut short or fails a CRC check is '
                       'refused (bldc_bag check gives the details).')
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('-r', '--rate', type=positive_float, default=1.0,
                    help='playback speed factor (default 1)')
    ap.add_argument('-l', '--loop', action='store_true', help='play again from the start')
    ap.add_argument('--start-offset', type=nonnegative_float, default=0.0, metavar='S',
                    help='skip the first S seconds of the bag')
    ap.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    ap.add_argument('-m', '--remap', type=remap, nargs='+', action='extend', default=[],
                    metavar='OLD:=NEW', help='publish topic OLD on NEW (several, or repeated)')
    ap.add_argument('--clock', type=at_most(positive_float, MAX_CLOCK_HZ), nargs='?',
                    const=100.0, default=0.0, metavar='HZ',
                    help='publish /clock from the bag time at HZ (default 100, at most '
                    f'{MAX_CLOCK_HZ:g})')
    ap.add_argument('-p', '--start-paused', action='store_true',
                    help='wait for SIGUSR1 or the ~/resume service before playing')
    ap.add_argument('-d', '--delay', type=nonnegative_float, default=0.0, metavar='S',
                    help='wait S seconds after creating the publishers')
    ap.add_argument('--wait-for-subscribers', action='store_true',
                    help='start only once every topic has a subscriber')
    ap.add_argument('--max-span', type=nonnegative_float, default=MAX_SPAN_S, metavar='S',
                    help='refuse a bag whose log times span more than S seconds of bag time '
                    f'(default {MAX_SPAN_S:g}: a day; 0: no limit), as a damaged log time would '
                    'make the replay wait for years')
    ap.add_argument('--qos-depth', type=at_most(positive_int, MAX_QOS_DEPTH), default=1000,
                    metavar='N',
                    help='KEEP_LAST depth of the best-effort topics\' publishers (default 1000, '
                    f'at most {MAX_QOS_DEPTH}); reliable topics keep every message until it is '
                    'acknowledged')
    ap.add_argument('--ack-timeout', type=at_most(nonnegative_float, MAX_ACK_TIMEOUT_S),
                    default=ACK_TIMEOUT_S, metavar='S',
                    help='on a reliable topic, wait at most S seconds a message for a '
                    'subscriber that is too far behind in acknowledging, and S seconds at the '
                    f'end (default {ACK_TIMEOUT_S:g}; 0: do not wait); what could not be '
                    'delivered or confirmed is counted on stderr')
    return ap


def _span(seconds: float) -> str:
    if seconds < 2 * 86_400:
        return f'{seconds:.6g} s'
    if seconds < 2 * 365.25 * 86_400:
        return f'{seconds:.6g} s (about {seconds / 86_400:.0f} days)'
    return f'{seconds:.6g} s (about {seconds / (365.25 * 86_400):.0f} years)'


def main(args: list[str] | None = None) -> int:
    ours, ros_args = split_ros_args(sys.argv[1:] if args is None else list(args))
    opts = build_parser().parse_args(ours)                 # exits 2 on a bad flag
    try:
        bag = open_bag(opts.bag)
        bag.require_complete()
        info = bag.info()
        duration = info.duration / 1e9
        if opts.max_span and duration > opts.max_span:
            raise BagError(f'{opts.bag}: its log times span {_span(duration)} of bag time '
                           f'({info.start} to {info.end} ns), more than --max-span '
                           f'{opts.max_span:g} s (a damaged log time?); --max-span 0 plays it '
                           'anyway')
        if opts.start_offset > duration:
            raise BagError(f'--start-offset {opts.start_offset:g} s is past the end of '
                           f'{opts.bag} (it lasts {duration:.6f} s)')
        check_params_files(ros_args)            # before rcl, which would wait on a FIFO
    except (BagError, InputError) as exc:
        return user_error(PROG, exc)
    # rclpy only now: a bad flag or bag above is refused without starting ROS.
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from bldc_commutator_pkg.node.discovery import keep_discovery_local

    from ..nodes.player_node import PlayerNode, play, wait_until
    keep_discovery_local(PROG)
    rclpy.init(args=['bldc_bag_player'] + ros_args,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = PlayerNode(bag, topics=opts.topics, remaps=dict(opts.remap),
                          depth=opts.qos_depth, clock_hz=opts.clock,
                          start_paused=opts.start_paused, ack_timeout=opts.ack_timeout)
        player = node

        def on_stop(signum, frame):
            player.stop = True

        signal.signal(signal.SIGINT, on_stop)
        signal.signal(signal.SIGTERM, on_stop)
        signal.signal(signal.SIGUSR1, lambda signum, frame: setattr(player, 'paused', False))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if opts.wait_for_subscribers:
            node.wait_for_subscribers(executor)
        wait_until(node, executor, time.monotonic() + opts.delay)
        count = play(node, executor, rate=opts.rate, loop=opts.loop,
                     start_offset=opts.start_offset, clock_hz=opts.clock)
        node.wait_acked()
        lost = node.report_delivery()
        print(f'published {count - lost} messages' + (f' ({lost} lost)' if lost else ''),
              file=sys.stderr, flush=True)
    except BagError as exc:
        return user_error(PROG, exc)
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
