"""Closed-loop real-time factors over ROS 2: lock-step in two processes and composed in one.

Default motor, 6 and 3 Halls. Voltage mode: rated speed set-point, rated load. Current-regulated
(--control): torque mode with dc_link feedback on a fixed-speed plant at the rated speed,
asking the rated torque, and the cascade (current mode) with torque_estimate feedback at the
rated point, started at the rated speed; each with a round trip per current-loop tick and with
the delegated current loop (the plant's shadow runs the ticks between Hall edges). Prints for
each the real-time factor (sim seconds per wall second), stops and round trips (stops the plant
waited for; the others were answered by a prediction) per wall second and where the time per
stop goes: plant advance (with the shadow's ticks), publish (serialise and hand to DDS),
waiting for the answer (DDS both ways plus the commutator), the commutator's answer (its
update, predictions, replay of the ticks), and the serialisation per stop of the run's traffic
(bench_codec.py: the codec, rclpy's own messages, the layouts before bldc_interfaces). Best of
--repeats runs.

    .venv/bin/python tests/benchmarks/bench_nodes.py [--seconds S] [--current-seconds S]
        [--repeats N] [--hall-count 6 3] [--prediction-depth K]
        [--control voltage torque current]
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from typing import Any

import bench_codec  # noqa: E402
import bench_pingpong  # noqa: E402
import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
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
    CurrentLoopParams,
    SpeedLoopParams,
)
from bldc_commutator_pkg.interface.lockstep import CommutatorSide  # noqa: E402
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process  # noqa: E402
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params  # noqa: E402

# control -> (commutator parameters, plant parameters); the current modes at the rated point.
RATED_SPEED, RATED_TORQUE = 167.55, 2.0
Values = dict[str, Any]
CONTROLS: dict[str, tuple[Values, Values]] = {
    'voltage': ({'speed_setpoint': RATED_SPEED}, {}),
    'torque': ({'control_mode': 'torque', 'current_feedback': 'dc_link',
                'torque_setpoint': RATED_TORQUE},
               {'load_mode': 'fixed_speed', 'fixed_speed': RATED_SPEED}),
    'current': ({'control_mode': 'current', 'current_feedback': 'torque_estimate',
                 'speed_setpoint': RATED_SPEED}, {'initial_speed': RATED_SPEED}),
}
FINISH = re.compile(r'finished: ([\d.]+) s sim in ([\d.]+) s wall \(RTF ([\d.]+)\), (\d+) stops, '
                    r'(\d+) round trips; per stop: plant (\d+) us, publish (\d+) us, waiting '
                    r'for the reply (\d+) us')


def in_process(seconds: float, halls: int, control: str = 'voltage',
               delegate: bool = False) -> dict[str, float]:
    commutator_params, plant_params = CONTROLS[control]
    params = load_params(overrides_from='bench', **plant_params)
    current = CurrentLoopParams(
        control_mode=commutator_params.get('control_mode', 'voltage'),
        current_feedback=commutator_params.get('current_feedback', 'dc_link'))
    commutator = Commutator(CommutatorParams(hall_count=halls, pole_pairs=params.pole_pairs),
                            SpeedLoopParams(), current_loop=current)
    if control == 'torque':
        commutator.set_torque(commutator_params['torque_setpoint'])
    else:
        commutator.set_speed(commutator_params['speed_setpoint'])
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=halls)),
                             delegation=delegate)
    side = CommutatorSide(commutator, delegate=delegate)
    run_in_process(lockstep, side, 0.01)                 # compile
    t0 = time.perf_counter()
    stops = run_in_process(lockstep, side, 0.01 + seconds)
    wall = time.perf_counter() - t0
    return {'rtf': seconds / wall, 'stops_per_s': stops / wall}


def serialisation_us() -> dict[str, float]:
    """us per stop of the rated-point run's traffic, encoded and decoded on both sides."""
    sent, replies, stops = bench_codec.traffic()
    found = {
        'codec': bench_codec.best(3, lambda: bench_codec.with_codec(sent, replies)),
        'rclpy messages': bench_codec.best(3, lambda: bench_codec.with_rclpy(sent, replies))}
    old = bench_codec.old_wire(bench_codec.BEFORE)
    if old is not None:
        found['before bldc_interfaces'] = bench_codec.best(
            3, lambda: bench_codec.with_old(old, sent, replies))
    return {name: 1e6 * seconds / stops for name, seconds in found.items()}


def ros_run(listener: Listener, seconds: float, composed: bool, halls: int,
            depth: int, control: str = 'voltage', delegate: bool = True) -> dict[str, float]:
    from diagnostic_msgs.msg import DiagnosticArray

    from bldc_interfaces.msg import Telemetry
    if '/diagnostics' not in listener.messages:
        listener.subscribe(DiagnosticArray, '/diagnostics')
        # The plant starts once this reads its telemetry, so the listener has discovered the
        # run's publishers and gets the commutator's last diagnostics even from a short run.
        listener.subscribe(Telemetry, 'telemetry')
    diagnostics = listener.messages['/diagnostics']
    diagnostics.clear()
    commutator_params, plant_params = CONTROLS[control]
    in_plant = str(delegate).lower()
    plant_args = ['--ros-args', '-p', f'duration:={seconds}', '-p', f'hall_count:={halls}',
                  '-p', 'telemetry_readers:=1']
    commutator_args = ['-p', f'prediction_depth:={depth}', '-p', 'diagnostics_period:=0.2',
                       '-p', f'current_loop_in_plant:={in_plant}']
    for args, pairs in ((plant_args, plant_params), (commutator_args, commutator_params)):
        for name, value in pairs.items():
            args += ['-p', f'{name}:={value}']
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
    update_us = round_trip_us = float('nan')
    for msg in reversed(diagnostics):      # the commutator's last (composed: sent at the end)
        values = {kv.key: kv.value for kv in msg.status[0].values}
        if 'update_time [us]' in values and values['updates'] != '0':
            update_us = float(values['update_time [us]'])
            break
    for msg in reversed(diagnostics):      # the plant's last: its round trips
        values = {kv.key: kv.value for kv in msg.status[0].values}
        if 'round_trip_median [us]' in values:
            round_trip_us = float(values['round_trip_median [us]'])
            break
    return {'rtf': float(rtf), 'stops_per_s': int(stops) / float(wall),
            'trips_per_s': int(trips) / float(wall),
            'plant_us': float(plant_us), 'publish_us': float(publish_us),
            'wait_us': float(wait_us), 'commutator_update_us': update_us,
            'round_trip_us': round_trip_us}


def print_ros(listener: Listener, args, halls: int, control: str, seconds: float,
              delegate: bool, label: str, reference: float, floor_us: float) -> None:
    for composed, name in ((False, 'two processes'), (True, 'composed')):
        runs = [ros_run(listener, seconds, composed, halls, args.prediction_depth, control,
                        delegate) for _ in range(args.repeats)]
        best = max(runs, key=lambda r: r['rtf'])
        each = ', '.join(f'{r["rtf"]:.2f}' for r in runs)
        trip = ('' if composed else
                f'; round trip median {best["round_trip_us"]:.0f} us = '
                f'{best["round_trip_us"] / floor_us:.2f} x the ping-pong floor, '
                f'{(best["round_trip_us"] - best["commutator_update_us"]) / floor_us:.2f} x '
                'without the commutator\'s update')
        print(f'{halls} Halls, {control}, {name}, {label}: RTF {best["rtf"]:.3g} (runs: '
              f'{each}) = {best["rtf"] / reference:.2f} of in-process, '
              f'{best["stops_per_s"]:.0f} stops/s, {best["trips_per_s"]:.0f} round '
              f'trips/s; per stop: plant {best["plant_us"]:.0f} us, publish '
              f'{best["publish_us"]:.0f} us, waiting {best["wait_us"]:.0f} us (of which the '
              f'commutator\'s reply {best["commutator_update_us"]:.0f} us){trip}', flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=2.0,
                    help='sim time per voltage-mode run (default 2)')
    ap.add_argument('--current-seconds', type=float, default=0.5,
                    help='sim time per current- or torque-mode run (default 0.5)')
    ap.add_argument('--repeats', type=int, default=3, help='runs per mode, best kept')
    ap.add_argument('--hall-count', type=int, nargs='+', default=[6, 3], choices=(3, 6))
    ap.add_argument('--prediction-depth', type=int, default=4,
                    help='commutator prediction_depth (0: a round trip per stop)')
    ap.add_argument('--control', nargs='+', default=list(CONTROLS), choices=tuple(CONTROLS))
    args = ap.parse_args()
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    listener = Listener('bench_listener')
    try:
        print(f'load average at the start: {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
        ser = serialisation_us()
        print('serialisation per stop of the rated run (CPU time): ' +
              ', '.join(f'{k} {v:.1f} us' for k, v in ser.items()))
        floors = {method: min((bench_pingpong.measure(method, 3000) for _ in range(5)),
                          key=lambda r: r['median_us']) for method in ('waitset', 'executor')}
        floor_us = floors['waitset']['median_us']
        print('ping-pong floor (two bare rclpy processes, the same messages and QoS): '
              + ', '.join(f'{m} median {f["median_us"]:.0f} us, p99 {f["p99_us"]:.0f} us'
                          for m, f in floors.items()), flush=True)
        for control in args.control:
            seconds = args.seconds if control == 'voltage' else args.current_seconds
            for halls in args.hall_count:
                paths = ([(False, f'prediction_depth {args.prediction_depth}')]
                         if control == 'voltage' else
                         [(False, 'a round trip per tick'), (True, 'delegated current loop')])
                for delegate, label in paths:
                    ref = in_process(seconds, halls, control, delegate)
                    print(f'{halls} Halls, {control}, in-process lock-step logic (no ROS), '
                          f'{label}: RTF {ref["rtf"]:.2f}, {ref["stops_per_s"]:.0f} stops/s',
                          flush=True)
                    print_ros(listener, args, halls, control, seconds, delegate, label,
                              ref['rtf'], floor_us)
    finally:
        listener.close()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
