"""bldc_demo: the paper's experiment. The drive at the rated point, 3-Hall (6-state) against
6-Hall (12-state): by default over ROS 2, plant and commutator as separate processes in
lock-step, each run recorded to a bag; then the bags are analysed and compared, and a report
with plots is written.

A run that did not do what was asked (speed off the set-point, duty saturated, never settled,
Hall faults) is flagged as such, and no change is computed from it. A run that ended at a fault
(the plant's over-speed guard, a node that failed) ends the demo there: its reason under its
mode, no report, exit code 1.

Over ROS 2 the drives run in a ROS domain of the demo's own (one no other run on this machine
holds, discovery on this host only), and Ctrl-C, SIGTERM or SIGHUP stops the run's processes
before the demo ends (exit code 128 + the signal); they die with it even if it is killed."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from bldc_commutator_pkg.interface.conventions import PWM_SCHEMES

from ..analysis import sweep
from ..analysis.bag_source import run_from_bag
from ..analysis.compare import (
    Analysis,
    analyse,
    comparison_rows,
    headline,
    text_table,
)
from ..analysis.report import write_report
from ..analysis.runs import RunError, check_comparable, from_samples
from ..argtypes import OneLineParser, positive_float, spec_rule, spec_value, user_error
from ..bag import BagError
from ..cosim.closed_loop import ClosedLoop
from ..plant import ParameterError, PlantError, load_params
from . import launch, processes
from .options import add_control_options, add_output, check_control_options
from .ros_domain import (
    NoFreeDomainError,
    domain_env,
    environment_domain,
    held_lock_fds,
    reserve_domain,
)

MAX_DURATION = 30.0          # s simulated per mode: a longer run belongs in a script
PROGRESS_AFTER = 3.0         # s of wall time before in-process progress is shown
CHUNK = 0.02                 # s simulated between progress checks
MODES = ((3, '3-Hall'), (6, '6-Hall'))
# Wall time a run over ROS 2 may take before it is stopped: the start (numba may compile on a
# cold cache) and the sim time at a real-time factor of 1/30 (a loaded machine).
RUN_START_S, SLOWEST_RTF = 120.0, 1 / 30


class FailedRunError(Exception):
    """A mode's run ended at a fault, or one of its processes failed: it has no figures."""


def speed_spec():
    from bldc_commutator_pkg.control.drive import COMMUTATOR_NODE_SPECS
    return COMMUTATOR_NODE_SPECS['speed_setpoint']


def load_spec():
    from ..plant.params import SPECS_BY_NAME
    return SPECS_BY_NAME['load_torque']


def torque_spec():
    from bldc_commutator_pkg.control.drive import COMMUTATOR_NODE_SPECS
    return COMMUTATOR_NODE_SPECS['torque_setpoint']


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = OneLineParser(prog='bldc_demo', description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=positive_float, default=None,
                    help=f'simulated time per mode [s] (default 0.6; 3 with --control current, '
                         f'whose cascade takes 2.2 s to start; at most {MAX_DURATION:g})')
    ap.add_argument('--speed', type=spec_value(speed_spec, 'commutator'), default=None,
                    help='speed set-point [rad/s mechanical], in the commutator\'s '
                         'speed_setpoint range (default: the motor\'s rated speed)')
    ap.add_argument('--load', type=spec_value(load_spec, 'plant'), default=None,
                    help='constant load torque [N*m], signed, in the plant\'s load_torque '
                         'range (default: the motor\'s rated torque)')
    ap.add_argument('--settle', type=positive_float, default=None,
                    help='analyse from this time [s] (default: the detected steady state)')
    add_output(ap, 'folder for the bags and the report (default out/demo-<date-time>; an '
               'existing folder is refused)', old=('--out',))
    ap.add_argument('--in-process', action='store_true',
                    help='run the closed loop in this process (no ROS 2, no bags): the same '
                         'plant and commutator libraries')
    ap.add_argument('--pwm', choices=('averaged', 'switching'), default='averaged',
                    help='plant bridge model (default averaged: commutation ripple only)')
    ap.add_argument('--scheme', choices=PWM_SCHEMES, default='h_pwm_l_on',
                    help='PWM scheme (default h_pwm_l_on)')
    add_control_options(ap, speed='--speed', note=' (over ROS 2 the plant node runs the current '
                        'loop on a copy of the commutator between Hall edges: the same figures)')
    args = ap.parse_args(argv)
    check_control_options(ap, args)
    if args.control == 'torque' and args.load is not None:
        rule = spec_rule(torque_spec(), args.load, 'commutator')    # the torque it commands
        if rule:
            ap.error(f'argument --load: with --control torque {rule}, got {args.load:g}')
    if args.duration is None:
        args.duration = 3.0 if args.control == 'current' else 0.6
    if args.duration > MAX_DURATION:
        ap.error(f'argument --duration: at most {MAX_DURATION:g} s, got {args.duration:g}')
    settle = sweep.SETTLE_S_BY_CONTROL['current']
    if args.control == 'current' and args.settle is None and not settle < args.duration:
        ap.error(f'argument --duration: with --control current the analysis starts at '
                 f'{settle:g} s (the cascade\'s start-up under the load; --settle sets it), '
                 f'so the run must be longer, got {args.duration:g}')
    if args.settle is not None and not args.settle < args.duration:
        ap.error(f'argument --settle: must be below --duration ({args.duration:g} s), '
                 f'got {args.settle:g}')
    if args.output is not None and args.output.exists():
        ap.error(f'argument -o/--output: {args.output} exists already (nothing is overwritten)')
    return args


def window(args: argparse.Namespace) -> dict[str, float]:
    return {} if args.settle is None else {'t_start': args.settle}


# -- in this process ------------------------------------------------------------------------
def run_in_process(params, hall_count: int, label: str, args: argparse.Namespace) -> Analysis:
    point = sweep.Point(args.speed, params.load_torque, hall_count, args.control,
                        args.feedback)
    loop, params = sweep.build_closed_loop(point, pwm=args.pwm, pwm_scheme=args.scheme,
                                           trace=True)
    started = time.monotonic()
    shown = False
    try:
        t = 0.0
        while t < args.duration:
            t = min(args.duration, t + CHUNK)
            loop.run_until(t)
            wall = time.monotonic() - started
            if wall > PROGRESS_AFTER:
                print(f'\r  {label}: {t:.2f} / {args.duration:g} s simulated, {wall:.0f} s',
                      end='', file=sys.stderr, flush=True)
                shown = True
    except PlantError as exc:
        raise FailedRunError(f'run stopped: {exc}') from None
    finally:
        if shown:
            print(file=sys.stderr)
    samples = loop.plant.samples()
    if args.control == 'current' and args.settle is None:
        # The analysis sees the settled part only: the soft cascade lets an active load run
        # the rotor backwards at start-up, where the commutation closed forms mean nothing.
        keep = samples['t'] >= sweep.SETTLE_S_BY_CONTROL['current']
        samples = {name: values[keep] for name, values in samples.items()}
    status = loop.commutator.status
    notes = ({'saturated': f'{status.saturated_commutations} of {status.commutations} '
                           'commutations saturated the current loop'}
             if args.control != 'voltage' else {})
    run = from_samples(label, samples, params, hall_count, speed_setpoint=args.speed,
                       carrier_hz=carrier(args), notes=notes)
    try:
        analysis = analyse(run, **window(args))
    except ValueError as exc:                 # e.g. a window with too few samples
        return stopped(params, hall_count, label, str(exc))
    return dataclasses.replace(analysis, warnings=analysis.warnings + loop_warnings(
        loop, analysis, args))


def stopped(params, hall_count: int, label: str, why: str, source: str = '') -> Analysis:
    """An analysis with no figures, for a run that could not give any (source: its bag)."""
    from ..analysis.window import Window
    nothing = {name: np.zeros(3) for name in ('t', 'ia', 'ib', 'ic', 'va', 'vb', 'vc',
                                               'torque', 'omega_m', 'theta_e', 'hall_code')}
    nothing['t'] = np.arange(3.0)
    return Analysis(from_samples(label, nothing, params, hall_count, source=source),
                    Window(0.0, 0.0, 0, False),
                    None, warnings=[why])


def loop_warnings(loop: ClosedLoop, analysis: Analysis, args: argparse.Namespace) -> list[str]:
    """What the analysis cannot see in the torque: the duty and the faults."""
    assert loop.trace is not None
    warnings = []
    status = loop.commutator.status
    if args.control != 'voltage':           # the current loop's saturation is a finding
        faults = sum(status.fault_counts.values())
        return [f'{faults} Hall fault(s): {status.faults[-1]}'] if faults else []
    trace = loop.trace.arrays()
    duty = np.abs(trace['duty'][trace['t'] >= analysis.window.t_start])
    duty_limit = loop.commutator.loop_params.duty_max
    if duty.size and duty.max() >= duty_limit:
        warnings.append(f'duty saturated at {duty_limit:g}: the drive cannot give more voltage')
    elif duty.size and duty.min() <= 0.0 and args.speed != 0.0:
        warnings.append('duty at 0: the load drives the rotor (no braking without '
                        'reverse_braking)')
    faults = sum(status.fault_counts.values())
    if faults:
        warnings.append(f'{faults} Hall fault(s): {status.faults[-1]}')
    return warnings


def carrier(args: argparse.Namespace) -> float | None:
    return 20e3 if args.pwm == 'switching' else None


# -- over ROS 2 -----------------------------------------------------------------------------
def launch_config(params, hall_count: int, args: argparse.Namespace, load: float) -> dict:
    """The bldc_launch config of one mode: as the in-process loop (sweep.build_closed_loop),
    torque mode on a fixed-speed plant at --speed asking the load torque."""
    plant: dict[str, Any] = {'mode': 'lockstep', 'hall_count': hall_count,
                             'duration': args.duration, 'load_torque': load, 'pwm': args.pwm}
    commutator: dict[str, Any] = {'hall_count': hall_count, 'pole_pairs': params.pole_pairs,
                                  'pwm_scheme': args.scheme, 'speed_setpoint': args.speed}
    config: dict[str, Any] = {'namespace': '', 'plant': plant, 'commutator': commutator}
    if args.control != 'voltage':
        commutator.update(control_mode=args.control, current_feedback=args.feedback,
                          ke=params.ke, current_loop_in_plant=True)
    if args.control == 'torque':
        plant.update(load_mode='fixed_speed', fixed_speed=args.speed)
        del commutator['speed_setpoint']
        commutator['torque_setpoint'] = load
    return config


def run_over_ros(params, hall_count: int, label: str, args: argparse.Namespace, load: float,
                 out: Path, domain: int) -> Analysis:
    """One mode over ROS 2 in ROS domain `domain`: the launcher's run (plant and commutator
    processes, lock-step, with bldc_bag record), then the bag analysed. Its output goes to
    <mode>_launch.log; the config it ran is <mode>_launch.yaml, for bldc_launch."""
    name = f'{hall_count}hall'
    config = launch_config(params, hall_count, args, load)
    # JSON is YAML: bldc_launch reads it as its config.
    (out / f'{name}_launch.yaml').write_text(json.dumps(config, indent=2) + '\n')
    bag, log = out / f'{name}_bag', out / f'{name}_launch.log'
    started = time.monotonic()
    print(f'  {label}: plant and commutator over ROS 2, lock-step, recording {bag.name} ...',
          end='', flush=True)
    with log.open('w') as stream, tempfile.TemporaryDirectory(prefix='bldc_demo_') as tmp:
        plan = launch.prepare(config, composed=False, record=bag, directory=tmp)
        outcome = launch.run(plan, env=domain_env(domain), out=stream,
                             keep_fds=held_lock_fds(),
                             timeout=RUN_START_S + args.duration / SLOWEST_RTF)
    if outcome.signal is not None:
        print(' stopped', flush=True)
        raise processes.StopRequest(outcome.signal, f'the {label} run')
    print(f' {time.monotonic() - started:.1f} s', end='', flush=True)
    if outcome.failed:
        print(flush=True)
        raise FailedRunError(f'{outcome.describe()} (log: {log})')
    try:
        run = run_from_bag(bag, label=label)
    except (BagError, RunError) as exc:
        print(flush=True)
        raise FailedRunError(f'{exc} (log: {log})') from None
    plant = run.notes['status'].get('bldc_plant')
    print(f' ({finished(plant)})' if plant else '', flush=True)
    try:
        return analyse(current_loop_run(run, args), **window(args))
    except (RunError, ValueError) as exc:
        return stopped(params, hall_count, label, str(exc), source=str(bag))


def finished(plant: dict[str, str]) -> str:
    """What the plant's last status says about its run: sim and wall time, stops and the
    round trips among them (the others a prediction answered)."""
    sim, wall = float(plant['sim_time [s]']), float(plant['wall_time [s]'])
    stops, predicted = int(plant['stops']), int(plant['predicted_stops'])
    return (f'{sim:g} s sim in {wall:.3f} s wall (RTF {sim / wall:.3g}), {stops} stops, '
            f'{stops - predicted} round trips')


def current_loop_run(run, args: argparse.Namespace):
    """A recorded current- or torque-mode run as the in-process demo has it: the settled part
    of the cascade, the fixed speed as the set-point in torque mode, and the commutator's
    count of saturated commutations (its last status in the bag) in the notes."""
    if args.control == 'voltage':
        return run
    status = run.notes['status'].get('bldc_commutator', {})
    if 'saturated_commutations' not in status:
        raise RunError(f'{run.source}: the commutator\'s last status (/diagnostics) is not in '
                       'the bag: its count of saturated commutations is unknown')
    notes = {**run.notes, 'saturated': f'{status["saturated_commutations"]} of '
                                       f'{status["commutations"]} commutations saturated the '
                                       'current loop'}
    columns = run.columns
    if args.control == 'current' and args.settle is None:
        keep = columns['t'] >= sweep.SETTLE_S_BY_CONTROL['current']
        columns = {name: values[keep] for name, values in columns.items()}
    return dataclasses.replace(run, columns=columns, notes=notes, speed_setpoint=args.speed)


# -- the report -----------------------------------------------------------------------------
def report(args: argparse.Namespace) -> int:
    base = load_params()
    args.speed = base.rated_speed if args.speed is None else args.speed
    load = base.rated_torque if args.load is None else args.load
    params = load_params(overrides_from='--load', load_mode='constant', load_torque=load)
    domain = None
    if not args.in_process:
        # Not the environment's domain either: a user's own drive may run there.
        domain = reserve_domain(avoid=[d for d in (environment_domain(),) if d is not None])
    where = ('in this process' if args.in_process else
             'over ROS 2 (lock-step, two processes)')
    if not args.in_process and args.control != 'voltage':
        where += '; the current loop run in the plant between Hall edges'
    control = ('voltage control' if args.control == 'voltage' else
               f'{args.control} control, {args.feedback} feedback')
    print(f'bldc_demo: {control}, {args.pwm} bridge, {args.scheme}, set-point {args.speed:.2f} '
          f'rad/s, load {load:.2f} N*m, {args.duration:g} s per mode, {where}'
          + (f', in ROS domain {domain} (this host only)' if domain is not None else ''),
          flush=True)
    out = args.output or Path('out') / f'demo-{datetime.now():%Y%m%d-%H%M%S}'
    if not args.in_process:
        out.mkdir(parents=True)
    analyses = []
    for hall_count, label in MODES:
        try:
            if domain is None:
                analyses.append(run_in_process(params, hall_count, label, args))
            else:
                analyses.append(run_over_ros(params, hall_count, label, args, load, out,
                                             domain))
        except FailedRunError as failure:
            print(f'    ! {failure}', flush=True)
            print(f'bldc_demo: the {label} run failed: no comparison, no report'
                  + ('' if domain is None else f' ({out} holds its log and bag)'),
                  file=sys.stderr, flush=True)
            return 1
    check_comparable([a.run for a in analyses])
    print()
    if any(a.figures is not None for a in analyses):
        print(text_table(comparison_rows(analyses)))
    for a in analyses:
        if 'saturated' in a.run.notes:
            print(f'  {a.run.label}: {a.run.notes["saturated"]}')
        for warning in a.warnings:
            print(f'  ! {a.run.label}: {warning}')
    print(headline(analyses))
    if not args.in_process or args.output is not None:
        notes = [where if args.in_process else
                 f'{where}, in ROS domain {domain}; bags {out.name}/3hall_bag and '
                 f'{out.name}/6hall_bag',
                 f'{control}; set-point {args.speed:.2f} rad/s, load {load:.2f} N*m, '
                 f'{args.pwm} bridge, {args.scheme}, {args.duration:g} s per mode']
        notes += [f'{a.run.label}: {a.run.notes["saturated"]}' for a in analyses
                  if 'saturated' in a.run.notes]
        out.mkdir(parents=True, exist_ok=True)
        path = write_report(analyses, out, title='3-Hall vs 6-Hall', notes=notes)
        print(f'report: {path}')
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        # Outside a run (the analysis, the report) a stop signal ends the demo with a word
        # too; during a run the launcher's handlers stop its processes first.
        with processes.raise_on_stop():
            return report(args)
    except (ParameterError, RunError) as exc:
        return user_error('bldc_demo', exc)
    except NoFreeDomainError as exc:
        print(f'bldc_demo: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        signum = processes.stop_signal_of(exc)
        during = getattr(exc, 'during', '')
        print(f'\nbldc_demo: stopped by {processes.signal_name(signum)}'
              + (f' during {during}; its processes are stopped' if during else ''),
              file=sys.stderr, flush=True)
        return processes.exit_code_of(signum)


if __name__ == '__main__':
    sys.exit(main())
