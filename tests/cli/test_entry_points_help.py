"""Every console script of the two packages answers --help with its usage and exit code 0,
without starting ROS, and the nodes still take their --ros-args.

The scripts are read from both setup.py files, so a new one is tested as soon as it is
declared; each runs as its console script does (import the entry point, call it). The
environment's ROS_DOMAIN_ID is not a number, so any rclpy.init (a DDS participant) would fail
loudly: an exit code 0 with nothing on stderr means ROS never started.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from ros_isolation import ros_env  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[2]
SETUPS = [REPO / 'bldc_sim_pkg' / 'setup.py', REPO / 'bldc_commutator_pkg' / 'setup.py']
SCRIPT = re.compile(r"'(\w+) = ([\w.]+):(\w+)'")
NO_ROS = ros_env(ROS_DOMAIN_ID='not_a_number')
HELP_S = 300.0       # s: a --help still running then has hung (measured: 0.1-1.8 s)


def console_scripts() -> list[tuple[str, str, str]]:
    found = [m.groups() for setup in SETUPS for m in SCRIPT.finditer(setup.read_text())]
    assert len(found) >= 16, found
    return found


def run_script(name: str, module: str, function: str, *args: str,
               timeout: float = HELP_S) -> subprocess.CompletedProcess:
    code = (f'import sys; from {module} import {function}; sys.argv[0] = {name!r}; '
            f'sys.exit({function}())')
    return subprocess.run([PY, '-c', code, *args], capture_output=True, text=True,
                          timeout=timeout, env=NO_ROS)


def test_the_setup_files_list_the_nodes_and_tools():
    names = {name for name, _, _ in console_scripts()}
    assert {'plant_node', 'commutator_node', 'base_node', 'bldc_topic', 'bldc_param',
            'bldc_service', 'bldc_node', 'bldc_launch', 'bldc_bag'} <= names


@pytest.mark.parametrize('name, module, function', console_scripts(),
                         ids=[s[0] for s in console_scripts()])
def test_every_entry_point_answers_help_without_starting_ros(name, module, function):
    done = run_script(name, module, function, '--help')
    assert done.returncode == 0, (done.returncode, done.stdout, done.stderr)
    assert done.stderr == '', done.stderr          # rcl would say the domain id is wrong
    assert re.search(r'^usage: |^\s*bldc_\w+ \w', done.stdout, re.M), done.stdout
    assert len(done.stdout.splitlines()) >= 3, done.stdout


@pytest.mark.parametrize('node', ['plant_node', 'commutator_node', 'base_node'])
def test_a_node_still_takes_its_ros_arguments(node):
    # The same non-number domain: the node gets as far as rclpy.init with its --ros-args
    # (not refused before), and rcl's refusal is one line, exit code 2.
    _, module, function = next(s for s in console_scripts() if s[0] == node)
    done = run_script(node, module, function, '--ros-args', '-p', 'duration:=0.1',
                      '-r', '__ns:=/x')
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert 'ROS_DOMAIN_ID is not an integral number' in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize('node', ['plant_node', 'commutator_node', 'base_node'])
def test_a_node_refuses_arguments_before_ros_args(node):
    _, module, function = next(s for s in console_scripts() if s[0] == node)
    done = run_script(node, module, function, '-p', 'duration:=0.1')
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == [f'{node}: error: unrecognized arguments: -p duration:=0.1 (ROS arguments '
                     f'go after --ros-args: {node} --ros-args -p NAME:=VALUE)'], done.stderr
