"""bldc_topic: list the topics with their types, echo a topic, measure its rate.

    bldc_topic list [--wait S]
    bldc_topic echo TOPIC [--count N] [--wait S] [--max-items K]
    bldc_topic hz TOPIC [--window N] [--duration S] [--wait S]

Options after the command; `--ros-args ...` (e.g. -r __ns:=/left_wheel) go last. Subscriptions
are best effort, so they match reliable and best-effort publishers alike.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time


class UsageError(Exception):
    """A user mistake: one line, exit code 2."""


class OneLineParser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(f'{message} (see {self.prog} --help)')


def parse_args(argv):
    ap = OneLineParser(prog='bldc_topic', description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='command', required=True, parser_class=OneLineParser)
    p = sub.add_parser('list', help='topics and their types')
    p.add_argument('--wait', type=float, default=1.0, help='discovery time [s] (default 1)')
    p = sub.add_parser('echo', help='print the messages of a topic')
    p.add_argument('topic')
    p.add_argument('--count', type=int, default=0, help='stop after N messages (0: never)')
    p.add_argument('--wait', type=float, default=5.0,
                   help='time to find a publisher [s] (default 5)')
    p.add_argument('--max-items', type=int, default=16,
                   help='array elements shown per field (default 16; 0: all)')
    p = sub.add_parser('hz', help='message rate of a topic')
    p.add_argument('topic')
    p.add_argument('--window', type=int, default=1000,
                   help='intervals averaged (default 1000)')
    p.add_argument('--duration', type=float, default=0.0,
                   help='stop after S seconds (0: never)')
    p.add_argument('--wait', type=float, default=5.0,
                   help='time to find a publisher [s] (default 5)')
    args = ap.parse_args(argv)
    if getattr(args, 'window', 1) < 1:
        raise UsageError(f'--window must be >= 1, got {args.window}')
    for name in ('wait', 'duration'):
        value = getattr(args, name, 0.0)
        if not (math.isfinite(value) and value >= 0):
            raise UsageError(f'--{name} must be >= 0 s, got {value}')
    if getattr(args, 'count', 0) < 0:
        raise UsageError(f'--count must be >= 0, got {args.count}')
    return args


def message_class(type_name: str):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def to_text(msg, max_items: int, indent: str = '') -> str:
    """A message as YAML-like text (nested fields indented, long arrays cut)."""
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{indent}{field}:')
            lines.append(to_text(value, max_items, indent + '  '))
            continue
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            items = list(value)
            shown = items if not max_items else items[:max_items]
            if shown and hasattr(shown[0], 'get_fields_and_field_types'):
                lines.append(f'{indent}{field}:')
                for item in shown:
                    body = to_text(item, max_items, indent + '  ')
                    lines.append(f'{indent}- ' + body.lstrip())
            else:
                more = f', ... ({len(items)} items)' if len(shown) < len(items) else ''
                lines.append(f'{indent}{field}: [{", ".join(map(repr, shown))}{more}]')
            continue
        lines.append(f'{indent}{field}: {value!r}')
    return '\n'.join(lines)


class Tool:
    def __init__(self, ros_args):
        import rclpy
        from rclpy.node import Node
        self.rclpy = rclpy
        rclpy.init(args=['bldc_topic', *ros_args])
        self.node = Node('bldc_topic', start_parameter_services=False)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while self.rclpy.ok() and time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=min(0.05, max(end - time.monotonic(),
                                                                      0.0)))

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def resolve(self, topic: str, wait: float) -> tuple[str, str]:
        name = self.node.resolve_topic_name(topic)
        end = time.monotonic() + wait
        while True:
            types = self.topics().get(name)
            if types:
                return name, types[0]
            if time.monotonic() >= end:
                raise UsageError(f'no topic {name} within {wait:g} s')
            self.spin_for(0.1)

    def subscribe(self, name: str, type_name: str, callback) -> None:
        from rclpy.qos import qos_profile_sensor_data
        self.node.create_subscription(message_class(type_name), name, callback,
                                      qos_profile_sensor_data)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def cmd_list(tool: Tool, args) -> int:
    tool.spin_for(args.wait)
    for name, types in sorted(tool.topics().items()):
        print(f'{name} [{", ".join(types)}]')
    return 0


def cmd_echo(tool: Tool, args) -> int:
    name, type_name = tool.resolve(args.topic, args.wait)
    seen = [0]

    def show(msg):
        print(to_text(msg, args.max_items) + '\n---', flush=True)
        seen[0] += 1
    tool.subscribe(name, type_name, show)
    while tool.rclpy.ok() and not (args.count and seen[0] >= args.count):
        tool.rclpy.spin_once(tool.node, timeout_sec=0.1)
    return 0


def cmd_hz(tool: Tool, args) -> int:
    from collections import deque
    name, type_name = tool.resolve(args.topic, args.wait)
    stamps: deque[float] = deque(maxlen=args.window + 1)
    tool.subscribe(name, type_name, lambda msg: stamps.append(time.monotonic()))
    start = next_report = time.monotonic() + 1.0
    start -= 1.0
    while tool.rclpy.ok():
        tool.rclpy.spin_once(tool.node, timeout_sec=0.05)
        now = time.monotonic()
        if now >= next_report:
            next_report += 1.0
            if len(stamps) < 2:
                print(f'{name}: no messages yet', flush=True)
            else:
                gaps = [b - a for a, b in zip(list(stamps), list(stamps)[1:], strict=False)]
                mean = sum(gaps) / len(gaps)
                std = math.sqrt(sum((g - mean) ** 2 for g in gaps) / len(gaps))
                print(f'{name}: average rate {1.0 / mean:.6g} Hz, min {min(gaps):.3g} s, '
                      f'max {max(gaps):.3g} s, std dev {std:.3g} s, window {len(gaps)}',
                      flush=True)
        if args.duration and now - start >= args.duration:
            break
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ros_args = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    tool = None
    try:
        args = parse_args(argv)
        tool = Tool(ros_args)
        return {'list': cmd_list, 'echo': cmd_echo, 'hz': cmd_hz}[args.command](tool, args)
    except UsageError as exc:
        print(f'bldc_topic: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        return 0
    finally:
        if tool is not None:
            tool.close()


if __name__ == '__main__':
    sys.exit(main())
