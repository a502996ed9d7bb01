"""A lossy link between two ROS domains: the plant on one, the commutator on the other, and this
process between them forwarding the drive's topics with delays and drops.

    python lossy_link.py PLANT_DOMAIN COMMUTATOR_DOMAIN --drop P --delay S [--seed N]

Each message of `hall` (plant -> commutator) and `gates` (commutator -> plant) is dropped
with probability P, else delivered after a uniform random delay in [0, S] seconds, in order
per topic. Raw bytes pass unchanged. It prints one line, 'link up', once both sides are
matched, and at SIGINT or SIGTERM the counts, then exits."""

from __future__ import annotations

import argparse
import heapq
import random
import signal
import sys
import time

TOPICS = (('hall', 'bldc_interfaces.msg', 'HallStop', 'plant'),
          ('gates', 'bldc_interfaces.msg', 'GateCommand', 'commutator'))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('plant_domain', type=int)
    ap.add_argument('commutator_domain', type=int)
    ap.add_argument('--drop', type=float, default=0.0)
    ap.add_argument('--delay', type=float, default=0.0)
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    import importlib

    import rclpy
    from rclpy.context import Context
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)
    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    sides = {}
    for side, domain in (('plant', args.plant_domain), ('commutator', args.commutator_domain)):
        context = Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        sides[side] = rclpy.create_node(f'lossy_link_{side}', context=context)
    rng = random.Random(args.seed)
    queue: list[tuple[float, int, object, bytes]] = []
    last_due: dict[str, float] = {}
    counts = {'forwarded': 0, 'dropped': 0}
    publishers, subscriptions = [], []
    order = [0]
    for topic, module, name, source in TOPICS:
        msg_type = getattr(importlib.import_module(module), name)
        target = 'commutator' if source == 'plant' else 'plant'
        pub = sides[target].create_publisher(msg_type, topic, qos)
        publishers.append((topic, pub))

        def forward(data: bytes, topic=topic, pub=pub) -> None:
            if rng.random() < args.drop:
                counts['dropped'] += 1
                return
            due = max(time.monotonic() + rng.uniform(0.0, args.delay), last_due.get(topic, 0.0))
            last_due[topic] = due
            order[0] += 1
            heapq.heappush(queue, (due, order[0], pub, data))
        subscriptions.append(sides[source].create_subscription(msg_type, topic, forward, qos,
                                                               raw=True))
    from rclpy.executors import SingleThreadedExecutor
    executors = {side: SingleThreadedExecutor(context=node.context)
                 for side, node in sides.items()}
    for side, node in sides.items():
        executors[side].add_node(node)
    said = False
    while not stop[0]:
        for executor in executors.values():
            executor.spin_once(timeout_sec=0.0005)
        now = time.monotonic()
        while queue and queue[0][0] <= now:
            _, _, pub, data = heapq.heappop(queue)
            pub.publish(data)
            counts['forwarded'] += 1
        if not said and all(pub.get_subscription_count() for t, pub in publishers
                            if t in ('hall', 'gates')):
            print('link up', flush=True)
            said = True
    print(f"forwarded {counts['forwarded']}, dropped {counts['dropped']}", flush=True)
    for node in sides.values():
        node.destroy_node()
        rclpy.try_shutdown(context=node.context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
