"""The main job end to end: bldc_demo over ROS 2 (two processes in lock-step per mode, each run
recorded), the bags analysed, the report written; the figures equal the in-process loop's."""

import subprocess
import sys

import pytest
from ros_isolation import ros_env

from bldc_sim_pkg.analysis.bag_source import run_from_bag
from bldc_sim_pkg.analysis.compare import analyse
from bldc_sim_pkg.cli import demo


def test_the_demo_over_ros_records_compares_and_reports(tmp_path):
    out = tmp_path / 'demo'
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.demo', '--duration', '0.45',
                           '-o', str(out)], capture_output=True, text=True, timeout=300,
                          env=ros_env())
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'over ROS 2 (lock-step, two processes)' in done.stdout
    assert 'p-p ripple 6-Hall vs 3-Hall: -15.' in done.stdout and '!' not in done.stdout
    report = (out / 'report.md').read_text()
    assert 'eq. 9 x I' in report and (out / 'torque_vs_angle.png').stat().st_size > 10_000
    # The same figures as the in-process loop (the nodes carry times as integer ns).
    for name, hall_count in (('3hall_bag', 3), ('6hall_bag', 6)):
        over_ros = analyse(run_from_bag(out / name)).figures
        args = demo.parse_args(['--in-process', '--duration', '0.45'])
        args.speed = 167.55
        params = demo.load_params(load_mode='constant', load_torque=2.0)
        in_process = demo.run_in_process(params, hall_count, f'{hall_count}-Hall', args).figures
        assert over_ros.mean_torque == pytest.approx(in_process.mean_torque, rel=1e-6)
        assert over_ros.ripple_pp_median == pytest.approx(in_process.ripple_pp_median, rel=1e-4)
        assert over_ros.mean_speed == pytest.approx(in_process.mean_speed, rel=1e-6)
