"""Real-time composed (the lock-step loop in one process, paced to the wall clock) against the
lock-step run it must equal, and against real time over two processes (the latency study).

At the rated point with 6 Halls, voltage mode, rate 1, for --seconds: the composed run's mean
torque and p-p ripple against the lock-step in-process run of the same configuration, its
pacing lag (median, p99, max, stops over 1 ms late), and its CPU per wall second; then the
current-regulated drive (control_mode current, the 20 kHz current loop) in two or more
composed processes at once (--drives), each keeping pace or not; then real time over two
processes, whose Hall-edge-to-gates latency shows why a stack should use the composed mode.

    .venv/bin/python tests/benchmarks/bench_realtime_composed.py [--seconds S] [--drives N]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
import numpy as np
from ros_isolation import Processes, ros_env  # noqa: E402

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams  # noqa: E402
from bldc_commutator_pkg.interface.lockstep import CommutatorSide  # noqa: E402
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process  # noqa: E402
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params  # noqa: E402

PY = sys.executable
COMPOSED = [PY, '-m', 'bldc_sim_pkg.nodes.composed']
PLANT = [PY, '-m', 'bldc_sim_pkg.nodes.plant_node']
COMMUTATOR = [PY, '-m', 'bldc_commutator_pkg.node.commutator_node']
RECORD = [PY, '-m', 'bldc_sim_pkg.cli.record']
SPEED = 167.55
LAG = re.compile(r'lag median (\d+) us, p99 (\d+) us, max (\d+) us, (\d+) stops over')
LATENCY = re.compile(r'Hall edge to applied gates: median (\d+) us, p99 (\d+) us')
WALL = re.compile(r'finished: ([\d.]+) s sim in ([\d.]+) s wall')


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def figures(torque: np.ndarray, t: np.ndarray, start: float) -> tuple[float, float]:
    keep = t >= start
    return float(torque[keep].mean()), float(np.ptp(torque[keep]))


def lockstep_reference(seconds: float) -> tuple[float, float]:
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=6, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(SPEED)
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=6)))
    run_in_process(lockstep, CommutatorSide(commutator), seconds)
    s = lockstep.plant.samples()
    return figures(s['torque'], s['t'], seconds / 2)


def composed_run(procs: Processes, seconds: float, extra: list[str], tag: str,
                 record: Path | None = None) -> subprocess.Popen:
    args = ['--ros-args', '-p', 'mode:=realtime', '-p', f'duration:={seconds}',
            '-r', f'__ns:=/{tag}', *extra]
    if record is not None:
        args += ['-p', 'telemetry_readers:=1']
    return procs.start(COMPOSED + args)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--drives', type=int, default=2, help='current-mode drives at once')
    args = ap.parse_args()
    print(f'load average at the start: {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    from bldc_commutator_pkg.interface.wire import decode_telemetry
    from bldc_sim_pkg.bag import open_bag
    work = Path(os.environ.get('TMPDIR', '/tmp')) / f'bench_rt_composed_{os.getpid()}'
    work.mkdir()
    with Processes() as procs:
        bag = work / 'voltage'
        recorder = procs.start(RECORD + ['--topics', '/v/telemetry', '-o', str(bag)])
        child = composed_run(procs, args.seconds, ['-p', f'speed_setpoint:={SPEED}'], 'v', bag)
        start_cpu = 0.0
        while child.poll() is None:
            try:
                start_cpu = cpu_seconds(child.pid)
            except OSError:
                break
            time.sleep(0.2)
        out = child.stdout.read() if child.stdout else ''
        Processes.stop(recorder)
    table = np.vstack([decode_telemetry(m.data)[1] for m in open_bag(bag).messages()])
    mean, pp = figures(table[:, 8], table[:, 0], args.seconds / 2)
    ref_mean, ref_pp = lockstep_reference(args.seconds)
    sim, wall = map(float, WALL.search(out).groups())
    lag = LAG.search(out).groups()
    print(f'6 Halls, voltage, rate 1, {args.seconds:g} s: composed real time mean {mean:.6f} '
          f'N m, p-p {pp:.6f} N m; lock-step {ref_mean:.6f}, {ref_pp:.6f} (differences '
          f'{100 * (mean / ref_mean - 1):+.4f} %, {100 * (pp / ref_pp - 1):+.4f} %)')
    print(f'  pacing lag median {lag[0]} us, p99 {lag[1]} us, max {lag[2]} us, {lag[3]} stops '
          f'over 1 ms late; CPU {100 * start_cpu / wall:.0f} % of a core ({sim:g} s sim in '
          f'{wall:.3f} s wall)')
    with Processes() as procs:
        children = [composed_run(procs, args.seconds, [
            '-p', 'control_mode:=current', '-p', 'current_feedback:=torque_estimate',
            '-p', f'speed_setpoint:={SPEED}', '-p', f'initial_speed:={SPEED}'], f'c{k}')
            for k in range(args.drives)]
        cpu = [0.0] * len(children)
        while any(child.poll() is None for child in children):
            for k, child in enumerate(children):
                with contextlib.suppress(OSError):        # it ended since poll()
                    cpu[k] = cpu_seconds(child.pid)
            time.sleep(0.2)
        outs = [child.stdout.read() if child.stdout else '' for child in children]
    for k, text in enumerate(outs):
        sim, wall = map(float, WALL.search(text).groups())
        lag = LAG.search(text).groups()
        print(f'current mode (20 kHz current loop), drive {k + 1} of {args.drives} at once: '
              f'{sim:g} s sim in {wall:.3f} s wall, lag median {lag[0]} us, p99 {lag[1]} us, '
              f'max {lag[2]} us, {lag[3]} stops over 1 ms late; CPU {100 * cpu[k] / wall:.0f} '
              f'% of a core')
    with Processes() as procs:
        procs.start(COMMUTATOR + ['--ros-args', '-p', f'speed_setpoint:={SPEED}',
                                  '-r', '__ns:=/two'], env=ros_env())
        plant = procs.start(PLANT + ['--ros-args', '-p', 'mode:=realtime',
                                     '-p', f'duration:={args.seconds}', '-r', '__ns:=/two'])
        plant.wait(timeout=600)
        text = plant.stdout.read() if plant.stdout else ''
    latency = LATENCY.search(text).groups()
    print(f'real time over two processes: Hall edge to applied gates median {latency[0]} us, '
          f'p99 {latency[1]} us (a 6-Hall sector lasts 780 us at the rated speed)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
