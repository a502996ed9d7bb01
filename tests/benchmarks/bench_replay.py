"""Speed of `bldc_bag replay` in process (not a test: prints figures).

The reference bags (bags/rated_3hall, bags/rated_6hall: 0.6 s of sim time each, voltage mode)
replayed into a fresh commutator by the library the command runs (bldc_sim_pkg/replay/):

- read: the stops read back in seq order with their recorded answers (bag reading, CRCs of
  the chunks read, the codecs, the reorder buffer), no commutator;
- replay: the same plus the commutator node's logic answering every stop and the comparison,
  as `bldc_bag replay BAG` does (the bag's whole-file CRC check when it is opened is not
  counted; `bldc_bag check` measures that).
The figures are CPU time of this process (time.process_time), so other load on the machine
moves them little; each case runs --repeats times and the best counts. stops/s, us per stop,
and the ratio of the sim time replayed to the CPU time (x real time).
Run: .venv/bin/python tests/benchmarks/bench_replay.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from bldc_sim_pkg.replay import (
    InProcessCommutator,
    Recording,
    Summary,
    compare,
    starting_values,
)

BAGS = Path(__file__).resolve().parents[2] / 'bags'


def read_only(bag: Path) -> tuple[float, int, float]:
    """(CPU s, stops, sim s) of reading the stops alone."""
    recording = Recording(bag)
    started = time.process_time()
    stops, last = 0, 0
    for recorded in recording.stops():
        stops += 1
        last = recorded.stop.stamp
    return time.process_time() - started, stops, last / 1e9


def replay(bag: Path) -> tuple[float, int, float, bool]:
    """(CPU s, stops, sim s, identical) of a whole replay."""
    recording = Recording(bag)
    values = starting_values(recording.description, {}, recording.source)
    answerer = InProcessCommutator(values)
    summary = Summary()
    started = time.process_time()
    last = 0
    for comparison in compare(recording, answerer, summary):
        last = comparison.stamp_ns
    return time.process_time() - started, summary.stops, last / 1e9, summary.identical


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5, help='runs per case, best counts')
    args = parser.parse_args(argv)
    print(f'bldc_bag replay in process, the reference bags, best of {args.repeats} (CPU time)')
    print(f'{"bag":<14}{"case":<8}{"stops":>7}{"CPU ms":>9}{"stops/s":>10}{"us/stop":>9}'
          f'{"x real time":>13}')
    for name in ('rated_3hall', 'rated_6hall'):
        bag = BAGS / name
        reads = [read_only(bag) for _ in range(args.repeats)]
        cpu, stops, sim = min(reads)
        print(f'{name:<14}{"read":<8}{stops:7d}{1e3 * cpu:9.1f}{stops / cpu:10,.0f}'
              f'{1e6 * cpu / stops:9.1f}{sim / cpu:13.1f}')
        runs = [replay(bag) for _ in range(args.repeats)]
        cpu, stops, sim, identical = min(runs)
        assert all(run[3] for run in runs), f'{name} did not replay identical'
        print(f'{name:<14}{"replay":<8}{stops:7d}{1e3 * cpu:9.1f}{stops / cpu:10,.0f}'
              f'{1e6 * cpu / stops:9.1f}{sim / cpu:13.1f}')


if __name__ == '__main__':
    main()
