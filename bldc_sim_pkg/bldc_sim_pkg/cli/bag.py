"""bldc_bag: record, play, inspect, export, check and repair rosbag2 MCAP bags, in the shape
of `ros2 bag`.

  bldc_bag record (--topics T [T ...] | -a | -e RE) [-o DIR] [...]   record into a new bag
  bldc_bag play BAG [-r RATE] [-l] [...]                             publish a bag's messages
  bldc_bag info BAG                                  topics, counts, duration, loss, runs
  bldc_bag export BAG TOPIC [-o FILE.csv]            one topic to CSV
  bldc_bag check BAG [--partial-ok]                  validate every record, the counts and
                                                     that each run is recorded whole
  bldc_bag reindex BAG                               repair a cut-short or damaged bag
  bldc_bag replay BAG [-p NAME:=VALUE ...] [--node]  a fresh commutator answers the recorded
                                                     stops: identical to the recorded gates?

`bldc_bag COMMAND --help` lists a command's flags. Every user mistake, and every damaged bag a
command cannot use, is one line on stderr and exit code 2. Every command checks the CRCs of
what it reads; `check` says where a bag is damaged. `record` and `play` take ROS arguments
after `--ros-args`.
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import sys
from pathlib import Path
from typing import TextIO

from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.wire import TELEMETRY_TOPIC, TELEMETRY_TYPE, WireError

from ..argtypes import OneLineParser
from ..bag import BagError, open_bag, reindex_bag
from ..bag.drive_runs import DriveRun
from ..bag.errors import one_line
from ..bag.metadata import BagLoss, bag_loss
from ..bag.reader import Bag, BagInfo, check, count_problems, drive_problems
from .options import add_output

COMMANDS = ('record', 'play', 'info', 'export', 'check', 'reindex', 'replay')


def _fail(command: str, message: str) -> int:
    print(f'bldc_bag {command}: error: {one_line(message)}', file=sys.stderr)
    return 2


def _stamp(ns: int) -> str:
    return datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.UTC).strftime(
        '%Y-%m-%d %H:%M:%S.%f UTC') + f' ({ns / 1e9:.9f})'


UNKNOWN_WHY = ('the sequence numbers that show a gap are per publisher, and the message info '
               'does not say which publisher sent a message')


def _publishers(n: int) -> str:
    return f'{n} publishers' if n > 1 else 'several publishers'


def _unknown_loss(recorded: BagLoss, limit: int = 5) -> str:
    """'/diagnostics (2 publishers), ...': the topics whose loss the recorder could not
    count."""
    items = sorted(recorded.unknown.items())
    text = ', '.join(f'{t} ({_publishers(n)})' for t, n in items[:limit])
    return text + (f' and {len(items) - limit} more' if len(items) > limit else '')


def format_info(info: BagInfo, drives: list[DriveRun] | None = None,
                drive_problems: list[str] | None = None) -> str:
    """What `bldc_bag info` prints: the files, the verdicts (complete: the files sound and
    each drive's run recorded from its first stop to its end; lossless), each drive's run and
    the topics."""
    drives = drives or []
    partial = [p for d in drives for p in d.partial()]
    if info.complete and partial:
        complete = f'no (a part of its run: {"; ".join(partial)})'
    elif info.complete:
        complete = 'yes'
    else:
        complete = 'no (run bldc_bag reindex)'
    lines = [
        f'Bag:          {info.path}',
        f'Files:        {", ".join(s.path.name for s in info.files)}',
        f'Size:         {info.size} bytes ({info.size / 2**20:.2f} MiB)',
        'Storage:      mcap (profile ros2)',
        f'Compression:  {info.compression}',
        f'Duration:     {info.duration / 1e9:.6f} s',
        f'Start:        {_stamp(info.start)}' if info.message_count else 'Start:        -',
        f'End:          {_stamp(info.end)}' if info.message_count else 'End:          -',
        f'Messages:     {info.message_count}',
        f'Complete:     {complete}',
    ]
    recorded = info.recorded
    unknown = _unknown_loss(recorded)
    miscounted = count_problems(info)
    if info.lossless is not False and miscounted:
        lines.append(f'Lossless:     unknown (the files do not hold what the recorder received: '
                     f'{miscounted[0]}' + (f'; and {len(miscounted) - 1} more topics'
                                           if len(miscounted) > 1 else '') + ')')
    elif info.lossless is None:
        lines.append('Lossless:     unknown (' + (
            f'no topic could be counted: loss unknown on {unknown}' if recorded.unknown
            else 'no recorder loss counts in metadata.yaml') + ')')
    elif info.lossless:
        lines.append('Lossless:     yes' + (
            f' ({len(recorded.counted)} of {len(recorded.loss or {})} topics counted; loss '
            f'unknown on {unknown})' if recorded.unknown else ''))
    else:
        why = [f'{recorded.lost} lost while recording'] if recorded.lost else []
        if recorded.dropped:
            why.append(f'{recorded.dropped_total} dropped from damaged parts by bldc_bag '
                       'reindex')
        if recorded.unknown:
            why.append(f'loss unknown on {unknown}')
        lines.append(f'Lossless:     no ({"; ".join(why) or "metadata.yaml says so"})')
    for drive in drives:
        lines.append(f'Run:          {drive.summary()}')
    for problem in drive_problems or []:
        lines.append(f'Run:          {problem}')
    lines.append('Topics:')
    width = max((len(n) for n in info.topics), default=0)
    for name, topic in info.topics.items():
        loss = ''
        if info.loss and name in info.loss:
            entry = info.loss[name]
            if name in recorded.unknown:
                loss = (f' | received {entry.get("received")}, loss unknown '
                        f'({_publishers(recorded.unknown[name])})')
            else:
                loss = f' | received {entry.get("received")}, lost {entry.get("lost")}'
        if name in info.dropped:
            loss += f' | dropped {info.dropped[name]}'
        lines.append(f'  {name:<{width}} | {topic.type} | {info.counts.get(name, 0)} msgs'
                     f'{loss}')
    for problem in info.problems:
        lines.append(f'Problem:      {problem}')
    return '\n'.join(lines)


def cmd_info(argv: list[str]) -> int:
    ap = OneLineParser(prog='bldc_bag info',
                       description='Summarise a bag: its files, whether it is complete (the '
                       'files sound, and each drive\'s run recorded from its first stop to its '
                       'end) and lossless, each drive\'s run and the topics. Exit 0 if its files '
                       'are sound; a damaged or cut-short bag is summarised too, from what '
                       'passes its checks, then exit 2 with the first problem (bldc_bag check '
                       'lists them all).')
    ap.add_argument('bag', help='bag directory or .mcap file')
    opts = ap.parse_args(argv)
    bag = open_bag(opts.bag)
    info = bag.info()
    drives, problems = drive_problems(bag, info)
    print(format_info(info, drives, problems), flush=True)
    bag.require_complete()
    return 0


def cmd_check(argv: list[str]) -> int:
    ap = OneLineParser(prog='bldc_bag check',
                       description='Validate a bag as the independent readers (rosbags, mcap) '
                       'read it: every record (CRCs of the chunks, the data section and the '
                       'summary; the summary\'s index against the chunks), metadata.yaml '
                       "against the files, the recorder's counts against the messages (a topic "
                       'that lost messages fails; one whose loss could not be counted, as it '
                       'had several publishers, is named), and each drive\'s run: recorded '
                       'from its first stop to its end, its lock-step topics (hall, gates) with '
                       'one publisher each. Exit 0 if sound, 2 with the problems (where a file '
                       'is damaged, by byte).')
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('--partial-ok', action='store_true',
                    help='accept a recording of a part of a run (started after its first stop, '
                         'or stopped before its end), saying so')
    opts = ap.parse_args(argv)
    found = check(opts.bag, partial_ok=opts.partial_ok)
    bag = open_bag(opts.bag)              # metadata only: check read the files
    recorded = bag_loss(bag.metadata['custom_data']) if bag.metadata is not None else None
    if recorded is not None and recorded.unknown:
        print(f'{opts.bag}: loss not counted on {_unknown_loss(recorded)}: {UNKNOWN_WHY}')
    for note in found.notes:
        print(f'{opts.bag}: {note}')
    if found.problems:
        raise BagError(f'{opts.bag}: ' + '; '.join(found.problems))
    print(f'{opts.bag}: ok')
    return 0


def cmd_reindex(argv: list[str]) -> int:
    ap = OneLineParser(prog='bldc_bag reindex',
                       description='Repair a bag whose recording was cut short (e.g. killed) '
                       'or whose files are damaged: rewrite each such .mcap file from the chunks '
                       'that pass their CRC checks (originals kept as .unfinished, or .damaged); '
                       'damaged chunks are dropped and counted, never rewritten. metadata.yaml '
                       'is rebuilt (the old one kept as metadata.yaml.orig); the recorder\'s loss '
                       'counts are kept, and if messages were dropped the bag is marked no '
                       'longer lossless. A sound bag is left as it is.')
    ap.add_argument('bag', help='bag directory')
    opts = ap.parse_args(argv)
    for line in reindex_bag(opts.bag):
        print(one_line(line))
    return 0


def flatten(msg, prefix: str = '') -> dict[str, object]:
    """Fields of a ROS message as column -> value (nested names joined with '.', sequences
    of numbers joined with spaces)."""
    out: dict[str, object] = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        key = prefix + name
        if hasattr(value, 'get_fields_and_field_types'):
            out.update(flatten(value, key + '.'))
        elif isinstance(value, str | bytes | bool | int | float):
            out[key] = value
        else:
            items = list(value)
            if items and hasattr(items[0], 'get_fields_and_field_types'):
                out[key] = repr(items)
            else:
                out[key] = ' '.join(str(v) for v in items)
    return out


def cmd_export(argv: list[str]) -> int:
    ap = OneLineParser(prog='bldc_bag export',
                       description='Write one topic to CSV: columns log_time, publish_time '
                       '(ns) and the message fields; a telemetry batch (bldc_interfaces/'
                       'Telemetry, or an older recording\'s Float64MultiArray with dim[1] '
                       'label "col1,col2,...") gives one row per sample. The CRCs of the '
                       'whole bag are checked first: a damaged bag is refused (bldc_bag check '
                       'gives the details).')
    ap.add_argument('bag', help='bag directory or .mcap file')
    ap.add_argument('topic', help='topic to export')
    add_output(ap, 'CSV file to create (default: stdout); an existing file is refused',
               metavar='FILE')
    opts = ap.parse_args(argv)
    bag: Bag = open_bag(opts.bag)
    bag.require_complete()
    topics = bag.topics
    if opts.topic not in topics:
        raise BagError(f'{opts.bag}: no topic {opts.topic} (topics: '
                       f'{", ".join(topics) or "none"})')
    from rclpy.serialization import deserialize_message

    from ..nodes.recorder_node import message_class
    try:
        cls = message_class(topics[opts.topic].type)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f'{opts.topic}: type {topics[opts.topic].type} is not installed') \
            from None
    out: TextIO
    if opts.output:
        try:
            out = open(opts.output, 'x', newline='')  # noqa: SIM115
        except FileExistsError:
            raise BagError(f'{opts.output} already exists: refusing to overwrite it') from None
    else:
        out = sys.stdout
    finished = False
    try:
        writer = csv.writer(out)
        header = None
        msgtype = topics[opts.topic].type
        # A Float64MultiArray is telemetry (an older recording's) on a telemetry topic, or if
        # its first message is laid out as a batch; then every message must be one, of the
        # same columns, or its rows would go under another message's header.
        named = opts.topic.rsplit('/', 1)[-1] == TELEMETRY_TOPIC
        batches = msgtype == TELEMETRY_TYPE or (msgtype == legacy.FLOAT64_MULTIARRAY and named)
        maybe = msgtype == legacy.FLOAT64_MULTIARRAY and not named
        columns: tuple[str, ...] | None = None
        for m in bag.messages(topics=[opts.topic]):
            where = f'{opts.bag}: the {opts.topic} message at log time {m.log_time}'
            if batches or maybe:
                try:
                    names, rows = legacy.read_telemetry(msgtype, m.data, opts.topic)
                except (WireError, RecursionError) as exc:
                    if batches:
                        raise BagError(f'{where}: {exc}' if isinstance(exc, WireError)
                                       else f'{where}: nested too deeply') from None
                    maybe = False         # not laid out as telemetry: field by field
                else:
                    batches, maybe = True, False
                    if columns is None:
                        columns = names
                        header = ['log_time', 'publish_time', *columns]
                        writer.writerow(header)
                    elif names != columns:
                        raise BagError(f'{where}: its batch has the columns '
                                       f'{",".join(names)[:80]}, the first one '
                                       f'{",".join(columns)[:80]}: not one table')
                    for row in rows.tolist():
                        writer.writerow([m.log_time, m.publish_time, *(repr(v) for v in row)])
                    continue
            try:
                fields = flatten(deserialize_message(m.data, cls))
            except Exception as exc:  # noqa: BLE001 (rclpy raises several kinds on bad CDR)
                raise BagError(f'{opts.bag}: the {opts.topic} message at log time {m.log_time} '
                               f'is not a {topics[opts.topic].type} '
                               f'({type(exc).__name__})') from None
            if header is None:
                header = ['log_time', 'publish_time', *fields]
                writer.writerow(header)
            writer.writerow([m.log_time, m.publish_time, *fields.values()])
        finished = True
    finally:
        if out is not sys.stdout:
            out.close()
            if not finished:                  # the file this command created, half written
                with contextlib.suppress(OSError):
                    Path(opts.output).unlink()
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ('-h', '--help'):
        print(__doc__.strip())
        return 0
    if not argv:
        print(f'bldc_bag: error: name a command ({", ".join(COMMANDS)}); '
              'bldc_bag --help says more', file=sys.stderr)
        return 2
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        return _fail(command, f'unknown command (choose from {", ".join(COMMANDS)})')
    try:
        if command == 'record':
            from .record import main as record_main
            return record_main(rest)
        if command == 'play':
            from .play import main as play_main
            return play_main(rest)
        if command == 'replay':
            from .replay import main as replay_main
            return replay_main(rest)
        return {'info': cmd_info, 'check': cmd_check, 'reindex': cmd_reindex,
                'export': cmd_export}[command](rest)
    except BagError as exc:
        return _fail(command, str(exc))
    except BrokenPipeError:
        return 0
    except OSError as exc:
        return _fail(command, f'{exc.filename or ""}: {exc.strerror or exc}')
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
