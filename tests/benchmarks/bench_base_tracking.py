"""How well the base follows cmd_vel (not a test): straight lines, turns in place and arcs,
each entered from another motion, the odometry's mean twist against the command.

tests/base/base_tracking.py: the default robot in process, the entry motion for 3 s, then the
command for 3 s before a window of 8 s; the mean v and w over the window (arc length and
heading change / its length), their error against the command (1 % is the goal: docs/base.md,
"Tracking"), and the odom twist's range in the window. Prints the table of docs/base.md.
Run: .venv/bin/python tests/benchmarks/bench_base_tracking.py [--hall-count 3|6]
"""

from __future__ import annotations

import argparse
import time

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from base_tracking import track  # noqa: E402

STRAIGHT = (0.05, 0.1, 0.15, 0.3, 0.5, 1.0, -0.05, -0.5)
TURNS = (0.2, 0.5, 1.0, 2.0, -0.2)
ARCS = (((0.3, 0.6), (0.5, 0.0)), ((0.05, 0.2), (0.0, 0.0)), ((0.2, -0.4), (0.0, 1.0)),
        ((0.8, 0.5), (0.3, -0.6)), ((0.1, 0.3), (1.0, 0.0)), ((0.5, 1.0), (0.05, 0.0)))
REST = (((0.0, 0.0), (0.5, 0.0)), ((0.0, 0.0), (0.0, 1.0)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--hall-count', type=int, choices=(3, 6), default=6)
    args = ap.parse_args()
    points = ([((v, 0.0), (0.0, 0.0)) for v in STRAIGHT]
              + [((0.0, w), (0.0, 0.0)) for w in TURNS] + list(ARCS) + list(REST))
    wall0 = time.perf_counter()
    print('| command v, w | entered from | mean v [m/s] | error | mean w [rad/s] | error | '
          'odom v range [m/s] | odom w range [rad/s] | goal |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    missed = 0
    for (v, w), entry in points:
        r = track(v, w, entry, hall_count=args.hall_count)
        missed += not r.meets_goal
        goal = 'met' if r.meets_goal else 'MISSED'
        if v == 0.0 and w == 0.0:
            goal = f'{goal} (moved {1e3 * r.drift:.2f} mm)'
        print(f'| {v:g}, {w:g} | {entry[0]:g}, {entry[1]:g} | {r.v_mean:.4f} | '
              f'{100 * r.v_error:+.2f} % | {r.w_mean:.4f} | {100 * r.w_error:+.2f} % | '
              f'{r.v_range[0]:.3f} .. {r.v_range[1]:.3f} | {r.w_range[0]:.3f} .. '
              f'{r.w_range[1]:.3f} | {goal} |', flush=True)
    print(f'\n{missed} of {len(points)} missed the goal; {args.hall_count} Halls; '
          f'{time.perf_counter() - wall0:.0f} s wall')


if __name__ == '__main__':
    main()
