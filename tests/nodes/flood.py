"""A flood of commands: publishes on topics as fast as it can, up to a rate per topic, until
stopped (SIGINT or SIGTERM) or for --seconds; then prints one line per topic, `TOPIC COUNT
SECONDS`, the messages it published and over how long.

    python flood.py [--rate HZ] [--seconds S] TOPIC:TYPE[:FIELD=VALUE] ...

TYPE as `geometry_msgs/msg/TwistStamped`; FIELD a dotted path into the message
(`twist.angular.z=2.0`, `data=100.0`). It starts to publish once every topic has a subscriber
and prints `flooding` then, so a test knows when the flood is on. A plain rclpy publisher with
the default QoS (reliable, keep last 10), as a hostile or careless node would have.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time


def _message(spec: str):
    topic, type_name, *assignments = spec.split(':')
    module, name = type_name.split('/msg/')
    msg = getattr(importlib.import_module(f'{module}.msg'), name)()
    for assignment in assignments:
        path, value = assignment.split('=')
        *parents, leaf = path.split('.')
        target = msg
        for part in parents:
            target = getattr(target, part)
        setattr(target, leaf, float(value))
    return topic, type(msg), msg


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=10_000.0, help='Hz per topic, at most')
    parser.add_argument('--seconds', type=float, default=float('inf'))
    parser.add_argument('topics', nargs='+')
    args = parser.parse_args()
    import rclpy
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stopped = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stopped.append(True))
    node = rclpy.create_node('flood')
    floods = []
    for spec in args.topics:
        topic, cls, msg = _message(spec)
        floods.append((topic, node.create_publisher(cls, topic, 10), msg))
    while not stopped and any(pub.get_subscription_count() == 0 for _, pub, _ in floods):
        time.sleep(0.02)
    print('flooding', flush=True)
    counts = [0] * len(floods)
    period = 1.0 / args.rate
    start = time.perf_counter()
    end = start + args.seconds
    due = start
    while not stopped:
        now = time.perf_counter()
        if now >= end:
            break
        if now < due:
            continue                              # paced by spinning: sleeps are too coarse
        for i, (_, pub, msg) in enumerate(floods):
            pub.publish(msg)
            counts[i] += 1
        due = max(due + period, now - 10 * period)   # behind: no burst to catch up
    elapsed = time.perf_counter() - start
    for (topic, _, _), count in zip(floods, counts, strict=True):
        print(f'{topic} {count} {elapsed:.3f}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
