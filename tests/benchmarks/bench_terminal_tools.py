"""What a command from the terminal costs until the drive applies it: `bldc_topic pub
speed_command ... --once` into a running lock-step drive (commutator_node and plant_node as
processes), timed from the tool's launch and from its 'publishing #1' line to the set-point
applied (the commutator's latched description with the new value, seen by a listener here);
and `bldc_param set bldc_commutator kp` from launch to its exit. In the same run, the floor any
rclpy tool pays: a Python that imports rclpy, creates a node and exits. Medians of --runs, with
the machine's load average.

    .venv/bin/python tests/benchmarks/bench_terminal_tools.py [--runs N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import helper_paths  # noqa: F401, E402  (the tests' helper folders on sys.path)
from node_harness import (  # noqa: E402
    COMMUTATOR,
    PLANT,
    Listener,
    Output,
    Processes,
    ros_env,
    use_isolated_ros_domain,
)

PY = sys.executable
TOPIC = [PY, '-m', 'bldc_sim_pkg.cli.topic']
PARAM = [PY, '-m', 'bldc_sim_pkg.cli.param']
FLOOR = [PY, '-c', 'import rclpy; rclpy.init(); n = rclpy.create_node("floor"); '
                   'n.destroy_node(); rclpy.shutdown()']


def ms(values: list[float]) -> str:
    return (f'median {statistics.median(values) * 1e3:7.1f} ms (min {min(values) * 1e3:.1f}, '
            f'max {max(values) * 1e3:.1f})')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=10, help='commands of each kind (default 10)')
    args = ap.parse_args()
    if args.runs < 1:
        ap.error('--runs must be at least 1')
    print(f'{os.cpu_count()} CPUs; load average at the start: '
          f'{" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    use_isolated_ros_domain()
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy.init()
    listener = Listener('terminal_bench_listener')
    applied: list[tuple[float, float]] = []          # (speed_setpoint, when seen)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.node.create_subscription(
        String, '/commutator_description',
        lambda m: applied.append((json.loads(m.data)['speed_setpoint'], time.monotonic())),
        latched)
    env = ros_env()
    launch_to_applied, publish_to_applied, param_set, floor = [], [], [], []
    try:
        with Processes() as procs:
            procs.start(COMMUTATOR + ['--ros-args', '-p', 'speed_setpoint:=150.0'])
            Output(procs.start(PLANT + ['--ros-args', '-p', 'duration:=0.0'])).wait_for(
                'lockstep run', timeout=300)
            listener.wait(lambda: any(v == 150.0 for v, _ in applied), 60, 'the commutator')
            for i in range(args.runs):
                speed = 120.0 + i
                launched = time.monotonic()
                pub = subprocess.Popen(TOPIC + ['pub', 'speed_command', 'std_msgs/msg/Float64',
                                                f'{{data: {speed}}}', '--once'],
                                       stdout=subprocess.PIPE, text=True, env=env)
                published = None
                assert pub.stdout is not None
                for line in pub.stdout:
                    if line.startswith('publishing #1: ') and published is None:
                        published = time.monotonic()
                if pub.wait(timeout=60) != 0 or published is None:
                    print(f'bldc_topic pub failed (exit {pub.returncode})')
                    return 1
                listener.wait(lambda s=speed: any(v == s for v, _ in applied), 60, 'applied')
                seen = next(t for v, t in applied if v == speed)
                launch_to_applied.append(seen - launched)
                publish_to_applied.append(seen - published)
                started = time.monotonic()
                done = subprocess.run(PARAM + ['set', 'bldc_commutator', 'kp', '0.002'],
                                      capture_output=True, text=True, env=env, timeout=60)
                if done.returncode != 0:
                    print(f'bldc_param set failed: {done.stderr.strip()}')
                    return 1
                param_set.append(time.monotonic() - started)
                started = time.monotonic()
                subprocess.run(FLOOR, capture_output=True, env=env, timeout=60, check=True)
                floor.append(time.monotonic() - started)
    finally:
        listener.close()
        rclpy.try_shutdown()
    print(f'bldc_topic pub, "publishing #1" to the set-point applied: {ms(publish_to_applied)}')
    print(f'bldc_topic pub, launch to the set-point applied:          {ms(launch_to_applied)}')
    print(f'bldc_param set kp, launch to exit:                        {ms(param_set)}')
    print(f'floor: python, import rclpy, a node, exit:                {ms(floor)}')
    print(f'pub launch-to-applied / floor: '
          f'{statistics.median(launch_to_applied) / statistics.median(floor):.2f}')
    print(f'load average at the end: {" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
