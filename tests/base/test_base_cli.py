"""bldc_base as a user runs it: --help, and a mistake on its command line is one line on
stderr and exit code 2 (the square itself runs in docs/base.md's figures, 22 s of sim time)."""

import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros        # every test starts processes

BLDC_BASE = [sys.executable, '-m', 'bldc_sim_pkg.cli.base']


def test_help():
    done = subprocess.run([*BLDC_BASE, '--help'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and 'square' in done.stdout and '--turn-rate' in done.stdout


@pytest.mark.parametrize('argv, message', [
    (['--speed', 'nan'], "argument --speed: must be finite, got 'nan'"),
    (['--speed', '2'], 'argument --speed: at most linear_x_max_velocity = 1 m/s, got 2'),
    (['--side', '0'], "argument --side: must be > 0, got '0'"),
    (['--side', '0.1'], 'argument --side: at least speed^2 / linear_x_max_acceleration'),
    (['--turn-rate', '1.9'], 'argument --turn-rate: at most sqrt(pi/2 x '
                             'angular_z_max_acceleration) = 1.772 rad/s'),
    (['--pause', '0.2'], 'argument --pause: at least the ramp down, 0.5 s, got 0.2'),
    (['--hall-count', '4'], 'argument --hall-count: invalid choice'),
    (['--chunk', '1'], "argument --chunk: RunOptions: parameter 'chunk' [s] must be in "
                       "[1e-05, 0.01], got 1.0"),
    (['-o', '/tmp'], 'argument -o/--output: /tmp exists'),
])
def test_a_bad_flag_is_one_line_and_exit_code_2(argv, message):
    done = subprocess.run([*BLDC_BASE, *argv], capture_output=True, text=True, timeout=60)
    errors = [x for x in done.stderr.splitlines() if not x.startswith('compiling')]
    assert done.returncode == 2
    assert errors == [f'bldc_base: error: {message}'] or (
        len(errors) == 1 and errors[0].startswith(f'bldc_base: error: {message}')), errors
