"""bldc_demo: the Hall-driven closed loop at the rated point, 3-Hall (6-state) vs 6-Hall
(12-state), with the steady-state torque figures of each and their relative change."""

from __future__ import annotations

import argparse
import sys

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.pwm import SCHEMES

from ..closed_loop import ClosedLoop, torque_figures
from ..plant import load_params


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='bldc_demo', description=__doc__)
    ap.add_argument('--duration', type=float, default=0.6,
                    help='simulated time per mode [s] (default 0.6)')
    ap.add_argument('--settle', type=float, default=0.35,
                    help='start-up transient discarded [s] (default 0.35)')
    ap.add_argument('--speed', type=float, default=None,
                    help='speed set-point [rad/s mechanical] (default: the motor\'s rated speed)')
    ap.add_argument('--load', type=float, default=None,
                    help='constant load torque [N*m] (default: the motor\'s rated torque)')
    ap.add_argument('--pwm', choices=('averaged', 'switching'), default='averaged',
                    help='plant bridge model (default averaged: commutation ripple only)')
    ap.add_argument('--scheme', choices=SCHEMES, default='h_pwm_l_on',
                    help='PWM scheme (default h_pwm_l_on)')
    args = ap.parse_args(argv)
    if not 0.0 < args.settle < args.duration:
        ap.error(f'--settle ({args.settle}) must be in (0, --duration={args.duration})')
    return args


def run_mode(params, hall_count: int, args) -> dict[str, float]:
    commutator = Commutator(CommutatorParams(hall_count=hall_count, pwm_scheme=args.scheme,
                                             pole_pairs=params.pole_pairs), SpeedLoopParams())
    commutator.set_speed(args.speed)
    loop = ClosedLoop(params, commutator, pwm=args.pwm, trace=True)
    loop.run_until(args.duration)
    figures = torque_figures(loop.plant.samples(), args.settle)
    trace = loop.trace.arrays()
    steady = trace['t'] >= args.settle
    figures['duty_max_seen'] = float(abs(trace['duty'][steady]).max())
    figures['faults'] = len(commutator.status.faults)
    return figures


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        report(args)
    except KeyboardInterrupt:
        return 130
    return 0


def report(args) -> None:
    params = load_params()
    args.speed = params.rated_speed if args.speed is None else args.speed
    load = params.rated_torque if args.load is None else args.load
    params = load_params(load_mode='constant', load_torque=load)
    duty_limit = SpeedLoopParams().duty_max
    print(f'closed loop, {args.pwm} bridge, {args.scheme}: set-point {args.speed:.1f} rad/s, '
          f'load {load:.2f} N*m, figures over t = {args.settle:g}..{args.duration:g} s')
    print(f'{"mode":<22}{"mean torque":>13}{"p-p ripple":>12}{"mean speed":>12}{"max duty":>10}')
    results = {}
    for hall_count, name in ((3, '3-Hall, 6-state'), (6, '6-Hall, 12-state')):
        f = results[hall_count] = run_mode(params, hall_count, args)
        note = '  (duty saturated: set-point not held)' if f['duty_max_seen'] >= duty_limit \
            else ''
        note += f'  ({f["faults"]} faults)' if f['faults'] else ''
        print(f'{name:<22}{f["mean"]:>10.3f} Nm{f["ripple_pp"]:>9.3f} Nm'
              f'{f["omega_mean"]:>7.1f} r/s{f["duty_max_seen"]:>10.3f}{note}')
    three, six = results[3], results[6]
    print(f'relative change 6-Hall vs 3-Hall: mean torque '
          f'{100 * (six["mean"] / three["mean"] - 1):+.1f} %, p-p ripple '
          f'{100 * (six["ripple_pp"] / three["ripple_pp"] - 1):+.1f} %')


if __name__ == '__main__':
    sys.exit(main())
