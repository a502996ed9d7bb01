"""bldc_demo as a user runs it: clear one-line errors, flagged rows, no crash on edge cases."""

import subprocess
import sys

import pytest

from bldc_sim_pkg.cli import demo


def run_demo(capsys, *argv):
    code = demo.main(['--in-process', *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize('argv, message', [
    (['--speed', 'nan'], "argument --speed: must be finite, got 'nan'"),
    (['--load', 'inf'], "argument --load: must be finite, got 'inf'"),
    (['--duration', 'inf'], "argument --duration: must be finite, got 'inf'"),
    (['--duration', '-1'], "argument --duration: must be > 0, got '-1'"),
    (['--duration', '1e6'], 'argument --duration: at most 30 s'),
    (['--settle', '0.7'], 'argument --settle: must be below --duration'),
    (['-o', '/tmp'], 'argument -o/--output: /tmp exists already'),
    (['--output', '/tmp'], 'argument -o/--output: /tmp exists already'),
    (['--speed', 'fast'], "argument --speed: not a number: 'fast'"),
])
def test_a_bad_flag_is_one_line_and_exit_code_2(argv, message):
    # Regression: --speed nan and --load inf ended in tracebacks.
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.demo', *argv],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert message in done.stderr and 'Traceback' not in done.stderr
    assert done.stderr.strip().splitlines() == [done.stderr.strip()]     # one line, no usage
    assert done.stderr.startswith('bldc_demo: error: ')


@pytest.mark.parametrize('argv', [['--speed', '0', '--load', '0', '--duration', '0.05',
                                   '--settle', '0.02'],
                                  ['--duration', '0.001', '--settle', '0.00099'],
                                  ['--duration', '0.001']])
def test_degenerate_runs_report_instead_of_crashing(capsys, argv):
    # Regression: ZeroDivisionError in report() on both.
    code, out, _ = run_demo(capsys, *argv)
    assert code == 0
    assert 'p-p ripple 6-Hall vs 3-Hall' in out or 'no comparison' in out


def test_a_rotor_that_never_turns_has_no_ripple_figures(capsys, tmp_path):
    code, out, _ = run_demo(capsys, '--speed', '0', '--load', '0', '--duration', '0.05',
                            '--settle', '0.02', '-o', str(tmp_path / 'r'))
    assert code == 0 and 'never reached steady state' in out and 'no comparison' in out
    assert 'no comparison' in (tmp_path / 'r' / 'report.md').read_text()


@pytest.mark.parametrize('argv, warning', [
    (['--load', '-5', '--duration', '0.3', '--settle', '0.2'], 'speed not reached'),
    (['--speed', '-167.55', '--duration', '0.3', '--settle', '0.2'], 'duty at 0'),
    (['--duration', '0.01', '--settle', '0.005'], 'never reached steady state'),
])
def test_a_run_that_did_not_do_what_was_asked_is_flagged_not_compared(capsys, argv, warning):
    # Regression: --load -5 and --speed -167.55 printed identical rows and "-0.0 %".
    code, out, _ = run_demo(capsys, *argv)
    assert code == 0
    assert warning in out
    assert 'no comparison' in out and 'p-p ripple 6-Hall vs 3-Hall' not in out


def test_the_rated_point_compares_the_modes_in_rad_per_s(capsys):
    code, out, _ = run_demo(capsys, '--duration', '0.45', '--settle', '0.35')
    assert code == 0 and '!' not in out
    assert 'rad/s' in out and ' r/s' not in out
    assert 'p-p ripple 6-Hall vs 3-Hall: -15.' in out


def test_an_overhauling_load_stops_at_the_over_speed_guard(capsys, tmp_path):
    # Regression: --load 1000 spun the rotor up without bound and the run never ended. A run
    # stopped at a fault ends the demo: its reason under its mode, no report, exit code 1.
    code, out, err = run_demo(capsys, '--load', '1000', '-o', str(tmp_path / 'r'))
    assert code == 1
    assert out.count('run stopped: over-speed') == 1 and '6-Hall' not in out
    assert 'the 3-Hall run failed: no comparison, no report' in err
    assert not (tmp_path / 'r').exists()


def test_the_control_mode_is_a_dimension_of_the_demo(capsys, tmp_path):
    # The single-shunt feedback makes the 12-state table worse and loses torque; a
    # torque-proportional feedback makes it better (commutator/test_current_loop.py has the
    # physics; this is the command a user reproduces it with).
    code, out, _ = run_demo(capsys, '--control', 'torque', '--feedback', 'dc_link', '--speed',
                            '100', '--duration', '0.3', '--output', str(tmp_path / 'r'))
    assert code == 0 and 'torque control, dc_link feedback' in out
    assert 'commutations saturated the current loop' in out
    assert 'saturated the current loop' in (tmp_path / 'r' / 'report.md').read_text()
    change = float(out.split('p-p ripple 6-Hall vs 3-Hall: ')[1].split(' %')[0])
    assert change > 50
    code, out, _ = run_demo(capsys, '--control', 'torque', '--feedback', 'torque_estimate',
                            '--speed', '100', '--duration', '0.3')
    change = float(out.split('p-p ripple 6-Hall vs 3-Hall: ')[1].split(' %')[0])
    assert code == 0 and change < -30


@pytest.mark.parametrize('argv, message', [
    (['--control', 'torque', '--feedback', 'dc_link', '--in-process', '--pwm', 'pulse'],
     'invalid choice'),
    (['--feedback', 'dc_link'], 'needs --control current or torque'),
    (['--in-process', '--control', 'torque', '--feedback', 'shunt'], 'invalid choice'),
    # The cascade's analysis starts at 2.2 s: a shorter run would have nothing to compare.
    (['--control', 'current', '--duration', '0.3'], 'the analysis starts at 2.2 s'),
])
def test_control_flags_that_cannot_work_are_refused(argv, message):
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.demo', *argv],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr and 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_ros_demo_runs_the_nodes_in_the_control_mode_asked():
    params = demo.load_params()
    args = demo.parse_args(['--control', 'torque', '--feedback', 'phase_peak', '--speed', '90'])
    config = demo.launch_config(params, 3, args, 1.5)
    assert config['commutator']['current_loop_in_plant'] is True
    assert config['plant']['load_mode'] == 'fixed_speed' and config['plant']['fixed_speed'] == 90
    assert config['commutator']['control_mode'] == 'torque'
    assert config['commutator']['current_feedback'] == 'phase_peak'
    assert config['commutator']['torque_setpoint'] == 1.5
    assert 'speed_setpoint' not in config['commutator']
    args = demo.parse_args(['--control', 'current'])
    args.speed = 120.0
    config = demo.launch_config(params, 6, args, 2.0)
    assert config['commutator']['speed_setpoint'] == 120.0
    assert config['commutator']['current_feedback'] == 'dc_link'
    assert 'fixed_speed' not in config['plant']
    voltage = demo.launch_config(params, 6, demo.parse_args([]), 2.0)
    assert 'control_mode' not in voltage['commutator']
    assert 'current_loop_in_plant' not in voltage['commutator']
