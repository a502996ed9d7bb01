"""Soak run: the plant, the commutator and a recorder as three processes for a long run, with
a scripted mix of commands, their memory sampled, every message counted, the bag checked, and
the figures compared with the in-process run of the same commands.

1. lock-step, --lockstep-seconds of sim time (default 600), two processes and the default
   motor, recorded from the start (the plant waits for the recorder), while this process sends
   set-points (`speed_command`), load torques (`load_torque`) and the commutator's `~/enable`
   (off, the rotor coasting unloaded, then on again) as the plant's sim time passes their
   times: a command every --segment seconds (default 5);
2. real time, --realtime-seconds (default 600), `mode:=realtime`, the same kind of script.

Printed for each run: each process's resident memory after warm-up (at 10 % of the run) and
at the end, and its growth (goal: within 10 %); messages recorded and lost (the recorder's
counts), the commutator's missed_stops and bad_messages, the plant's resends (goal in
lock-step: nothing lost); `bldc_bag check` (goal: passes); the commands' effective sim times
and, per segment between them, the mean speed and torque of its second half in the bag and in
the in-process run (goal in lock-step: within 1e-3 where the segment is settled; the exact
instant a command lands over DDS is not set by sim time, so the two runs can differ by where a
command landed, a stop or two). The machine's load (os.getloadavg) at the start, during each
run and at the end. Exit code 1 if a goal is missed. The logic is tests/nodes/soak.py's.

    .venv/bin/python tests/benchmarks/bench_soak.py [--lockstep-seconds S]
        [--realtime-seconds S] [--segment S] [--coast S] [--sample-every S] [--keep DIR]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
import soak  # noqa: E402
from node_harness import use_isolated_ros_domain  # noqa: E402

RSS_GOAL = 0.10            # growth from warm-up to the end, each process
FIGURE_GOAL = 1e-3         # relative difference of a settled segment's means, lock-step


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--lockstep-seconds', type=float, default=600.0,
                    help='sim time of the lock-step run (default 600; 0: none)')
    ap.add_argument('--realtime-seconds', type=float, default=600.0,
                    help='sim time of the real-time run (default 600; 0: none)')
    ap.add_argument('--segment', type=float, default=5.0,
                    help='sim time between commands (default 5)')
    ap.add_argument('--coast', type=float, default=0.5,
                    help='sim time the gates stay off each time (default 0.5)')
    ap.add_argument('--sample-every', type=float, default=2.0,
                    help='wall time between memory samples (default 2)')
    ap.add_argument('--keep', type=Path, default=None, metavar='DIR',
                    help='keep the bags in DIR (new); default: a temporary directory, removed')
    args = ap.parse_args()
    if args.keep is not None and args.keep.exists():
        ap.error(f'{args.keep} exists')
    folder = args.keep or Path(tempfile.mkdtemp(prefix='bldc-soak-'))
    folder.mkdir(parents=True, exist_ok=True)
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    ros = soak.SoakNode()
    results = []
    started = time.monotonic()
    try:
        print(f'load average at the start: {soak.load_text()}', flush=True)
        for mode, seconds in (('lockstep', args.lockstep_seconds),
                              ('realtime', args.realtime_seconds)):
            if seconds <= 0:
                continue
            bag = folder / f'{mode}_bag'
            result = soak.soak(ros, mode, seconds, bag, segment=args.segment, coast=args.coast,
                               sample_every=args.sample_every,
                               log=lambda text: print(text, flush=True))
            print(soak.table(result), flush=True)
            print(f'   load average during the run (1 min): {soak.run_load_text(result.run)}',
                  flush=True)
            results.append(result)
            if args.keep is None:
                shutil.rmtree(bag, ignore_errors=True)
    finally:
        ros.close()
        rclpy.try_shutdown()
        if args.keep is None:
            shutil.rmtree(folder, ignore_errors=True)
    print(f'\nload average at the end: {soak.load_text()}; '
          f'{(time.monotonic() - started) / 60:.1f} min in all')
    misses = [miss for r in results
              for miss in r.misses(rss_limit=RSS_GOAL, figure_limit=FIGURE_GOAL)]
    print(f'goals (RSS growth within {100 * RSS_GOAL:g} %, nothing lost in lock-step, the bags '
          f'check, settled lock-step segments within {FIGURE_GOAL:g} of the in-process run): '
          + ('all met' if not misses else f'{len(misses)} missed'))
    for miss in misses:
        print(f'  missed: {miss}')
    return 1 if misses else 0


if __name__ == '__main__':
    sys.exit(main())
