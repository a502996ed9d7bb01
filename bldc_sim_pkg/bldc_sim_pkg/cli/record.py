"""bldc_bag record: record topics into a rosbag2 MCAP bag with the recorder node
(bldc_sim_pkg.nodes.recorder_node), under the flags of Jazzy's `ros2 bag record` where they
apply, plus our own (chunking, QoS, discovery).

It says on stderr, in one line, when it is recording: its topics subscribed and matched
(with -a or -e: once it has subscribed what discovery shows), or, if that takes more than a
second (discovery of the nodes already running can take up to 3 s), what it waits for.
SIGINT and SIGTERM finish the bag (summary, metadata.yaml, loss counts); SIGUSR1 or the
`~/resume` service starts a recording begun with `--start-paused`. ROS arguments go after
`--ros-args`.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys

from ..argtypes import (
    OneLineParser,
    add_deprecated_alias,
    at_most,
    nonnegative_float,
    nonnegative_int,
    positive_int,
    split_ros_args,
    user_error,
    warn_deprecated,
)
from ..bag import BagError, BagWriter
from .options import MAX_QOS_DEPTH, add_output, default_bag_dir

PROG = 'bldc_bag record'
MAX_BAG_DURATION = 1e9       # s: the split duration in integer nanoseconds stays inside int64
CHUNK_SIZE = 1 << 20         # bytes: a SIGKILL loses at most the chunk in progress
# ros2 bag's mcap storage presets -> (chunk compression, default chunk size). The mcap writer
# here has one zstd level, so zstd_small gets rosbag2's 4 MiB chunks (more to compress at once)
# but not its slowest level; fastwrite stays chunked, as a killed recording's chunks are what
# `bldc_bag reindex` recovers.
STORAGE_PRESETS = {'none': ('none', CHUNK_SIZE), 'fastwrite': ('none', CHUNK_SIZE),
                   'zstd_fast': ('zstd', CHUNK_SIZE), 'zstd_small': ('zstd', 4 << 20)}
OLD_COMPRESSION = {'none': 'none', 'zstd': 'zstd_fast'}    # --compression -> its preset
ROSBAG2_COMPRESSION = ("rosbag2's file and message compression needs rosbag2 to read the bag "
                       'back; use --storage-preset-profile zstd_fast (zstd MCAP chunks, which '
                       'every MCAP reader reads)')


def build_parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description='Record topics into a rosbag2 MCAP bag.')
    ap.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                    help='topic names to record')
    # `bldc_bag record T1 T2`: the form before --topics, as in ros2 bag (deprecated there too).
    ap.add_argument('topics_positional', nargs='*', default=[], help=argparse.SUPPRESS)
    ap.add_argument('-a', '--all', action='store_true',
                    help='record every topic (but /rosout and /parameter_events)')
    ap.add_argument('-e', '--regex', help='record the topics matching this regular expression')
    ap.add_argument('-x', '--exclude-regex', metavar='REGEX',
                    help='record no topic matching this regular expression, whatever else '
                         'selects it (with --all or --regex)')
    add_output(ap, 'bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS); an existing '
               'one is refused')
    ap.add_argument('-b', '--max-bag-size', type=nonnegative_int, default=0, metavar='BYTES',
                    help='start a new .mcap file when the current one reaches BYTES (default 0: '
                         'never)')
    add_deprecated_alias(ap, '--max-size', dest='max_bag_size', instead='-b/--max-bag-size',
                         type=nonnegative_int, metavar='BYTES')
    max_duration = at_most(nonnegative_float, MAX_BAG_DURATION)
    ap.add_argument('-d', '--max-bag-duration', type=max_duration, default=0.0, metavar='S',
                    help='start a new .mcap file every S seconds of log time (default 0: never)')
    add_deprecated_alias(ap, '--max-duration', dest='max_bag_duration',
                         instead='-d/--max-bag-duration', type=max_duration, metavar='S')
    ap.add_argument('--storage-preset-profile', choices=tuple(STORAGE_PRESETS), default=None,
                    help='MCAP chunk compression, as ros2 bag\'s mcap presets: none (default) and '
                         'fastwrite: none; zstd_fast: zstd; zstd_small: zstd in 4 MiB chunks')
    add_deprecated_alias(ap, '--compression', dest='compression',
                         instead='--storage-preset-profile zstd_fast (or none)',
                         choices=tuple(OLD_COMPRESSION))
    ap.add_argument('--compression-mode', choices=('none', 'file', 'message'), default='none',
                    help='ros2 bag\'s: only none (file and message compression would need '
                         'rosbag2 to read the bag back; --storage-preset-profile compresses)')
    ap.add_argument('--compression-format', choices=('zstd',), default=None,
                    help='ros2 bag\'s, for --compression-mode file or message: refused likewise')
    ap.add_argument('--chunk-size', type=positive_int, default=None, metavar='BYTES',
                    help='MCAP chunk size (default 1 MiB, 4 MiB with zstd_small): a SIGKILL loses '
                         'at most one chunk')
    ap.add_argument('--flush-interval', type=nonnegative_float, default=1.0, metavar='S',
                    help='also close the chunk in progress every S seconds (default 1; 0: never)')
    ap.add_argument('--qos-reliability', choices=('match', 'reliable', 'best_effort'),
                    default='match', help='subscription reliability (default: match the '
                    'publishers: best_effort if any publisher is)')
    ap.add_argument('--qos-durability', choices=('match', 'volatile', 'transient_local'),
                    default='match', help='subscription durability (default: match the '
                    'publishers: transient_local if all are)')
    ap.add_argument('--qos-depth', type=at_most(positive_int, MAX_QOS_DEPTH), default=10000,
                    metavar='N', help='subscription KEEP_LAST depth (default 10000: 0.5 s at 20k '
                    'msg/s, so a stall of the recorder loses nothing; memory is only used while '
                    'messages wait)')
    ap.add_argument('--start-paused', action='store_true',
                    help='subscribe but write nothing until SIGUSR1 or the ~/resume service')
    ap.add_argument('--use-sim-time', action='store_true',
                    help='log_time from /clock (the use_sim_time parameter)')
    ap.add_argument('--discovery-interval', type=nonnegative_float, default=0.25,
                    metavar='S', help=argparse.SUPPRESS)
    return ap


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The options, checked together; `topics` and `storage_preset_profile` resolved."""
    ap = build_parser()
    opts = ap.parse_args(argv)
    if opts.topics_positional:
        if opts.topics:
            ap.error('name the topics after --topics only (positional topics are its old form)')
        warn_deprecated(PROG, 'naming topics without --topics', '--topics TOPIC [TOPIC ...]')
        opts.topics = opts.topics_positional
    if not (opts.topics or opts.all or opts.regex):
        ap.error('name topics with --topics, or give --all or --regex')
    for topic in opts.topics:
        problem = topic_name_problem(topic)
        if problem:
            ap.error(f'argument --topics: {topic!r} is not a topic name ({problem})')
    for flag, pattern in (('-e/--regex', opts.regex), ('-x/--exclude-regex', opts.exclude_regex)):
        try:
            if pattern:
                re.compile(pattern)
        except re.error as exc:
            ap.error(f'argument {flag}: {pattern!r} is not a regular expression ({exc})')
    if opts.exclude_regex and not (opts.all or opts.regex):
        ap.error('argument -x/--exclude-regex: needs --all or --regex (as in ros2 bag): '
                 'topics named with --topics are recorded as named')
    if opts.compression_mode != 'none':
        ap.error(f'argument --compression-mode: {opts.compression_mode}: {ROSBAG2_COMPRESSION}')
    if opts.compression_format:
        ap.error(f'argument --compression-format: {opts.compression_format}: ros2 bag takes it '
                 f'with --compression-mode file or message only, and {ROSBAG2_COMPRESSION}')
    old = getattr(opts, 'compression', None)
    if old is not None:
        if opts.storage_preset_profile is not None:
            ap.error('give --storage-preset-profile alone (--compression is its old form)')
        opts.storage_preset_profile = OLD_COMPRESSION[old]
    opts.storage_preset_profile = opts.storage_preset_profile or 'none'
    return opts


def topic_name_problem(name: str) -> str:
    """What is wrong with a topic name as ROS resolves it ('' if nothing)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    try:
        validate_full_topic_name(expand_topic_name(name, 'bldc_bag_recorder', '/'))
    except (ValueError, InvalidTopicNameException) as exc:
        text = str(exc).splitlines()[0]
        return text.split(' is invalid: ', 1)[-1].split(', at /', 1)[0].rstrip(':')
    return ''


def main(args: list[str] | None = None) -> int:
    ours, ros_args = split_ros_args(sys.argv[1:] if args is None else list(args))
    opts = parse_args(ours)                                   # exits 2 on a bad flag
    from bldc_commutator_pkg.node.rcl_access import internals_missing  # rclpy: now
    missing = internals_missing(PROG)
    if missing is not None:
        print(f'{PROG}: error: {missing}', file=sys.stderr)
        return 1
    compression, chunk_size = STORAGE_PRESETS[opts.storage_preset_profile]
    try:
        writer = BagWriter(opts.output or default_bag_dir(), compression=compression,
                           chunk_size=opts.chunk_size or chunk_size,
                           max_bytes=opts.max_bag_size,
                           max_duration_ns=int(opts.max_bag_duration * 1e9))
    except (BagError, OSError) as exc:
        return user_error(PROG, exc)
    if opts.use_sim_time:
        ros_args = (ros_args or ['--ros-args']) + ['-p', 'use_sim_time:=true']
    # rclpy only now: a bad flag above is refused without starting ROS.
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from bldc_commutator_pkg.node.discovery import keep_discovery_local

    from ..nodes.recorder_node import RecorderNode
    stop = {'now': False}

    def on_stop(signum, frame):
        stop['now'] = True

    keep_discovery_local('bldc_bag record')
    rclpy.init(args=['bldc_bag_recorder'] + ros_args,
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        signal.signal(signal.SIGINT, on_stop)
        signal.signal(signal.SIGTERM, on_stop)
        node = RecorderNode(writer, topics=opts.topics, regex=opts.regex,
                            record_all=opts.all, exclude=opts.exclude_regex,
                            reliability=opts.qos_reliability, durability=opts.qos_durability,
                            depth=opts.qos_depth, start_paused=opts.start_paused,
                            flush_interval=opts.flush_interval,
                            discovery_interval=opts.discovery_interval or 0.25,
                            say=lambda line: print(line, file=sys.stderr, flush=True))
        recorder = node
        signal.signal(signal.SIGUSR1, lambda signum, frame: recorder.resume())
        # The executor only serves the services and parameters; messages are taken by
        # node.run() from its own wait set (rclpy 7.1's EventsExecutor fails with a
        # SystemError on raw subscriptions whose callback takes the message info, and the
        # SingleThreadedExecutor manages about 3k messages/s).
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.run(executor, lambda: stop['now'])
    except KeyboardInterrupt:
        pass
    finally:
        if node is not None:
            if not node.recording:
                print(f'bldc_bag record: stopped before its topics were matched: '
                      f'{node.waiting_for()}', file=sys.stderr, flush=True)
            node.write_loss_report()
        writer.close()
        total = sum(t.count for t in writer.topics.values())
        print(f'wrote {total} messages on {len(writer.topics)} topics to {writer.path}',
              file=sys.stderr, flush=True)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
