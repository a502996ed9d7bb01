"""Command lines (bldc_commutator_pkg.command_line, cli/stopping.py), in process: negative
numbers are values, a node's own arguments, its --params-file checked, a stop signal ending
a command as Ctrl-C does. (Real processes: test_entry_points_help.py, test_tool_signals.py.)"""

from __future__ import annotations

import os
import signal

import pytest

from bldc_commutator_pkg.command_line import (
    OneLineParser,
    check_params_files,
    node_arguments,
    split_ros_args,
)
from bldc_commutator_pkg.yaml_input import InputError
from bldc_sim_pkg.cli import demo, param, topic
from bldc_sim_pkg.cli.stopping import INTERRUPTED, interruptible


@pytest.mark.parametrize('value', ['-1e2', '-5', '-1.5', '-.5', '-1_000', '-0x1f', '-inf',
                                   '-.inf', '-Infinity', '-nan', '-1:30', '-1E-3'])
def test_a_negative_number_is_a_value(value):
    args = param.parse_args(['set', 'bldc_commutator', 'speed_setpoint', value, '--wait', '1'])
    assert args.value == value and args.wait == 1.0


def test_a_negative_number_is_a_flag_value_too():
    assert demo.parse_args(['--in-process', '--load', '-1e-1']).load == -0.1


def test_text_starting_with_a_dash_is_a_value_after_double_dash(capsys):
    with pytest.raises(SystemExit) as ended:
        param.parse_args(['set', 'n', 'p', '-abc'])
    assert ended.value.code == 2
    assert 'the following arguments are required: VALUE' in capsys.readouterr().err
    assert param.parse_args(['set', 'n', 'p', '--', '-abc']).value == '-abc'


def test_a_flag_that_looks_like_a_number_stays_a_flag():
    # bldc_topic pub's -1 (--once), as ros2 topic pub has it.
    args = topic.parse_args(['pub', 't', 'std_msgs/msg/Float64', '-1'])
    assert args.once and args.values == ''


def test_mistakes_are_one_line_and_exit_code_2(capsys):
    parser = OneLineParser(prog='x')
    parser.add_argument('--n', type=int)
    with pytest.raises(SystemExit) as ended:
        parser.parse_args(['--n', 'a'])
    assert ended.value.code == 2
    assert capsys.readouterr().err == "x: error: argument --n: invalid int value: 'a'\n"


def test_ros_arguments_are_split_off():
    assert split_ros_args(['a', '--ros-args', '-p', 'x:=1']) == (['a'], ['--ros-args', '-p',
                                                                          'x:=1'])
    assert split_ros_args(['a']) == (['a'], [])


def test_params_files_are_read_by_the_loader_first(tmp_path):
    good = tmp_path / 'p.yaml'
    good.write_text('/**:\n  ros__parameters:\n    kp: 0.003\n')
    check_params_files(['--ros-args', '--params-file', str(good), '-p', 'x:=1'])
    check_params_files([])
    check_params_files(['--ros-args', '--params-file'])       # rcl says what is missing
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    with pytest.raises(InputError, match=f'--params-file {fifo}: a FIFO'):
        check_params_files(['--ros-args', '--params-file', str(good), '--params-file',
                            str(fifo)])


def test_a_node_prints_its_usage_and_exits_0(capsys):
    with pytest.raises(SystemExit) as ended:
        node_arguments('plant_node', ['plant_node', '--help'], 'plant_node: the plant.')
    assert ended.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: plant_node [-h] [--ros-args ROS_ARGUMENT ...]\n')
    assert 'plant_node: the plant.' in out and '--params-file FILE' in out


def test_a_node_passes_its_ros_arguments_on(tmp_path):
    argv = ['/x/plant_node', '--ros-args', '-p', 'duration:=1.0', '-r', '__ns:=/a']
    assert node_arguments('plant_node', argv, None) == argv
    assert node_arguments('plant_node', [], None) == ['plant_node']


@pytest.mark.parametrize('argv, said', [
    (['n', '-p', 'x:=1'], 'unrecognized arguments: -p x:=1 (ROS arguments go after --ros-args'),
    (['n', '--ros-args', '--params-file', '/dev/zero'],
     '--params-file /dev/zero: a character device, not a regular file'),
])
def test_a_node_refuses_a_mistake_in_one_line(argv, said, capsys):
    with pytest.raises(SystemExit) as ended:
        node_arguments('n', argv, None)
    assert ended.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith('n: error: ') and said in err and err.count('\n') == 1


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_ends_a_command_as_ctrl_c_does(sig):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    reached = []

    @interruptible
    def main() -> int:
        os.kill(os.getpid(), sig)
        signal.pause()                       # the handler raises before this returns
        reached.append('after the signal')
        return 3

    assert main() == INTERRUPTED == 0
    assert reached == []
    assert {s: signal.getsignal(s) for s in before} == before      # restored


def test_sigint_ends_a_command_that_started_with_it_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)     # as a background job
    try:
        @interruptible
        def main() -> int:
            os.kill(os.getpid(), signal.SIGINT)
            signal.pause()
            return 3

        assert main() == 0
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
