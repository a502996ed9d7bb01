"""How long a plant_node takes from its process start to the end of a tiny run, with numba's
cache warm (after `make demo` / `make test`) and with it empty (NUMBA_CACHE_DIR of its own:
what a first start would cost without the set-up step). Median of --runs (and one cold run).
The goal: a warm start within 5 s on this machine.

    .venv/bin/python tests/benchmarks/bench_cold_start.py [--runs N] [--cold]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from ros_isolation import ros_env  # noqa: E402

PLANT = [sys.executable, '-m', 'bldc_sim_pkg.nodes.plant_node', '--ros-args', '-p',
         'mode:=realtime', '-p', 'hall_readers:=0', '-p', 'duration:=0.001']


def start(env: dict[str, str]) -> float:
    started = time.monotonic()
    done = subprocess.run(PLANT, env=env, capture_output=True, text=True, timeout=900)
    if done.returncode != 0 or 'finished' not in done.stdout + done.stderr:
        raise RuntimeError(done.stdout + done.stderr)
    return time.monotonic() - started


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=5)
    ap.add_argument('--cold', action='store_true', help='also one start with an empty cache')
    args = ap.parse_args()
    print(f'load average {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    env = ros_env()
    warm = [start(env) for _ in range(args.runs)]
    print(f'plant_node, warm cache: median {statistics.median(warm):.2f} s (runs: '
          + ', '.join(f'{t:.2f}' for t in warm) + '); goal within 5 s')
    if args.cold:
        with tempfile.TemporaryDirectory() as cache:
            cold = start({**env, 'NUMBA_CACHE_DIR': cache})
        print(f'plant_node, empty cache (a first start without the set-up step): {cold:.1f} s')
    return 0 if statistics.median(warm) <= 5.0 else 1


if __name__ == '__main__':
    sys.exit(main())
