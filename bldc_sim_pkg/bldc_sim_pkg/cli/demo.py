"""bldc_demo: the Hall-driven closed loop at the rated point, 3-Hall (6-state) vs 6-Hall
(12-state), with the steady-state torque figures of each and their relative change.

A row whose run did not do what was asked (speed off the set-point, duty saturated, still in
transient, stopped by the over-speed guard) is flagged as such, and no change is computed from
it."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.conventions import PWM_SCHEMES

from ..closed_loop import ClosedLoop
from ..plant import ParameterError, PlantError, load_params
from .args import finite_float, positive_float, user_error

MAX_DURATION = 30.0          # s simulated per mode: a longer run belongs in a script
PROGRESS_AFTER = 3.0         # s of wall time before progress is shown
CHUNK = 0.02                 # s simulated between progress checks
# A row is a result only if the mean speed is within this of the set-point (relative, or
# absolute near zero speed) and the speed drifts less than this over the window.
SPEED_TOLERANCE = 0.01
SPEED_TOLERANCE_ABS = 1.0    # rad/s


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='bldc_demo', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=positive_float, default=0.6,
                    help=f'simulated time per mode [s] (default 0.6, at most {MAX_DURATION:g})')
    ap.add_argument('--settle', type=positive_float, default=0.35,
                    help='start-up transient discarded [s] (default 0.35)')
    ap.add_argument('--speed', type=finite_float, default=None,
                    help='speed set-point [rad/s mechanical] (default: the motor\'s rated speed)')
    ap.add_argument('--load', type=finite_float, default=None,
                    help='constant load torque [N*m], signed (default: the motor\'s rated '
                         'torque)')
    ap.add_argument('--pwm', choices=('averaged', 'switching'), default='averaged',
                    help='plant bridge model (default averaged: commutation ripple only)')
    ap.add_argument('--scheme', choices=PWM_SCHEMES, default='h_pwm_l_on',
                    help='PWM scheme (default h_pwm_l_on)')
    args = ap.parse_args(argv)
    if args.duration > MAX_DURATION:
        ap.error(f'argument --duration: at most {MAX_DURATION:g} s, got {args.duration:g}')
    if not args.settle < args.duration:
        ap.error(f'argument --settle: must be below --duration ({args.duration:g} s), '
                 f'got {args.settle:g}')
    return args


@dataclass
class ModeResult:
    name: str
    figures: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return bool(self.figures) and not self.warnings


def run_mode(params, hall_count: int, args: argparse.Namespace, name: str) -> ModeResult:
    commutator = Commutator(CommutatorParams(hall_count=hall_count, pwm_scheme=args.scheme,
                                             pole_pairs=params.pole_pairs), SpeedLoopParams())
    commutator.set_speed(args.speed)
    loop = ClosedLoop(params, commutator, pwm=args.pwm, trace=True)
    result = ModeResult(name)
    started = time.monotonic()
    shown = False
    try:
        t = 0.0
        while t < args.duration:
            t = min(args.duration, t + CHUNK)
            loop.run_until(t)
            wall = time.monotonic() - started
            if wall > PROGRESS_AFTER:
                print(f'\r  {name}: {t:.2f} / {args.duration:g} s simulated, {wall:.0f} s',
                      end='', file=sys.stderr, flush=True)
                shown = True
    except PlantError as exc:
        result.warnings.append(f'run stopped: {exc}')
        return result
    finally:
        if shown:
            print(file=sys.stderr)
    result.figures = steady_figures(loop, args)
    result.warnings += run_warnings(result.figures, args, commutator)
    return result


def steady_figures(loop: ClosedLoop, args: argparse.Namespace) -> dict[str, float]:
    samples = loop.plant.samples()
    keep = samples['t'] >= args.settle
    if np.count_nonzero(keep) < 2:
        return {}
    torque = samples['torque'][keep]
    speed = samples['omega_m'][keep]
    half = len(speed) // 2
    assert loop.trace is not None          # run_mode asks for one
    trace = loop.trace.arrays()
    duty = np.abs(trace['duty'][trace['t'] >= args.settle])
    return {
        'mean': float(torque.mean()), 'ripple_pp': float(torque.max() - torque.min()),
        'omega_mean': float(speed.mean()),
        'omega_drift': float(abs(speed[half:].mean() - speed[:half].mean())),
        'duty_max': float(duty.max()) if duty.size else 0.0,
        'duty_min': float(duty.min()) if duty.size else 0.0,
        'faults': float(len(loop.commutator.status.faults)),
    }


def run_warnings(f: dict[str, float], args: argparse.Namespace, commutator) -> list[str]:
    if not f:
        return ['window too short: fewer than two samples after --settle']
    tolerance = max(SPEED_TOLERANCE * abs(args.speed), SPEED_TOLERANCE_ABS)
    warnings = []
    if abs(f['omega_mean'] - args.speed) > tolerance:
        warnings.append(f'speed not reached: mean {f["omega_mean"]:.1f} rad/s against the '
                        f'set-point {args.speed:.1f}')
    duty_limit = commutator.loop_params.duty_max
    if f['duty_max'] >= duty_limit:
        warnings.append(f'duty saturated at {duty_limit:g}: the drive cannot give more voltage')
    elif f['duty_min'] <= 0.0 and abs(args.speed) > 0.0:
        warnings.append('duty at 0: the load drives the rotor (no braking without '
                        'reverse_braking)')
    if f['omega_drift'] > tolerance:
        warnings.append(f'still in transient: the speed moves {f["omega_drift"]:.2f} rad/s '
                        f'across the window (lengthen --duration or --settle)')
    if f['faults']:
        warnings.append(f'{int(f["faults"])} Hall fault(s): {commutator.status.faults[-1]}')
    return warnings


def percent_change(new: float, old: float) -> str:
    return 'n/a (reference is 0)' if old == 0.0 else f'{100 * (new / old - 1):+.1f} %'


def report(args: argparse.Namespace) -> None:
    params = load_params()
    args.speed = params.rated_speed if args.speed is None else args.speed
    load = params.rated_torque if args.load is None else args.load
    params = load_params(overrides_from='--load', load_mode='constant', load_torque=load)
    print(f'closed loop, {args.pwm} bridge, {args.scheme}: set-point {args.speed:.1f} rad/s, '
          f'load {load:.2f} N*m, figures over t = {args.settle:g}..{args.duration:g} s')
    print(f'{"mode":<22}{"mean torque":>13}{"p-p ripple":>12}{"mean speed":>14}{"max duty":>10}')
    results = []
    for hall_count, name in ((3, '3-Hall, 6-state'), (6, '6-Hall, 12-state')):
        r = run_mode(params, hall_count, args, name)
        results.append(r)
        f = r.figures
        if f:
            print(f'{name:<22}{f["mean"]:>10.3f} Nm{f["ripple_pp"]:>9.3f} Nm'
                  f'{f["omega_mean"]:>8.1f} rad/s{f["duty_max"]:>10.3f}')
        else:
            print(f'{name:<22}{"no figures":>13}')
        for warning in r.warnings:
            print(f'  ! {warning}')
    three, six = results
    if not (three.valid and six.valid):
        print('no comparison: a run above did not do what was asked (see !)')
        return
    print(f'relative change 6-Hall vs 3-Hall: mean torque '
          f'{percent_change(six.figures["mean"], three.figures["mean"])}, p-p ripple '
          f'{percent_change(six.figures["ripple_pp"], three.figures["ripple_pp"])}')


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        report(args)
    except ParameterError as exc:
        return user_error('bldc_demo', exc)
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
