"""Every numeric flag of bldc_demo, bldc_launch and bldc_map is checked before anything starts,
by the range of the node parameter it sets where it sets one (the commutator's speed_setpoint
and torque_setpoint, the plant's load_torque and duration): 0, negative, huge, NaN, infinite
and nonsense values are each accepted or refused in one line naming the flag and its range,
exit code 2. Parsing only, but for the commands run as a user runs them at the end: nothing
is launched."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bldc_sim_pkg.cli import demo, launch
from bldc_sim_pkg.cli import map as map_cli

SPEED = 'must be in [-10000, 10000] rad/s (the commutator\'s speed_setpoint)'
LOAD = 'must be in [-1000, 1000] N*m (the plant\'s load_torque)'
FINITE = 'must be finite'
NONSENSE = 'not a number'
PARSERS = {'bldc_demo': demo.parse_args, 'bldc_launch': launch.parse_args,
           'bldc_map': map_cli.parse_args}

REFUSED = [
    ('bldc_demo', ['--duration', '0'], "argument --duration: must be > 0, got '0'"),
    ('bldc_demo', ['--duration', '-1'], "argument --duration: must be > 0, got '-1'"),
    ('bldc_demo', ['--duration', '1e9'], 'argument --duration: at most 30 s, got 1e+09'),
    ('bldc_demo', ['--duration', 'nan'], f'argument --duration: {FINITE}'),
    ('bldc_demo', ['--duration', 'inf'], f'argument --duration: {FINITE}'),
    ('bldc_demo', ['--duration', 'long'], f'argument --duration: {NONSENSE}'),
    ('bldc_demo', ['--speed', '1e9'], f"argument --speed: {SPEED}, got '1e9'"),
    ('bldc_demo', ['--speed', '-1e9'], f"argument --speed: {SPEED}, got '-1e9'"),
    ('bldc_demo', ['--speed', 'nan'], f'argument --speed: {FINITE}'),
    ('bldc_demo', ['--speed', '-inf'], f'argument --speed: {FINITE}'),
    ('bldc_demo', ['--speed', 'fast'], f'argument --speed: {NONSENSE}'),
    ('bldc_demo', ['--load', '1e9'], f"argument --load: {LOAD}, got '1e9'"),
    ('bldc_demo', ['--load', '-1001'], f"argument --load: {LOAD}, got '-1001'"),
    ('bldc_demo', ['--load', 'nan'], f'argument --load: {FINITE}'),
    ('bldc_demo', ['--load', 'inf'], f'argument --load: {FINITE}'),
    ('bldc_demo', ['--load', 'heavy'], f'argument --load: {NONSENSE}'),
    ('bldc_demo', ['--settle', '0'], "argument --settle: must be > 0, got '0'"),
    ('bldc_demo', ['--settle', '-1'], "argument --settle: must be > 0, got '-1'"),
    ('bldc_demo', ['--settle', '1e9'], 'argument --settle: must be below --duration'),
    ('bldc_demo', ['--settle', 'nan'], f'argument --settle: {FINITE}'),
    ('bldc_demo', ['--settle', 'inf'], f'argument --settle: {FINITE}'),
    ('bldc_demo', ['--settle', 'soon'], f'argument --settle: {NONSENSE}'),
    ('bldc_launch', ['--duration', '-1'],
     "argument --duration: must be in [0, 4.61169e+09] s (the plant's duration), got '-1'"),
    ('bldc_launch', ['--duration', '1e300'], "argument --duration: must be in [0, 4.61169e+09]"),
    ('bldc_launch', ['--duration', 'nan'], f'argument --duration: {FINITE}'),
    ('bldc_launch', ['--duration', 'inf'], f'argument --duration: {FINITE}'),
    ('bldc_launch', ['--duration', 'long'], f'argument --duration: {NONSENSE}'),
    ('bldc_launch', ['--grace', '0'], "argument --grace: must be in (0, 3600] s, got '0'"),
    ('bldc_launch', ['--grace', '-1'], "argument --grace: must be in (0, 3600] s, got '-1'"),
    ('bldc_launch', ['--grace', '1e9'], "argument --grace: must be in (0, 3600] s, got '1e9'"),
    ('bldc_launch', ['--grace', 'nan'], f'argument --grace: {FINITE}'),
    ('bldc_launch', ['--grace', 'inf'], f'argument --grace: {FINITE}'),
    ('bldc_launch', ['--grace', 'brief'], f'argument --grace: {NONSENSE}'),
    ('bldc_map', ['--speeds', '1e9'], f'argument --speeds: each {SPEED}, got 1e+09'),
    ('bldc_map', ['--speeds', '0:-2e4:3'], f'argument --speeds: each {SPEED}, got -20000'),
    ('bldc_map', ['--speeds', 'nan'], 'argument --speeds: values must be finite'),
    ('bldc_map', ['--speeds', '1,inf'], 'argument --speeds: values must be finite'),
    ('bldc_map', ['--speeds', '1:2:0'], 'argument --speeds: expected A:B:N (N in 1..100)'),
    ('bldc_map', ['--speeds', 'fast'], 'argument --speeds: expected A:B:N'),
    ('bldc_map', ['--loads', '1e9'], f'argument --loads: each {LOAD}, got 1e+09'),
    ('bldc_map', ['--loads', '-2000'], f'argument --loads: each {LOAD}, got -2000'),
    ('bldc_map', ['--loads', 'nan'], 'argument --loads: values must be finite'),
    ('bldc_map', ['--loads', '0:inf:2'], 'argument --loads: values must be finite'),
    ('bldc_map', ['--loads', 'heavy'], 'argument --loads: expected A:B:N'),
    ('bldc_map', ['--control', 'torque', '--feedback', 'dc_link', '--loads', '1e4'],
     f'argument --loads: each {LOAD}, got 10000'),
    ('bldc_map', ['--workers', '0'], "argument --workers: must be in [1, 256], got '0'"),
    ('bldc_map', ['--workers', '-1'], "argument --workers: must be in [1, 256], got '-1'"),
    ('bldc_map', ['--workers', '100000'], "argument --workers: must be in [1, 256]"),
    ('bldc_map', ['--workers', '1e9'], "argument --workers: not a whole number: '1e9'"),
    ('bldc_map', ['--workers', 'nan'], "argument --workers: not a whole number: 'nan'"),
    ('bldc_map', ['--workers', 'many'], "argument --workers: not a whole number: 'many'"),
]

ACCEPTED = [
    ('bldc_demo', ['--speed', '0']), ('bldc_demo', ['--speed', '-167.55']),
    ('bldc_demo', ['--speed', '1e4']), ('bldc_demo', ['--load', '0']),
    ('bldc_demo', ['--load', '-1000']), ('bldc_demo', ['--duration', '30']),
    ('bldc_launch', ['--duration', '0']), ('bldc_launch', ['--grace', '3600']),
    ('bldc_map', ['--speeds', '0,-1e4']), ('bldc_map', ['--loads', '-1000:1000:3']),
    ('bldc_map', ['--workers', '256']),
]


@pytest.mark.parametrize('prog, argv, message', REFUSED, ids=lambda v: ' '.join(v) if
                         isinstance(v, list) else None)
def test_a_value_out_of_range_is_refused_in_one_line_naming_the_flag(prog, argv, message,
                                                                      capsys):
    with pytest.raises(SystemExit) as exit_:
        PARSERS[prog](argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert err.startswith(f'{prog}: error: ') and message in err, err
    assert err.strip().splitlines() == [err.strip()]


@pytest.mark.parametrize('prog, argv', ACCEPTED, ids=lambda v: ' '.join(v) if
                         isinstance(v, list) else None)
def test_a_value_in_range_is_taken(prog, argv):
    PARSERS[prog](argv)


@pytest.mark.parametrize('argv', [['bldc_sim_pkg.cli.demo', '--speed', '1e9'],
                                  ['bldc_sim_pkg.cli.demo', '--load', 'inf'],
                                  ['bldc_sim_pkg.cli.launch', '--grace', '0'],
                                  ['bldc_sim_pkg.cli.map', '--workers', '0']])
def test_nothing_is_started_for_a_refused_value(tmp_path, argv):
    # Regression: bldc_demo --speed 1e9 launched both modes, which failed, and exited 0.
    done = subprocess.run([sys.executable, '-m', *argv], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == '', done.stdout
    assert len(done.stderr.strip().splitlines()) == 1 and 'Traceback' not in done.stderr
    assert list(tmp_path.iterdir()) == []         # no out/ folder, no bag, no log
