"""Command lines, for the nodes and the terminal commands of both packages (no ROS here):

- `OneLineParser`: an ArgumentParser whose mistakes are one line on stderr and exit code 2,
  and which takes a negative number as a value, as ros2 does (`bldc_param set NODE NAME
  -1e2`, `--load -1e-3`): argparse alone takes only -5 and -1.5 so, and thinks `-1e2`, `-inf`
  or `-.5` an unknown flag;
- `split_ros_args`: our arguments and the ROS arguments from `--ros-args` on;
- `check_params_files`: every `--params-file FILE` of ROS arguments read by the one loader
  (`yaml_input`) before rcl reads it: rcl blocks for ever on a FIFO and reads /dev/zero until
  memory runs out;
- `node_arguments`: what a node does with its command line: `--help` prints its usage and
  exits 0 before ROS starts, anything before `--ros-args` is refused (a forgotten
  `--ros-args` would leave `-p x:=1` unread), every --params-file is checked.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from typing import Any, NoReturn

from . import yaml_input

# A negative number as YAML writes one: -5, -1.5, -.5, -1e2, -1_000, -0x1f, -inf, -.inf, -nan.
NEGATIVE_NUMBER = re.compile(r'^-(?:\.?[0-9]|\.?inf|\.?nan)', re.IGNORECASE)
ROS_ARGUMENTS_HELP = """\
ROS arguments (after --ros-args, as every ROS 2 node takes them):
  -p NAME:=VALUE         set a parameter (VALUE typed as YAML: 1.0 a double, 1 an integer)
  --params-file FILE     parameters from a file (NODE: {ros__parameters: {...}}, or /**:)
  -r FROM:=TO            remap a name (-r __ns:=/left_wheel puts the node in a namespace)
  --log-level LEVEL      debug, info, warn, error or fatal
The parameters, their units and ranges: docs/nodes-and-protocol.md; on a running node
`bldc_param list NODE` and `bldc_param describe NODE NAME`."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (no usage block) and exit code 2,
    and that reads a negative number as a value wherever no flag looks like one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse's own pattern (-5, -1.5 only), replaced before any flag is added: it also
        # decides which flags look like negative numbers (bldc_topic pub's -1).
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        self.exit(2, f'{self.prog}: error: {message}\n')


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(our arguments, ROS arguments from `--ros-args` on, with `--ros-args` itself)."""
    argv = list(argv)
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def check_params_files(ros_args: Sequence[str]) -> None:
    """Every `--params-file FILE` of `ros_args` a regular file that the one loader reads
    (within the node count rcl's parser takes in well under a second); InputError otherwise.
    rcl reads the file itself afterwards."""
    for flag, value in zip(ros_args[:-1], ros_args[1:], strict=True):
        if flag == '--params-file':
            yaml_input.load_file(value, f'--params-file {value}',
                                 max_nodes=yaml_input.MAX_RCL_NODES)


def node_arguments(prog: str, argv: Sequence[str], description: str | None) -> list[str]:
    """The arguments for rclpy.init of a node started with `argv` (argv[0] the program):
    `--help` prints the usage (`description` and the ROS arguments) and exits 0; anything
    before `--ros-args`, or a --params-file the loader refuses, is one line and exit code 2."""
    ours, ros_args = split_ros_args(argv[1:])
    parser = OneLineParser(prog=prog, usage=f'{prog} [-h] [--ros-args ROS_ARGUMENT ...]',
                           description=description, epilog=ROS_ARGUMENTS_HELP,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    _, stray = parser.parse_known_args(ours)         # exits 0 on --help
    if stray:
        parser.error(f'unrecognized arguments: {" ".join(stray)} (ROS arguments go after '
                     f'--ros-args: {prog} --ros-args -p NAME:=VALUE)')
    try:
        check_params_files(ros_args)
    except yaml_input.InputError as exc:
        parser.error(str(exc))
    return [argv[0] if argv else prog, *ros_args]

