"""Closed-loop real-time factors over ROS 2: lock-step in two processes and composed in one.

Default motor, rated speed set-point, rated load, 6 and 3 Halls. Prints for each mode the
real-time factor (sim seconds per wall second), stops and round trips (stops the plant waited
for; the others were answered by a prediction) per wall second and where the time per stop
goes: plant advance, publish (serialise and hand to DDS), waiting for the answer (DDS both ways
plus the commutator), the commutator's update (with its predictions), and the serialisation.

    .venv/bin/python tests/benchmarks/bench_nodes.py [--seconds S] [--repeats N]
        [--hall-count 6 3] [--prediction-depth K]
"""

from __future__ import annotations

import argparse
import re
import sys
import time
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))

from node_harness import (  # noqa: E402
    COMMUTATOR,
    COMPOSED,
    PLANT,
    Listener,
    Output,
    Processes,
    use_isolated_ros_domain,
)

from bldc_commutator_pkg import (  # noqa: E402
    Commutator,
    CommutatorParams,
    SpeedLoopParams,
    protocol,  # noqa: E402
)
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process  # noqa: E402
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params  # noqa: E402

FINISH = re.compile(r'finished: ([\d.]+) s sim in ([\d.]+) s wall \(RTF ([\d.]+)\), (\d+) stops, '
                    r'(\d+) round trips; per stop: plant (\d+) us, publish (\d+) us, waiting '
                    r'for the answer (\d+) us')


def in_process(seconds: float, halls: int) -> dict[str, float]:
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=halls, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(params.rated_speed)
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=halls)))
    run_in_process(lockstep, commutator, 0.01)                 # compile
    t0 = time.perf_counter()
    stops = run_in_process(lockstep, commutator, 0.01 + seconds)
    wall = time.perf_counter() - t0
    return {'rtf': seconds / wall, 'stops_per_s': stops / wall}


def serialisation_us() -> dict[str, float]:
    hall, gates = protocol.HallEncoder(6), protocol.GatesEncoder()
    raw_hall = hall.encode(123456789, 0b101011, 99)
    raw_gates = gates.encode([0.8, 0, 0, 0, 0, 1], 99, 123456789, 123456000)
    n = 20000
    return {name: 1e6 * timeit.timeit(fn, number=n) / n for name, fn in (
        ('hall encode', lambda: hall.encode(123456789, 0b101011, 99)),
        ('hall decode', lambda: protocol.decode_joint_state(raw_hall)),
        ('gates encode', lambda: gates.encode([0.8, 0, 0, 0, 0, 1], 99, 123456789, 1)),
        ('gates decode', lambda: protocol.decode_float64_array(raw_gates)))}


def ros_run(listener: Listener, seconds: float, composed: bool, halls: int,
            depth: int) -> dict[str, float]:
    from diagnostic_msgs.msg import DiagnosticArray
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics')
    diagnostics.clear()
    plant_args = ['--ros-args', '-p', f'duration:={seconds}', '-p', f'hall_count:={halls}']
    commutator_args = ['-p', 'speed_setpoint:=167.55', '-p', f'prediction_depth:={depth}',
                       '-p', 'diagnostics_period:=0.2']
    with Processes() as procs:
        if composed:
            child = procs.start(COMPOSED + plant_args + commutator_args)
        else:
            procs.start(COMMUTATOR + ['--ros-args', '-p', f'hall_count:={halls}',
                                      *commutator_args])
            child = procs.start(PLANT + plant_args)
        out = Output(child)
        if child.wait(timeout=600) != 0:
            raise RuntimeError(out.text())
        line = out.wait_for('finished')
        time.sleep(0.3)
    found = FINISH.search(line)
    assert found is not None, line
    sim, wall, rtf, stops, trips, plant_us, publish_us, wait_us = found.groups()
    update_us = float('nan')
    for msg in reversed(diagnostics):
        values = {kv.key: kv.value for kv in msg.status[0].values}
        if 'update_time [us]' in values:
            update_us = float(values['update_time [us]'])
            break
    return {'rtf': float(rtf), 'stops_per_s': int(stops) / float(wall),
            'trips_per_s': int(trips) / float(wall),
            'plant_us': float(plant_us), 'publish_us': float(publish_us),
            'wait_us': float(wait_us), 'commutator_update_us': update_us}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=2.0, help='sim time per run (default 2)')
    ap.add_argument('--repeats', type=int, default=3, help='runs per mode, best kept')
    ap.add_argument('--hall-count', type=int, nargs='+', default=[6, 3], choices=(3, 6))
    ap.add_argument('--prediction-depth', type=int, default=8,
                    help='commutator prediction_depth (0: a round trip per stop)')
    args = ap.parse_args()
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    listener = Listener('bench_listener')
    try:
        ser = serialisation_us()
        print('serialisation per message: ' +
              ', '.join(f'{k} {v:.1f} us' for k, v in ser.items()))
        for halls in args.hall_count:
            ref = in_process(args.seconds, halls)
            print(f'{halls} Halls, in-process lock-step logic (no ROS): RTF {ref["rtf"]:.2f}, '
                    f'{ref["stops_per_s"]:.0f} stops/s')
            for composed, name in ((False, 'two processes, lock-step'),
                                     (True, 'composed (one process, EventsExecutor)')):
                runs = [ros_run(listener, args.seconds, composed, halls, args.prediction_depth)
                        for _ in range(args.repeats)]
                best = max(runs, key=lambda r: r['rtf'])
                each = ', '.join(f'{r["rtf"]:.2f}' for r in runs)
                print(f'{halls} Halls, {name}, prediction_depth {args.prediction_depth}: RTF '
                      f'{best["rtf"]:.2f} (runs: {each}), {best["stops_per_s"]:.0f} stops/s, '
                      f'{best["trips_per_s"]:.0f} round trips/s; per stop: plant '
                      f'{best["plant_us"]:.0f} us, publish {best["publish_us"]:.0f} us, waiting '
                      f'{best["wait_us"]:.0f} us (of which commutator update '
                      f'{best["commutator_update_us"]:.0f} us)')
    finally:
        listener.close()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
