"""Speed of the current-regulated closed loop (not a test: prints figures).

The in-process loop (plant + commutator) with the 20 kHz current loop: the plant stops at
every current-loop tick and Hall edge and the commutator runs its PI there. Cases: the torque
mode at the rated torque on a fixed-speed plant (the dynamometer of the issue's table) and the
cascade (current mode, speed loop on top) at the rated point, 3 and 6 Halls, each feedback.
A warm-up run compiles the plant first; each case runs --repeats times and the best wall time
counts (other processes share the cores). RTF = simulated seconds per wall second.
Run: .venv/bin/python tests/benchmarks/bench_current.py [--seconds 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

from bldc_commutator_pkg import Commutator, CommutatorParams, CurrentLoopParams
from bldc_sim_pkg.closed_loop import ClosedLoop, torque_figures
from bldc_sim_pkg.plant import load_params

FEEDBACKS = ('dc_link', 'phase_peak', 'torque_estimate')


def run(mode: str, feedback: str, hall_count: int, seconds: float) -> dict:
    if mode == 'torque':
        params = load_params(load_mode='fixed_speed', fixed_speed=120.0)
    else:
        params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=hall_count,
                                             pole_pairs=params.pole_pairs),
                            current_loop=CurrentLoopParams(control_mode=mode,
                                                           current_feedback=feedback))
    if mode == 'torque':
        commutator.set_torque(params.rated_torque)
    else:
        commutator.set_speed(params.rated_speed)
    loop = ClosedLoop(params, commutator)
    started = time.perf_counter()
    loop.run_until(seconds)
    wall = time.perf_counter() - started
    figures = torque_figures(loop.plant.samples(), seconds / 2)
    return dict(wall=wall, rtf=seconds / wall, updates=loop.updates, **figures)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seconds', type=float, default=1.0)
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args()
    run('torque', 'dc_link', 3, 0.01)          # compile the plant
    print('| mode | feedback | Halls | RTF | us per update | mean N m | p-p N m |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for mode in ('torque', 'current'):
        for feedback in FEEDBACKS:
            for hall_count in (3, 6):
                best = min((run(mode, feedback, hall_count, args.seconds)
                            for _ in range(args.repeats)), key=lambda r: r['wall'])
                print(f'| {mode} | {feedback} | {hall_count} | {best["rtf"]:.1f} | '
                      f'{1e6 * best["wall"] / best["updates"]:.1f} | {best["mean"]:.3f} | '
                      f'{best["ripple_pp"]:.3f} |', flush=True)


if __name__ == '__main__':
    main()
