"""Commands that are never starved: each drive under a flood of commands on every topic it
subscribes (flood.py, --rate Hz per topic, as fast as it can up to that), then a parameter get
and `enable false` to every commutator: how long each answer took (wall time) and how much sim
time passed from the last gates (a base: wheel torque) the drive published before the call to
the first after which they stayed off. The goal: every answer within 1 s, the gates off
within 50 ms of sim time. --no-flood for the figures with the commands at 10 Hz; the load
average at the start and the end is printed.

    .venv/bin/python tests/benchmarks/bench_flood.py [--targets NAME ...] [--repeats N]
        [--rate HZ] [--no-flood]
"""

from __future__ import annotations

import argparse
import os
import sys

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from flood_probe import TARGETS, probe  # noqa: E402
from node_harness import Listener, use_isolated_ros_domain  # noqa: E402

ANSWER_GOAL_S = 1.0
OFF_GOAL_MS = 50.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--targets', nargs='+', choices=sorted(TARGETS), default=list(TARGETS))
    parser.add_argument('--repeats', type=int, default=1)
    parser.add_argument('--rate', type=float, default=10_000.0)
    parser.add_argument('--no-flood', action='store_true')
    args = parser.parse_args()
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    listener = Listener('bench_flood')
    print(f'load average at the start: {os.getloadavg()}', flush=True)
    failed = 0
    try:
        for name in args.targets:
            for _ in range(args.repeats):
                got = probe(listener, TARGETS[name], rate=10.0 if args.no_flood else args.rate)
                worst_off = max(got.off_after_ms.values(), default=float('inf'))
                ok = got.slowest_answer_s <= ANSWER_GOAL_S and worst_off <= OFF_GOAL_MS
                failed += not ok
                print(f'{"ok  " if ok else "MISS"} {got.line()}', flush=True)
    finally:
        listener.close()
        rclpy.try_shutdown()
    print(f'load average at the end: {os.getloadavg()}', flush=True)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
