"""Make the reference bags: the two rated-point runs of bldc_demo, recorded over ROS 2.

    .venv/bin/python bags/make_reference_bags.py

Each run is the demo's (default motor, rated load 2 N*m, set-point 167.55 rad/s, averaged
bridge, H-PWM-L-ON, 0.6 s, plant and commutator as two processes in lock-step), recorded by
`bldc_bag record` with zstd chunks and only the topics the analysis and the replay read:
`/telemetry` (the 20 kHz samples, not downsampled), the two node descriptions, and the
lock-step traffic `/hall` and `/gates` (every stop and reply from stop 0 on: the plant starts
once the recorder, too, reads `hall`), so `bldc_bag replay` runs them into a fresh commutator.
The messages are bldc_interfaces' (HallStop, GateCommand, Telemetry); the bags made before it
are kept in tests/fixtures/legacy_bags/ for the legacy reader's tests. The figures table of
bags/README.md is then rewritten from the analysis of the new bags
(tests/analysis/test_reference_bags.py checks it against them). Existing bags are refused, as
everywhere: delete them first.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from bldc_sim_pkg.analysis.bag_source import run_from_bag
from bldc_sim_pkg.analysis.compare import analyse, comparison_rows, markdown_table
from bldc_sim_pkg.cli import demo

HERE = Path(__file__).parent
TOPICS = ('/telemetry', '/plant_description', '/commutator_description', '/hall', '/gates')
MARK_BEGIN, MARK_END = '<!-- figures: begin -->', '<!-- figures: end -->'


def record(hall_count: int, bag: Path, env: dict[str, str]) -> None:
    args = demo.parse_args(['--duration', '0.6'])
    params = demo.load_params()
    args.speed = params.rated_speed
    config = demo.launch_config(params, hall_count, args, params.rated_torque)
    config['plant']['telemetry_readers'] = 1        # start once the recorder listens
    config['plant']['hall_readers'] = 2             # the commutator and the recorder
    config_path = bag.with_suffix('.launch.yaml')
    config_path.write_text(json.dumps(config, indent=2) + '\n')
    recorder = subprocess.Popen([sys.executable, '-m', 'bldc_sim_pkg.cli.bag', 'record',
                                 '-o', str(bag), '--storage-preset-profile', 'zstd_fast',
                                 '--topics', *TOPICS], env=env, start_new_session=True)
    try:
        subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.launch', str(config_path)],
                       env=env, check=True, timeout=300)
        time.sleep(1.0)                               # the last telemetry batch arrives
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
        config_path.unlink()


def main() -> int:
    env = {**os.environ}
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    bags = {3: HERE / 'rated_3hall', 6: HERE / 'rated_6hall'}
    for hall_count, bag in bags.items():
        record(hall_count, bag, env)
    analyses = [analyse(run_from_bag(bag)) for bag in bags.values()]
    table = markdown_table(comparison_rows(analyses))
    readme = HERE / 'README.md'
    text = readme.read_text()
    begin, end = text.index(MARK_BEGIN) + len(MARK_BEGIN), text.index(MARK_END)
    readme.write_text(text[:begin] + '\n' + table + '\n' + text[end:])
    print(table)
    return 0


if __name__ == '__main__':
    sys.exit(main())
