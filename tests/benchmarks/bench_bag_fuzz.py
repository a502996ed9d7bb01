"""Fuzz benchmark of the bag commands on corrupted bags (not a test: prints a table).

Two recorded bags (tests/bag/corrupt.py `sample_bag`: one uncompressed file; zstd chunks
split over several files) are corrupted by every generator of tests/bag/corrupt.py, about
10,000 cases in all. On each case, in this process (the commands' main functions, output
captured, a SIGALRM timeout per command): `bldc_bag info`, `check`, `export` (two topics),
`play --rate 1000` (on a reserved ROS_DOMAIN_ID; --max-span refuses the years-long bags at its
default), `bldc_compare` against the uncorrupted bag, then `reindex` and `check` again. Every
run is counted as refused (exit 2, one line on stderr), handled (exit 0, the output the command
gives), crash (a traceback, another exit code, or an error not in one line) or hang (past
the timeout); a read command that changed a file of the bag, and a reindex that left a
message whose bytes differ from the recording's, are counted too. Crashes, hangs, changes
and laundered messages must all be 0 (exit code 1 otherwise).

Run: .venv/bin/python tests/benchmarks/bench_bag_fuzz.py [--scale 1] [--workers N]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
from multiprocessing import Pool
from pathlib import Path

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from corrupt import Case, Corruptor, file_hashes, recorded_messages, run_in_process  # noqa: E402
from corrupt import sample_bag as make_sample_bag  # noqa: E402
from ros_isolation import use_isolated_ros_domain  # noqa: E402

TIMEOUT = 30.0            # s per command: the slowest takes well under a second
BASES = {'plain': {}, 'zstd-split': {'compression': 'zstd', 'max_bytes': 8000}}
# (generator, arguments) per base bag; the numbers are multiplied by --scale
PLAN: list[tuple[str, tuple, dict]] = [
    ('bit_flips', (1000, 'any'), {}), ('bit_flips', (300, 'summary'), {}),
    ('bit_flips', (400, 'chunk'), {}), ('bit_flips', (400, 'outside'), {}),
    ('truncations_at_boundaries', (), {}), ('truncations_at_random', (500,), {}),
    ('zeroed_ranges', (500,), {}), ('appended', (100,), {}), ('footer_fields', (), {}),
    ('record_fields', (600,), {}), ('log_times', (), {}), ('stale_times', (), {}),
    ('relaid', (), {}), ('repeated_message', (), {}), ('telemetry_layouts', (), {}),
    ('metadata_wrong_types', (), {'limit': 700}), ('metadata_hostile', (), {}),
    ('metadata_bit_flips', (400,), {}), ('missing', (), {}),
]
COLUMNS = ('cases', 'runs', 'refused', 'handled', 'crash', 'hang', 'changed', 'laundered')


def outcome_kind(command: str, outcome) -> str:
    """refused, handled, crash or hang."""
    if outcome.hang:
        return 'hang'
    text = outcome.stdout + outcome.stderr
    if outcome.crash or 'Traceback' in text or outcome.code not in (
            (0, 1, 2) if command == 'compare' else (0, 2)):    # compare: 1, nothing compared
        return 'crash'
    lines = outcome.stderr.strip().splitlines()
    prog = 'bldc_compare' if command == 'compare' else f'bldc_bag {command}'
    if outcome.code == 2:
        return 'refused' if len(lines) == 1 and lines[0].startswith(f'{prog}: error: ') \
            else 'crash'
    valid = {'info': 'Bag:' in outcome.stdout, 'check': outcome.stdout.endswith(': ok\n'),
             'export': True, 'reindex': bool(outcome.stdout.strip()),
             'play': any(line.startswith('published ') for line in lines),
             'compare': bool(outcome.stdout.strip())}[command]
    return 'handled' if valid else 'crash'


def run_case(case: Case, base: Path, recorded: dict, counts: Counter, failures: list) -> None:
    from bldc_sim_pkg.cli.bag import main as bag_main
    from bldc_sim_pkg.cli.compare import main as compare_main
    path = str(case.path)
    counts[case.cls, 'cases'] += 1

    def run(command: str, main, argv: list[str]) -> object:
        outcome = run_in_process(main, argv, timeout=TIMEOUT)
        kind = outcome_kind(command, outcome)
        counts[case.cls, 'runs'] += 1
        counts[case.cls, kind] += 1
        if kind in ('crash', 'hang'):
            failures.append((case.cls, case.name, command, kind,
                             (outcome.crash or outcome.stderr)[-800:]))
        return outcome

    before = file_hashes(case.path.parent)
    run('info', bag_main, ['info', path])
    run('check', bag_main, ['check', path])
    run('export', bag_main, ['export', path, '/text'])
    run('export', bag_main, ['export', path, '/telemetry'])
    run('play', bag_main, ['play', path, '--rate', '1000'])
    run('compare', compare_main, [path, str(base)])
    if file_hashes(case.path.parent) != before:
        counts[case.cls, 'changed'] += 1
        failures.append((case.cls, case.name, 'a read command', 'changed', ''))
    reindex = run('reindex', bag_main, ['reindex', path])
    run('check', bag_main, ['check', path])
    if reindex.code == 0 and not case.hostile:
        try:
            got = recorded_messages(case.path)
        except Exception as exc:  # noqa: BLE001 (an unreadable repair is a failure too)
            got = {('unreadable', 0, 0): repr(exc).encode()}
        if any(recorded.get(key) != data for key, data in got.items()):
            counts[case.cls, 'laundered'] += 1
            failures.append((case.cls, case.name, 'reindex', 'laundered', reindex.stdout))


def tasks(scale: float) -> list[tuple[str, str, tuple, dict, int]]:
    out = []
    for base in BASES:
        for seed, (method, args, kwargs) in enumerate(PLAN):
            args = tuple(max(1, round(a * scale)) if isinstance(a, int) else a for a in args)
            kwargs = {k: max(1, round(v * scale)) for k, v in kwargs.items()}
            # the big random classes in two halves, so the workers share them
            if args and isinstance(args[0], int) and args[0] >= 200:
                half = args[0] // 2
                out.append((base, method, (half, *args[1:]), kwargs, seed))
                out.append((base, method, (args[0] - half, *args[1:]), kwargs, seed + 100))
            else:
                out.append((base, method, args, kwargs, seed))
    return out


_BASES: dict[str, tuple[Path, dict]] = {}


def worker_init() -> None:
    use_isolated_ros_domain()                  # each worker process its own domain
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)                        # rclpy's own logging, not the commands' output


def base_bag(name: str, work: Path) -> tuple[Path, dict]:
    if name not in _BASES:
        (work / name).mkdir(parents=True, exist_ok=True)
        bag = make_sample_bag(work / name / 'run', **BASES[name])
        _BASES[name] = (bag, recorded_messages(bag))
    return _BASES[name]


def run_task(task: tuple[str, str, tuple, dict, int]) -> tuple[Counter, list]:
    base, method, args, kwargs, seed = task
    work = Path(tempfile.mkdtemp(prefix='bag_fuzz_'))
    try:
        bag, recorded = base_bag(base, work / 'bases') if base not in _BASES else _BASES[base]
        counts: Counter = Counter()
        failures: list = []
        corruptor = Corruptor(bag, work / 'cases', seed=seed)
        generated: Iterator[Case] = getattr(corruptor, method)(*args, **kwargs)
        for case in generated:
            run_case(case, bag, recorded, counts, failures)
            shutil.rmtree(case.path.parent.parent)
        return counts, failures
    finally:
        shutil.rmtree(work / 'cases', ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scale', type=float, default=1.0,
                    help='multiply the number of random cases (default 1: about 10,000)')
    ap.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    counts: Counter = Counter()
    failures: list = []
    with Pool(args.workers, initializer=worker_init) as pool:
        for part, bad in pool.imap_unordered(run_task, tasks(args.scale)):
            counts.update(part)
            failures.extend(bad)
    classes = sorted({cls for cls, _ in counts})
    width = max(len(c) for c in [*classes, 'input class', 'total'])
    print(f'{"input class":<{width}} | ' + ' | '.join(f'{c:>9}' for c in COLUMNS))
    print('-' * width + '-+-' + '-+-'.join('-' * 9 for _ in COLUMNS))
    for cls in [*classes, 'total']:
        row = [sum(counts[c, col] for c in classes) if cls == 'total' else counts[cls, col]
               for col in COLUMNS]
        print(f'{cls:<{width}} | ' + ' | '.join(f'{v:>9}' for v in row))
    print(f'\nruns: refused = exit 2 with one line on stderr; handled = exit 0 with valid '
          f'output. {time.monotonic() - t0:.0f} s with {args.workers} workers.')
    for failure in failures[:20]:
        print('FAILURE', *failure[:4], failure[4].replace('\n', ' | ')[:600])
    bad = sum(counts[c, k] for c in classes for k in ('crash', 'hang', 'changed', 'laundered'))
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
