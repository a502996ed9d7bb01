"""The main job end to end: bldc_demo over ROS 2 (two processes in lock-step per mode, each run
recorded), the bags analysed, the report written; the figures equal the in-process loop's."""

import re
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


def test_a_run_over_ros_that_ends_at_a_fault_ends_the_demo_saying_why(tmp_path):
    # Regression: with --load 1000 the plant faulted at 0.25 ms and idled, and the demo hung
    # without a word, then left its processes running. Now the plant ends, the launcher's
    # supervision stops the others, and the demo says why under the mode (well within the
    # bound here: about 10 s on an idle 2-core machine).
    out = tmp_path / 'demo'
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.demo', '--load', '1000',
                           '-o', str(out)], capture_output=True, text=True, timeout=300,
                          env=ros_env())
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[1].startswith('  3-Hall: plant and commutator over ROS 2'), done.stdout
    assert lines[2].startswith('    ! plant exited with code 1: over-speed at t='), done.stdout
    assert 'the load (constant 1000 N*m) likely exceeds what the drive can hold' in lines[2]
    assert '6-Hall' not in done.stdout and not (out / 'report.md').exists()
    assert 'bldc_demo: the 3-Hall run failed: no comparison, no report' in done.stderr
    assert re.search(r', in ROS domain \d+ \(this host only\)$', lines[0]), lines[0]


def test_two_demos_at_once_run_in_domains_of_their_own(tmp_path):
    """Each demo reserves a ROS domain that no other run on the machine holds, so two at once
    (or a neighbour's drive) never answer each other's stops."""
    from bldc_sim_pkg.cli import processes
    argv = [sys.executable, '-m', 'bldc_sim_pkg.cli.demo', '--duration', '0.05', '--settle',
            '0.02']
    runs = [processes.start(argv + ['-o', str(tmp_path / name)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ros_env())
            for name in ('a', 'b')]
    try:
        outputs = [run.communicate(timeout=300) for run in runs]
    finally:
        for run in runs:
            processes.stop(run, 20.0)
    domains = set()
    for (stdout, stderr), run, name in zip(outputs, runs, ('a', 'b'), strict=True):
        assert run.returncode == 0, stdout + stderr
        domains.add(re.search(r'in ROS domain (\d+)', stdout).group(1))
        for log in ('3hall_launch.log', '6hall_launch.log'):
            assert 'every child stopped' in (tmp_path / name / log).read_text()
    assert len(domains) == 2 and ros_env()['ROS_DOMAIN_ID'] not in domains
