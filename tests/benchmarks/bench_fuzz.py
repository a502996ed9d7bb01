"""Hostile inputs, generated: at least 10,000 cases of each input class (tests/fuzz_inputs.py)
fed to the part of the drive that takes them, and how each ended. Prints a table per class:
cases, refused with a message, handled, safe state (the bridge off), crash; and the first
crashes' texts. Crashes must be 0 (exit code 1 otherwise). Bags have their own benchmark
(bench_bag_fuzz.py).

    .venv/bin/python tests/benchmarks/bench_fuzz.py [--cases N] [--seed S]
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import Counter

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from fuzz_inputs import CLASSES, judged  # noqa: E402

VERDICTS = ('refused', 'handled', 'safe', 'crash')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--cases', type=int, default=10_000, help='cases per class (10,000)')
    ap.add_argument('--seed', type=int, default=2026)
    args = ap.parse_args()
    print('| input class | cases | refused with a message | handled | safe state | crash | s |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    crashes = []
    for name, (make_case, make_judge) in CLASSES.items():
        rng = random.Random(f'{args.seed}:{name}')
        judge = make_judge()
        counts: Counter[str] = Counter()
        started = time.monotonic()
        for _ in range(args.cases):
            case = make_case(rng)
            verdict, text = judged(judge, case)
            counts[verdict] += 1
            if verdict == 'refused' and not text:
                counts['crash'] += 1
                crashes.append((name, 'a refusal without a message', case))
            if verdict == 'crash':
                crashes.append((name, text, case))
        print(f'| {name} | {args.cases} | ' + ' | '.join(str(counts[v]) for v in VERDICTS)
              + f' | {time.monotonic() - started:.0f} |', flush=True)
    for name, text, case in crashes[:10]:
        print(f'crash in {name}: {text}\n  case: {case!r:.300}')
    return 1 if crashes else 0


if __name__ == '__main__':
    sys.exit(main())
