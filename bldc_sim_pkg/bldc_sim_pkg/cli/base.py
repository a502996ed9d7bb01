"""bldc_base: the differential-drive base drives a square from a scripted cmd_vel sequence.

Each side at --speed, a pause, a left turn of 90 deg in place at --turn-rate, a pause; cmd_vel
sent every 0.1 s of sim time, as a ROS stack would. The base (docs/base.md) runs in this
process: two wheel drives, each the default motor with the robot's reflected load, each
commutated by its own commutator (the libraries base_node runs), advanced chunk by chunk.
Printed: the odometry at each corner and at the end against the ideal square (the base's
kinematics alone: a held cmd_vel of v for T moves v T), and each wheel's torque ripple on the
straight sides (per electrical period, from the 20 kHz samples, and as joint_states' effort
shows it). -o DIR writes odom.csv, joint_states.csv and corners.csv. --urdf FILE writes the
base's robot model (what base_node publishes on robot_description, at the defaults) instead.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..argtypes import OneLineParser, at_most, positive_float, user_error
from ..plant import SAMPLE_COLUMNS, ParameterError, PlantError
from .options import add_output
from .stopping import INTERRUPTED, interruptible

CMD_PERIOD = 0.1          # s of sim time between cmd_vel messages
SETTLE = 0.3              # s after a side's ramp up before its ripple is taken
COLUMNS = [SAMPLE_COLUMNS.index(n) for n in ('t', 'torque', 'theta_e', 'omega_m')]


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = OneLineParser(prog='bldc_base', description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--side', type=at_most(positive_float, 100.0), default=1.0,
                    help='side of the square [m] (default 1)')
    ap.add_argument('--speed', type=positive_float, default=0.5,
                    help='speed along the sides [m/s] (default 0.5; at most the base\'s '
                         'linear_x_max_velocity, 1)')
    ap.add_argument('--turn-rate', type=positive_float, default=1.0,
                    help='yaw rate of the turns [rad/s] (default 1; at most '
                         'angular_z_max_velocity, 2)')
    ap.add_argument('--pause', type=positive_float, default=1.0,
                    help='stop after each side and each turn [s] (default 1; at least the '
                         'ramp down, speed / linear_x_max_acceleration)')
    ap.add_argument('--hall-count', type=int, choices=(3, 6), default=6,
                    help='Hall sensors of both wheels: 3 (6-state) or 6 (12-state, default)')
    ap.add_argument('--chunk', type=positive_float, default=None,
                    help='sim time between the base\'s load updates [s] (default 0.001)')
    add_output(ap, 'folder for odom.csv, joint_states.csv and corners.csv (an existing '
               'folder is refused)')
    ap.add_argument('--urdf', type=Path, metavar='FILE', default=None,
                    help='write the base\'s URDF (the robot_description base_node publishes, '
                         'at the defaults) to FILE and exit, running nothing')
    args = ap.parse_args(argv)
    if args.urdf is not None:
        if args.urdf.is_dir() or not args.urdf.parent.is_dir():
            ap.error(f'argument --urdf: {args.urdf} is not a file in an existing folder')
        return args
    from ..base import BaseParams
    base = BaseParams()
    if args.speed > base.linear_x_max_velocity:
        ap.error(f'argument --speed: at most linear_x_max_velocity = '
                 f'{base.linear_x_max_velocity:g} m/s, got {args.speed:g}')
    if args.turn_rate > base.angular_z_max_velocity:
        ap.error(f'argument --turn-rate: at most angular_z_max_velocity = '
                 f'{base.angular_z_max_velocity:g} rad/s, got {args.turn_rate:g}')
    ramp = max(args.speed / base.linear_x_max_acceleration,
               args.turn_rate / base.angular_z_max_acceleration)
    if args.pause < ramp:
        ap.error(f'argument --pause: at least the ramp down, {ramp:g} s, got {args.pause:g}')
    # held for at least its ramp, a cmd_vel moves v T (a trapezoid): the ideal square's sides
    if args.side / args.speed < args.speed / base.linear_x_max_acceleration:
        ap.error(f'argument --side: at least speed^2 / linear_x_max_acceleration = '
                 f'{args.speed ** 2 / base.linear_x_max_acceleration:g} m at {args.speed:g} '
                 f'm/s (the side must outlast the ramp up), got {args.side:g}')
    if 0.5 * math.pi / args.turn_rate < args.turn_rate / base.angular_z_max_acceleration:
        ap.error(f'argument --turn-rate: at most sqrt(pi/2 x angular_z_max_acceleration) = '
                 f'{math.sqrt(0.5 * math.pi * base.angular_z_max_acceleration):.4g} rad/s (the '
                 f'turn must outlast its ramp up), got {args.turn_rate:g}')
    if args.output is not None and args.output.exists():
        ap.error(f'argument -o/--output: {args.output} exists (give a new folder)')
    return args


class Recorder:
    """BaseRun's outputs kept: odom and joint_states rows, log lines printed."""

    def __init__(self) -> None:
        self.odom_rows: list[tuple[float, ...]] = []
        self.joint_rows: list[tuple[float, ...]] = []

    def joint_states(self, state: Any) -> None:
        self.joint_rows.append((state.t, *(w.position for w in state.wheels),
                            *(w.velocity for w in state.wheels),
                            *(w.effort for w in state.wheels)))

    def odom(self, state: Any) -> None:
        self.odom_rows.append((state.t, state.x, state.y, state.yaw, state.v, state.w))

    def status(self) -> None:
        pass

    def log(self, level: str, text: str) -> None:
        if level != 'ok':
            print(f'  [{level}] {text}', flush=True)


def ripple(samples: np.ndarray, joints: np.ndarray, windows: list[tuple[float, float]],
           wheel: int, gear: float) -> dict[str, float]:
    """A wheel's torque figures over the cruise windows: mean motor torque, the per-period
    p-p median (motor, 20 kHz), and the median over the windows of joint_states' effort p-p
    (at the wheel)."""
    from ..analysis.metrics import per_period_peak_to_peak
    t, torque, theta = samples[:, 0], samples[:, 1], samples[:, 2]
    pps, means, effort_pps = [], [], []
    for a, b in windows:
        keep = (t >= a) & (t <= b)
        pps.append(per_period_peak_to_peak(t[keep], torque[keep], theta[keep]))
        means.append(torque[keep].mean())
        inside = (joints[:, 0] >= a) & (joints[:, 0] <= b)
        effort = joints[inside, 5 + wheel]
        if effort.size:
            effort_pps.append(effort.max() - effort.min())
    pp = float(np.median(np.concatenate(pps)))
    return {'mean': float(np.mean(means)), 'pp': pp, 'pp_wheel': gear * pp,
            'effort_pp': float(np.median(effort_pps)) if effort_pps else math.nan}


def _z(value: float) -> float:
    """value with a rounding residue of zero (and -0.0) printed as 0."""
    return round(value, 9) + 0.0


def write_csv(path: Path, header: list[str], rows: Sequence[tuple[float, ...]]) -> None:
    with path.open('w', newline='') as f:
        out = csv.writer(f)
        out.writerow(header)
        out.writerows([f'{v:.9g}' for v in row] for row in rows)


@interruptible
def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from ..base import BaseParams, BaseRun, RunOptions, default_drive
    if args.urdf is not None:
        from ..base.urdf import robot_description
        args.urdf.write_text(robot_description(BaseParams()))
        print(f'wrote {args.urdf}')
        return 0
    from ..base.script import drive, ideal_poses, square
    base = BaseParams()
    try:
        options = RunOptions(rate=0.0) if args.chunk is None else RunOptions(
            rate=0.0, chunk=args.chunk)
    except ParameterError as exc:
        return user_error('bldc_base', f'argument --chunk: {exc}')
    recorder = Recorder()
    kept: list[list[np.ndarray]] = [[], []]

    def keep(wheel: int, rows: np.ndarray) -> None:
        kept[wheel].append(rows[:, COLUMNS])
    drives = [default_drive(hall_count=args.hall_count) for _ in range(2)]
    run = BaseRun(drives[0], drives[1], base, options=options, outputs=recorder,
                  sample_sink=keep)
    segments = square(args.side, args.speed, args.turn_rate, args.pause)
    load = run.load
    print(f'bldc_base: a {args.side:g} m square at {args.speed:g} m/s, turning left at '
          f'{args.turn_rate:g} rad/s, {args.pause:g} s pauses, in process; {base.mass:g} kg, '
          f'I_z {base.yaw_inertia:g} kg*m^2, r {base.wheel_radius:g} m, W '
          f'{base.wheel_separation:g} m, G {base.gear_ratio:g}; per motor: + '
          f'{load.motor_inertia:.3g} kg*m^2 (rotor {run.motor.inertia:g}), Coulomb '
          f'{load.motor_coulomb:.3g} N*m; {args.hall_count} Halls, chunk '
          f'{run.opts.chunk * 1e3:g} ms', flush=True)
    wall0 = time.perf_counter()
    try:
        poses = drive(run, segments, CMD_PERIOD)
    except PlantError as exc:
        return user_error('bldc_base', exc)
    except KeyboardInterrupt:                        # Ctrl-C or SIGTERM: where it got to
        print(f'bldc_base: stopped after {run.t:g} s of sim time '
              f'({time.perf_counter() - wall0:.1f} s wall), before the square was done')
        return INTERRUPTED
    wall = time.perf_counter() - wall0
    if run.state == 'fault':
        print(f'bldc_base: the run ended at a fault: {run.reason}', file=sys.stderr)
        return 1
    ideal = ideal_poses(segments)
    rows = []
    print(f'{run.t:g} s of sim time in {wall:.1f} s wall (RTF {run.t / wall:.3g})\n')
    print('where                  t [s]    x [m]    y [m]  yaw [deg]   ideal x  ideal y  '
          'ideal yaw   position error [mm]  heading error [mrad]')
    for seg, got, want in zip(segments, poses, ideal, strict=True):
        if not seg.label.startswith(('corner', 'after turn')):
            continue
        label = seg.label.replace('corner', 'corner, stopped')
        error = math.hypot(got.x - want.x, got.y - want.y)
        heading = got.heading - want.heading
        rows.append((got.t, got.x, got.y, got.heading, want.x, want.y, want.heading,
                     error, heading))
        print(f'{label:20s} {got.t:7.2f} {_z(got.x):8.4f} {_z(got.y):8.4f} '
              f'{math.degrees(got.heading):10.3f} {_z(want.x):9.4f} {_z(want.y):8.4f} '
              f'{math.degrees(want.heading):10.3f} {1e3 * error:21.2f} {1e3 * heading:21.2f}')
    end = rows[-1]
    print(f'\nback at the start: position error {1e3 * end[7]:.2f} mm, heading error '
          f'{1e3 * end[8]:.2f} mrad ({math.degrees(end[8]):.3f} deg)')
    # the straight sides at cruise: from the ramp up plus SETTLE to the end of the hold
    windows, t = [], 0.0
    for seg in segments:
        if seg.v:
            windows.append((t + seg.v / base.linear_x_max_acceleration + SETTLE,
                            t + seg.duration))
        t += seg.duration
    joints = np.asarray(recorder.joint_rows)
    print(f'\ntorque on the straight sides at cruise ({len(windows)} windows, '
          f'{args.speed:g} m/s: motor {args.speed / base.wheel_radius * base.gear_ratio:.1f} '
          'rad/s)')
    print('wheel         mean motor torque [N*m]  p-p per el. period, motor [N*m]  '
          'at the wheel [N*m]  joint_states effort p-p [N*m]')
    for index, name in enumerate(('left', 'right')):
        fig = ripple(np.vstack(kept[index]), joints, windows, index, base.gear_ratio)
        print(f'{name:13s} {fig["mean"]:23.4f} {fig["pp"]:32.4f} {fig["pp_wheel"]:19.3f} '
              f'{fig["effort_pp"]:30.3f}')
    order = 2 * args.hall_count              # commutations per electrical period
    omega = args.speed / base.wheel_radius * base.gear_ratio
    print(f'(joint_states, at {run.opts.joint_states_rate:g} Hz, sample a ripple at {order} x '
          f'the electrical frequency, {order * run.motor.pole_pairs * omega / (2 * math.pi):.0f}'
          ' Hz here; the 20 kHz figure is the drive\'s own, as docs/analysis.md takes it)')
    if args.output is not None:
        out = args.output
        out.mkdir(parents=True)
        write_csv(out / 'odom.csv', ['t', 'x', 'y', 'yaw', 'v', 'w'], recorder.odom_rows)
        write_csv(out / 'joint_states.csv',
                  ['t', 'left_position', 'right_position', 'left_velocity', 'right_velocity',
                   'left_effort', 'right_effort'], recorder.joint_rows)
        write_csv(out / 'corners.csv',
                  ['t', 'x', 'y', 'heading', 'ideal_x', 'ideal_y', 'ideal_heading',
                   'position_error', 'heading_error'], rows)
        print(f'wrote {out}/odom.csv, joint_states.csv, corners.csv')
    return 0


if __name__ == '__main__':
    sys.exit(main())
