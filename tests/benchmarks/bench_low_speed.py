"""The speed loop at low speed (not a test): mean and p-p of the rotor speed, closed loop,
against the same plant open loop at the loop's mean duty.

Default motor, voltage mode, the speed loop's defaults, a constant load from standstill; the
rotor speed over 2 s after 3 s (tests/commutator/low_speed.py). Set-points 5, 10 and 15 % of
the rated speed, loads 0, a quarter of rated and rated, 3 and 6 Halls; then the zero set-point
(the rotor's mean speed over the same window, against one Hall edge per second: from
standstill, and stopped from 10 % with reverse_braking, as the base's wheels run). Prints the
table of docs/commutator.md ("Speed loop"); --markdown as it stands there.
Run: .venv/bin/python tests/benchmarks/bench_low_speed.py [--markdown]
"""

from __future__ import annotations

import argparse
import math
import time

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from low_speed import (  # noqa: E402
    SETTLE,
    WINDOW,
    measure,
    zero_setpoint,
)

from bldc_sim_pkg.plant import load_params  # noqa: E402

FRACTIONS = (0.05, 0.10, 0.15)
HALLS = (3, 6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--markdown', action='store_true', help='the docs table only')
    args = ap.parse_args()
    motor = load_params()
    loads = (0.0, 0.25 * motor.rated_torque, motor.rated_torque)
    wall0 = time.perf_counter()
    print('| Halls | load [N m] | set-point [rad/s] | mean error | p-p, closed loop | '
          'p-p, open loop at that duty | limit (1.5 x open + 2 %) | mean duty | goal |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    failed = 0
    for halls in HALLS:
        for load in loads:
            for fraction in FRACTIONS:
                setpoint = fraction * motor.rated_speed
                p = measure(halls, setpoint, load)
                failed += not p.meets_goal
                print(f'| {halls} | {load:g} | {setpoint:.2f} ({100 * fraction:.0f} %) | '
                      f'{100 * p.mean_error:+.2f} % | {100 * p.pp / setpoint:.1f} % | '
                      f'{100 * p.open_loop_pp / setpoint:.1f} % | '
                      f'{100 * p.ripple_limit / setpoint:.1f} % | {p.duty:.4f} | '
                      f'{"met" if p.meets_goal else "MISSED"} |', flush=True)
    print()
    print('| Halls | load [N m] | reverse_braking | from | mean speed [rad/s] | one edge per '
          'second [rad/s] | p-p [rad/s] | goal |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    stop_from = 0.10 * motor.rated_speed
    for halls in HALLS:
        edge = 2.0 * math.pi / (2 * halls * motor.pole_pairs)
        for braking, from_speed in ((False, 0.0), (True, stop_from)):
            for load in loads:
                mean, pp = zero_setpoint(halls, load, reverse_braking=braking,
                                         from_speed=from_speed)
                met = abs(mean) < edge
                failed += not met
                start = f'{from_speed:.2f} rad/s' if from_speed else 'standstill'
                print(f'| {halls} | {load:g} | {str(braking).lower()} | {start} | {mean:+.4f} | '
                      f'{edge:.3f} | {pp:.3f} | {"met" if met else "MISSED"} |', flush=True)
    if not args.markdown:
        print(f'\n{failed} point(s) missed the goal; window {WINDOW:g} s after {SETTLE:g} s; '
              f'{time.perf_counter() - wall0:.0f} s wall')


if __name__ == '__main__':
    main()
