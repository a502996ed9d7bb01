"""bldc_map: where 6 Halls help. Both commutation modes over a speed x load grid (in-process
closed loops, the same physics and commutator as the nodes), the p-p ripple change as a map
with the Ud = 4E boundary, and the points where a mode could not do what was asked."""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import numpy as np

from bldc_commutator_pkg.interface.specs import Spec

from ..analysis import sweep
from ..argtypes import OneLineParser, spec_rule, spec_value, user_error
from ..plant import ParameterError, load_params
from . import processes
from .options import add_control_options, add_output, check_control_options

MAX_POINTS = 2000
WORKERS = Spec('workers', '-', 'local processes', kind=int, default=os.cpu_count() or 1,
                low=1, high=256)


def grid_spec(text: str) -> list[float]:
    """'A:B:N' (N values from A to B) or 'x,y,z'."""
    try:
        if ':' in text:
            low, high, count = text.split(':')
            n = int(count)
            if n < 1 or n > 100:
                raise ValueError
            start, stop = float(low), float(high)
            finite = np.isfinite(start) and np.isfinite(stop)     # else refused below
            values = np.linspace(start, stop, n) if finite else np.array([start, stop])
        else:
            values = np.array([float(v) for v in text.split(',')])
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected A:B:N (N in 1..100) or a comma-separated '
                                         f'list of numbers, got {text!r}') from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f'values must be finite, got {text!r}')
    return [float(round(v, 6)) for v in values]


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = OneLineParser(prog='bldc_map', description=__doc__)
    ap.add_argument('--speeds', type=grid_spec, default=None,
                    help='speed set-points [rad/s], A:B:N or a list (default: 8 from 5 %% to '
                         '95 %% of the no-load speed Ud/(2 ke))')
    ap.add_argument('--loads', type=grid_spec, default=None,
                    help='constant loads [N*m], A:B:N or a list (default: 0 to 1.5 x rated, 7)')
    add_control_options(ap, speed='the point\'s speed')
    ap.add_argument('--motor', default=None, help='motor parameter file (default: the '
                    'packaged default motor)')
    ap.add_argument('--workers', type=spec_value(WORKERS), default=WORKERS.default,
                    help=f'local processes, {WORKERS.range_text()} (default: the CPU count)')
    ap.add_argument('--scheduler', default=None,
                    help='Dask scheduler address (tcp://host:8786): run the points there')
    add_output(ap, 'folder for map.png, map.csv and map.md, replacing those there (default '
               'out/map)', default=Path('out/map'), old=('--out',))
    args = ap.parse_args(argv)
    check_control_options(ap, args)
    check_grid(ap, args)
    return args


def check_grid(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Every speed and load in the ranges of the node parameters they stand for: the
    commutator's speed set-point, the plant's load torque (in torque mode also the torque the
    commutator is commanded)."""
    from bldc_commutator_pkg.control.drive import COMMUTATOR_NODE_SPECS

    from ..plant.params import SPECS_BY_NAME
    checks = [('--speeds', args.speeds, COMMUTATOR_NODE_SPECS['speed_setpoint'], 'commutator'),
              ('--loads', args.loads, SPECS_BY_NAME['load_torque'], 'plant')]
    if args.control == 'torque':
        checks.append(('--loads', args.loads, COMMUTATOR_NODE_SPECS['torque_setpoint'],
                       'commutator'))
    for flag, values, spec, owner in checks:
        for value in values or ():
            rule = spec_rule(spec, value, owner)
            if rule:
                ap.error(f'argument {flag}: each {rule}, got {value:g}')


def control_label(control: str, feedback: str) -> str:
    """'voltage control', 'current control (dc_link feedback)', ..."""
    return f'{control} control' + (f' ({feedback} feedback)' if feedback else '')


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        params = load_params(args.motor)
    except ParameterError as exc:
        return user_error('bldc_map', exc)
    no_load = params.bus_voltage / (2.0 * params.ke)
    speeds = args.speeds or [float(round(v, 2)) for v in np.linspace(0.05, 0.95, 8) * no_load]
    loads = args.loads or [float(round(v, 3)) for v in
                           np.linspace(0.0, 1.5, 7) * params.rated_torque]
    points = sweep.grid(speeds, loads, args.control, args.feedback)
    label = control_label(args.control, args.feedback)
    if len(points) > MAX_POINTS:
        return user_error('bldc_map', f'{len(points)} runs asked for; at most {MAX_POINTS}')
    where = f'Dask at {args.scheduler}' if args.scheduler else f'{args.workers} local processes'
    print(f'bldc_map: {len(speeds)} speeds x {len(loads)} loads x 2 modes = {len(points)} '
          f'closed loops on {where}, {label}')
    started = time.monotonic()
    try:
        with processes.raise_on_stop():
            if args.scheduler:
                results = sweep.run_dask(points, args.scheduler, args.motor,
                                         sweep.stderr_progress)
            else:
                # Each worker dies with this process, however it ends; a Ctrl-C is this
                # process's to handle: it stops the workers.
                results = sweep.run_local(points, args.workers, args.motor,
                                          sweep.stderr_progress,
                                          initializer=processes.tie_worker,
                                          initargs=(os.getpid(),))
    except KeyboardInterrupt as exc:
        signum = processes.stop_signal_of(exc)
        print(f'\nbldc_map: stopped by {processes.signal_name(signum)}'
              + ('' if args.scheduler else '; its workers are stopped'), file=sys.stderr)
        return processes.exit_code_of(signum)
    except (RuntimeError, OSError) as exc:
        return user_error('bldc_map', exc)
    found = sweep.cells(results)
    args.output.mkdir(parents=True, exist_ok=True)
    write_csv(results, args.output / 'map.csv')
    from ..analysis import plots
    boundary = params.bus_voltage / (4.0 * params.ke)
    plots.ripple_map(found, speeds, loads, boundary, args.output / 'map.png', label)
    lines = list(sweep.summary(found))
    lines.insert(1, f'Ud = 4E at {boundary:.1f} rad/s: the high-speed region (Ud < 4E) is to '
                    'its right')
    if args.control == 'torque':
        lines.insert(2, 'torque control: at each point the current loop is commanded the '
                        'load torque on a fixed-speed plant at the point\'s speed (the speed '
                        'is imposed, not what the load line gives)')
    if args.control != 'voltage':
        lines.insert(2, 'saturated commutations (current loop at the full duty) over the '
                        'measured window, 3-Hall / 6-Hall: ' + ', '.join(
                            f'{c.speed:.0f} rad/s {c.load:.2f} N*m '
                            f'{c.three.get("saturated_commutations", "-")}/'
                            f'{c.three.get("commutations", "-")} and '
                            f'{c.six.get("saturated_commutations", "-")}/'
                            f'{c.six.get("commutations", "-")}' for c in found))
    (args.output / 'map.md').write_text(
        f'# Where 6 Halls help: {label}\n\n' + '\n'.join(f'- {line}' for line in lines) +
        '\n\nSweeps run the in-process closed loop (bldc_sim_pkg.cosim.closed_loop): the same '
        'plant and commutator libraries as the ROS nodes, which the node tests check for '
        'equality.\n'
        '\n![map](map.png)\n')
    print('\n'.join(lines))
    print(f'wrote {args.output / "map.png"}, map.csv and map.md '
          f'({time.monotonic() - started:.0f} s)')
    return 0


def write_csv(results: list[dict], path: Path) -> None:
    names = sorted({k for r in results for k in r}, key=lambda k: (k not in (
        'speed', 'load', 'hall_count', 'control', 'feedback', 'valid', 'problem'), k))
    with path.open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=names)
        writer.writeheader()
        for r in sorted(results, key=lambda r: (r['speed'], r['load'], r['hall_count'])):
            writer.writerow(r)


if __name__ == '__main__':
    sys.exit(main())
