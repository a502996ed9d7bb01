"""bldc_param: a node's parameters, as `ros2 param` has them, for installs without ros2cli.

    bldc_param list NODE [--param-type]
    bldc_param get NODE NAME [--hide-type]
    bldc_param set NODE NAME VALUE
    bldc_param describe NODE NAME
    bldc_param dump NODE [-o FILE]

Through the node's parameter services (rcl_interfaces). VALUE is YAML, typed as `ros2 param
set` types it: `120` an integer, `120.0` (or 1.2e2, nan, inf) a double, `true` a bool, `'abc'`
or abc a string, `[1.0, 2.0]` a double array (integers and doubles mixed: doubles), `[1, 2]`
an integer array, `[a, b]` a string array; a negative number is a VALUE (`-1e2`), other text
starting with `-` goes after `--`. ROS does not convert: a double parameter refuses an
integer, so write `1.0`, not `1`.

`set` prints `Set parameter successful`, or `Setting parameter failed: ` and the node's reason
on stderr with exit code 1 (a read-only parameter, a value out of its range: the drive's nodes
say which range). A user's mistake (no such node or parameter, a VALUE that is no ROS
parameter value) is one line and exit code 2. `dump` writes a --params-file (`/NODE:
{ros__parameters: {...}}`, as `ros2 param dump` does) to stdout or -o FILE, which the node
takes back at start-up (`--ros-args --params-file FILE`). Options after the command;
`--ros-args ...` last (-r __ns:=/ns resolves relative node names there).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ..argtypes import OneLineParser, UsageError
from . import ros_values
from .options import add_output
from .ros_tool import NoAnswerError, RosTool, add_timeout, add_wait, close_matches, run

INT64 = (-2 ** 63, 2 ** 63 - 1)

# ParameterType number -> (the name ros2 gives it, the label of `get`'s line)
TYPES = {
    1: ('boolean', 'Boolean value is'), 2: ('integer', 'Integer value is'),
    3: ('double', 'Double value is'), 4: ('string', 'String value is'),
    5: ('byte array', 'Byte values are'), 6: ('boolean array', 'Boolean values are'),
    7: ('integer array', 'Integer values are'), 8: ('double array', 'Double values are'),
    9: ('string array', 'String values are'),
}


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = OneLineParser(prog='bldc_param', description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='command', required=True, parser_class=OneLineParser)
    p = sub.add_parser('list', help="a node's parameter names")
    node_arguments(p)
    p.add_argument('--param-type', action='store_true', help='with each name its type')
    p = sub.add_parser('get', help="a parameter's value")
    node_arguments(p, 'NAME')
    p.add_argument('--hide-type', action='store_true', help='the value alone')
    p = sub.add_parser('set', help='set a parameter (VALUE in YAML: 120, 120.0, true, abc, '
                                   '[1.0, 2.0])')
    node_arguments(p, 'NAME')
    p.add_argument('value', metavar='VALUE', help='the new value in YAML')
    p = sub.add_parser('describe', help="a parameter's type, description and constraints")
    node_arguments(p, 'NAME')
    p = sub.add_parser('dump', help='every parameter of a node as a --params-file')
    node_arguments(p)
    add_output(p, 'file to write (default: stdout)', metavar='FILE')
    return ap.parse_args(argv)


def node_arguments(p: argparse.ArgumentParser, name: str | None = None) -> None:
    p.add_argument('node', metavar='NODE', help='e.g. bldc_commutator or /left_wheel/bldc_plant')
    if name:
        p.add_argument('name', metavar=name, help='the parameter')
    add_wait(p, 'the node')
    add_timeout(p, "the node's answer")


# -- values ----------------------------------------------------------------------------------
def parameter_value(text: str) -> Any:
    """The rcl_interfaces ParameterValue of VALUE's YAML text; UsageError for text that is no
    ROS parameter value."""
    from rcl_interfaces.msg import ParameterType, ParameterValue
    value = ros_values.load_yaml(text, 'VALUE')
    pv = ParameterValue()

    def integer(v: int) -> int:
        if not INT64[0] <= v <= INT64[1]:
            raise UsageError(f'VALUE {v} is out of a ROS integer\'s range [{INT64[0]}, '
                             f'{INT64[1]}]')
        return v
    if value is None:
        raise UsageError("VALUE is empty: write a value (for an empty string: \"''\")")
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, integer(value)
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, _double(value)
    elif isinstance(value, str):
        if '\x00' in value:
            raise UsageError('VALUE cannot hold a NUL character')
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, list):
        if not value:
            raise UsageError('VALUE is an empty list: ROS cannot tell its type')
        if all(isinstance(v, bool) for v in value):
            pv.type, pv.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, value
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            pv.type = ParameterType.PARAMETER_INTEGER_ARRAY
            pv.integer_array_value = [integer(v) for v in value]
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            pv.type = ParameterType.PARAMETER_DOUBLE_ARRAY
            pv.double_array_value = [_double(v) for v in value]
        elif all(isinstance(v, str) for v in value):
            pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, value
        else:
            raise UsageError(f'VALUE {text!r}: the items of a ROS array are all of one type '
                             '(bools, integers, doubles or strings)')
    else:
        raise UsageError(f'VALUE {text!r} is a {type(value).__name__}: a ROS parameter is a '
                         'bool, integer, double, string or a list of one of these')
    return pv


def _double(v: int | float) -> float:
    try:
        if ros_values.out_of_double_range(v):
            raise OverflowError
        return float(v)
    except OverflowError:
        shown = getattr(v, 'text', v)
        raise UsageError(f'VALUE {shown} is out of a double\'s range (write inf for '
                         'infinity)') from None


def python_value(pv: Any) -> Any:
    """The Python value of a ParameterValue (arrays as lists; None: not set)."""
    from rclpy.parameter import parameter_value_to_python
    if pv.type == 0:
        return None
    value = parameter_value_to_python(pv)
    return list(value) if not isinstance(value, (str, bytes)) and hasattr(value, '__len__') \
        else value


def value_text(value: Any) -> str:
    """A value as `get` prints it."""
    if isinstance(value, list):
        return '[' + ', '.join(value_text(v) for v in value) + ']'
    if isinstance(value, bytes):
        return repr(value)
    return str(value)


# -- the node --------------------------------------------------------------------------------
class Parameters:
    """The parameter services of one node, found within --wait and answering within
    --timeout."""

    def __init__(self, tool: RosTool, args: argparse.Namespace) -> None:
        from rclpy.parameter_client import AsyncParameterClient
        self.tool, self.timeout = tool, args.timeout
        self.name = tool.find_node(args.node, args.wait)
        self.client = AsyncParameterClient(tool.node, self.name)
        tool.wait_for(self.client.services_are_ready, args.wait,
                      lambda: f'node {self.name} offers no parameter services (or not within '
                              f'{args.wait:g} s)')

    def answer(self, future: Any, what: str) -> Any:
        return self.tool.result_of(future, self.timeout, f'{self.name} ({what})')

    def names(self) -> list[str]:
        return sorted(self.answer(self.client.list_parameters(), 'list_parameters')
                      .result.names)

    def check_name(self, name: str) -> None:
        names = self.names()
        if name not in names:
            raise UsageError(f'{self.name} has no parameter {name!r}'
                             f'{close_matches(name, names)}')

    def values(self, names: list[str]) -> list[Any]:
        got = self.answer(self.client.get_parameters(names), 'get_parameters').values
        if len(got) != len(names):
            raise NoAnswerError(f'{self.name} answered {len(got)} values for {len(names)} '
                                'names')
        return list(got)

    def types(self, names: list[str]) -> list[int]:
        return list(self.answer(self.client.get_parameter_types(names),
                                'get_parameter_types').types)


def cmd_list(tool: RosTool, args: argparse.Namespace) -> int:
    params = Parameters(tool, args)
    names = params.names()
    kinds = params.types(names) if args.param_type and names else []
    for i, name in enumerate(names):
        suffix = f' (type: {TYPES.get(kinds[i], ("not set",))[0]})' if kinds else ''
        print(f'  {name}{suffix}')
    return 0


def cmd_get(tool: RosTool, args: argparse.Namespace) -> int:
    params = Parameters(tool, args)
    params.check_name(args.name)
    pv = params.values([args.name])[0]
    if pv.type not in TYPES:
        print('Parameter not set.')
        return 1
    value = value_text(python_value(pv))
    print(value if args.hide_type else f'{TYPES[pv.type][1]}: {value}')
    return 0


def cmd_set(tool: RosTool, args: argparse.Namespace) -> int:
    from rcl_interfaces.msg import Parameter
    params = Parameters(tool, args)
    params.check_name(args.name)
    request = Parameter(name=args.name, value=args.parameter_value)
    results = params.answer(params.client.set_parameters([request]), 'set_parameters').results
    if not results:
        raise NoAnswerError(f'{params.name} answered no result')
    result = results[0]
    reason = f': {result.reason}' if result.reason else ''
    if result.successful:
        print(f'Set parameter successful{reason}')
        return 0
    hint = ''
    given = args.parameter_value.type
    if (given, *params.types([args.name])) in ((2, 3), (7, 8)):      # integer(s) for double(s)
        hint = ' (a double is written with a point, e.g. 1.0, not 1)'
    print(f'Setting parameter failed{reason}{hint}', file=sys.stderr)
    return 1


def cmd_describe(tool: RosTool, args: argparse.Namespace) -> int:
    params = Parameters(tool, args)
    params.check_name(args.name)
    found = params.answer(params.client.describe_parameters([args.name]),
                          'describe_parameters').descriptors
    if not found:
        raise NoAnswerError(f'{params.name} described nothing')
    d = found[0]
    print(f'Parameter name: {d.name or args.name}')
    print(f'  Type: {TYPES.get(d.type, ("not set",))[0]}')
    if d.description:
        print(f'  Description: {d.description}')
    print('  Constraints:')
    if d.read_only:
        print('    Read only: true')
    if d.dynamic_typing:
        print('    Dynamic typing: true')
    ranges = [*d.floating_point_range, *d.integer_range]
    if ranges:
        print(f'    Min value: {ranges[0].from_value}')
        print(f'    Max value: {ranges[0].to_value}')
        if ranges[0].step:
            print(f'    Step: {ranges[0].step}')
    if d.additional_constraints:
        print(f'    Additional constraints: {d.additional_constraints}')
    return 0


def params_file_text(node: str, values: dict[str, Any]) -> str:
    """A --params-file holding `values` for `node` (dotted names nested, as ros2 dumps)."""
    tree: dict[str, Any] = {}
    for name, value in sorted(values.items()):
        *parents, leaf = name.split('.')
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = value
    return yaml.safe_dump({node: {'ros__parameters': tree}}, default_flow_style=False,
                          sort_keys=True)


def cmd_dump(tool: RosTool, args: argparse.Namespace) -> int:
    params = Parameters(tool, args)
    names = params.names()
    values = {}
    for name, pv in zip(names, params.values(names) if names else [], strict=True):
        value = python_value(pv)
        if value is not None:
            values[name] = value
    text = params_file_text(params.name, values)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    path = Path(args.output)
    try:
        path.write_text(text)
    except OSError as exc:
        raise UsageError(f'cannot write {path}: {exc.strerror}') from None
    print(f'wrote {len(values)} parameters of {params.name} to {path}')
    return 0


def prepare(args: argparse.Namespace) -> None:
    """set: VALUE typed before ROS starts."""
    if args.command == 'set':
        args.parameter_value = parameter_value(args.value)


COMMANDS = {'list': cmd_list, 'get': cmd_get, 'set': cmd_set, 'describe': cmd_describe,
            'dump': cmd_dump}


def main(argv: Sequence[str] | None = None) -> int:
    return run('bldc_param', parse_args, COMMANDS, argv, prepare=prepare)


if __name__ == '__main__':
    sys.exit(main())
