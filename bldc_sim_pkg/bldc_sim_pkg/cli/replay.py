"""bldc_bag replay: feed a recording's stops into a fresh commutator and compare its answers
with the recorded ones, stop for stop (docs/bags.md#replay).

  bldc_bag replay BAG [--commutator-params FILE] [-p NAME:=VALUE ...] [--namespace NS]
                      [-o OUT.csv] [--max-report N] [--node [--timeout S] [--ros-args ...]]

The commutator starts at power-on from the recorded commutator_description (its parameters
and set-point), then the parameters of FILE (a ROS params file, as --params-file takes), then
each -p (typed as ros2 types YAML values), every value checked by the node's own specs. In
process by default (the commutator node's logic, no ROS); --node sends the stops to a running
commutator_node over DDS, as a lock-step plant does.

Prints each stop whose answer differs (at most --max-report, then how many more), then
`identical: N of N stops` or the first divergence and the number of differing stops; the
replay's speed goes to stderr. Exit 0 if identical, 1 if not (as diff), 2 for a mistake or
what it cannot replay (one line: a missing or damaged bag, a bag without hall and gates or
without a reply, a recording that starts after stop 0 or mixes two drives, a description it
cannot read, a bad parameter).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import re
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS
from bldc_commutator_pkg.interface.specs import ParameterError, Spec

from ..argtypes import (
    OneLineParser,
    UsageError,
    nonnegative_int,
    positive_float,
    split_ros_args,
    user_error,
)
from ..bag import BagError
from ..replay import (
    InProcessCommutator,
    Recording,
    StateCheck,
    StopComparison,
    Summary,
    check_overrides,
    close_names,
    compare,
    seconds_text,
    starting_values,
)
from .options import add_output
from .ros_values import load_yaml, load_yaml_file

PROG = 'bldc_bag replay'
_PARTS = __doc__.split('\n\n', 2)
DESCRIPTION = (_PARTS[0].replace('bldc_bag replay: feed', 'Feed', 1) + '\n\n'
               + _PARTS[2])                     # the usage line is argparse's
NODE_NAME = 'bldc_commutator'
MAX_REPORT = 20
TIMEOUT_S = 10.0
CSV_COLUMNS = ('stop', 't', 'hall_code', 'sector', 'recorded_gates', 'recorded_wake_ns',
               'replayed_gates', 'replayed_wake_ns', 'equal', 'ticks', 'ticks_differing',
               'run')
# What a ROS parameter of each kind must be given as (as the node says it; ROS does not
# convert: a double parameter refuses 1).
TYPE_NAMES = {float: 'a float (e.g. 1.0)', int: 'a whole number', str: 'a string',
              bool: 'true or false'}
NONE_VALUES = {float: 0.0, int: 0, str: ''}      # an optional parameter's none, in ROS


def build_parser() -> OneLineParser:
    ap = OneLineParser(prog=PROG, description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('bag', help='bag directory or .mcap file with the hall and gates topics')
    ap.add_argument('--commutator-params', type=Path, metavar='FILE',
                    help='a ROS params file (/**: or bldc_commutator: {ros__parameters: ...}) '
                         'whose parameters override the recorded ones')
    ap.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                    help='one parameter, over the recorded ones and FILE\'s (repeatable; '
                         'typed as ROS types YAML: 0.003 a double, 3 an integer, true a bool)')
    ap.add_argument('--namespace', metavar='NS',
                    help='the drive in the bag (and over DDS), e.g. left_wheel (default: the '
                         'one drive the bag holds)')
    add_output(ap, 'CSV file of every stop (stop, t, hall_code, sector, recorded and '
               'replayed gates and wake times, equal); an existing file is refused',
               metavar='OUT')
    ap.add_argument('--max-report', type=nonnegative_int, default=MAX_REPORT, metavar='N',
                    help=f'differing stops printed (default {MAX_REPORT}), then their count')
    ap.add_argument('--node', action='store_true',
                    help='send the stops to a running commutator_node over DDS (lock-step: '
                         'each stop, then its gates reply) instead of replaying in process; '
                         'ROS arguments after --ros-args')
    ap.add_argument('--timeout', type=positive_float, default=TIMEOUT_S, metavar='S',
                    help=f'--node: seconds to wait for the commutator and for each reply '
                         f'(default {TIMEOUT_S:g})')
    return ap


# -- parameter values as ROS types them (read as bldc_topic and bldc_param read YAML) --------
def ros_typed(spec: Spec, value: Any, source: str) -> Any:
    """A value as the node would take it as its parameter: of the parameter's ROS type (no
    conversion), an optional parameter's 0 or '' as none."""
    if isinstance(value, (dict, list)) and not spec.length:
        raise ParameterError(f'{source}: parameter {spec.name!r} must be '
                             f'{TYPE_NAMES[spec.kind]}, got {value!r}')
    if spec.length:
        return value
    if spec.optional and not isinstance(value, bool) and type(value) is type(
            NONE_VALUES.get(spec.kind)) and value == NONE_VALUES[spec.kind]:
        return None
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        raise ParameterError(f'{source}: parameter {spec.name!r} must be {TYPE_NAMES[float]}, '
                             f'got {value!r} (an integer: write {value}.0)')
    if spec.kind is int and isinstance(value, float):
        raise ParameterError(f'{source}: parameter {spec.name!r} must be {TYPE_NAMES[int]}, '
                             f'got {value!r} (a double)')
    return value


def _named(name: str, value: Any, source: str) -> tuple[str, Any, str]:
    spec = COMMUTATOR_PARAMETER_SPECS.get(name)
    if spec is None:
        raise ParameterError(f'{source}: unknown parameter {name!r}{close_names(name)}')
    return name, ros_typed(spec, value, source), source


def param_values(texts: list[str]) -> list[tuple[str, Any, str]]:
    """The -p NAME:=VALUE arguments, typed."""
    found = []
    for text in texts:
        name, sep, value = text.partition(':=')
        if not sep or not name:
            raise UsageError(f'-p {text!r}: expected NAME:=VALUE (e.g. -p kp:=0.003)')
        if not value.strip():
            raise UsageError(f'-p {text!r}: no value after :=')
        found.append(_named(name, load_yaml(value, f'-p {text!r}'), f'-p {name}'))
    return found


def _node_pattern(key: str) -> re.Pattern[str]:
    """A params file's node key ('/**', 'bldc_commutator', '/ns/*') as a regular expression
    over fully qualified node names (as rcl matches them: * one name, ** any)."""
    key = key if key.startswith('/') else '/' + key
    parts = []
    for token in re.split(r'(\*\*|\*)', key):
        parts.append('.*' if token == '**' else '[^/]*' if token == '*' else re.escape(token))
    return re.compile(''.join(parts) + '$')


def file_values(path: Path, namespace: str) -> list[tuple[str, Any, str]]:
    """The parameters a ROS params file gives the commutator node (its name in the drive's
    namespace, or a wildcard), in the file's order."""
    document = load_yaml_file(path, f'--commutator-params {path}')
    if not isinstance(document, dict):
        raise UsageError(f'--commutator-params {path}: expected a ROS params file (NODE: '
                         '{ros__parameters: {...}})')
    full = f'{namespace}/{NODE_NAME}'
    found: list[tuple[str, Any, str]] = []
    matched = []
    for key, entry in document.items():
        if not isinstance(key, str) or not _node_pattern(key).match(full):
            continue
        params = entry.get('ros__parameters') if isinstance(entry, dict) else None
        if not isinstance(params, dict):
            raise UsageError(f'--commutator-params {path}: {key}: expected ros__parameters: '
                             '{...}')
        matched.append(key)
        for name, value in _flat(params):
            found.append(_named(name, value, f'{path}'))
    if not matched:
        keys = ', '.join(str(k) for k in document) or 'none'
        raise UsageError(f'--commutator-params {path}: no parameters for {full} (its node '
                         f'keys: {keys}; use /** or {NODE_NAME})')
    return found


def _flat(params: dict, prefix: str = '') -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for name, value in params.items():
        if isinstance(value, dict):
            out += _flat(value, f'{prefix}{name}.')
        else:
            out.append((f'{prefix}{name}', value))
    return out


# -- the report -------------------------------------------------------------------------------
def code_text(code: int, bits: int) -> str:
    return f'{code} ({code:0{bits}b})'


def describe(c: StopComparison, bits: int) -> str:
    """One differing stop, in one line."""
    where = f'stop {c.seq}' + (f' of run {c.run + 1}' if c.run else '')
    sector = 'none' if c.sector is None else str(c.sector)
    recorded = c.recorded.text() if c.recorded is not None else 'none in the bag'
    if c.replayed is not None:
        replayed = c.replayed.text()
    else:
        replayed = f'refused ({c.refused})' if c.refused else 'none'
    line = (f'{where}, t = {seconds_text(c.stamp_ns)} s, Hall code {code_text(c.code, bits)}, '
            f'sector {sector}: recorded {recorded}; replayed {replayed}')
    if c.ticks_differing:
        line += (f'; {c.ticks_differing} of {c.ticks} current-loop ticks the plant ran before '
                 'it differ')
        tick = c.first_tick
        if tick is not None:
            line += (f', the first at t = {seconds_text(tick.stamp_ns)} s (Hall code '
                     f'{code_text(tick.code, bits)}): recorded {tick.recorded.text()}; '
                     f'replayed {tick.replayed.text()}')
    return line


def csv_row(c: StopComparison) -> list[Any]:
    rec, rep = c.recorded, c.replayed
    return [c.seq, seconds_text(c.stamp_ns), c.code, '' if c.sector is None else c.sector,
            '' if rec is None else rec.duties_text(' '), '' if rec is None else rec.wake_ns,
            '' if rep is None else rep.duties_text(' '), '' if rep is None else rep.wake_ns,
            int(c.equal), c.ticks, c.ticks_differing, c.run]


def header(recording: Recording, values: dict[str, Any], overrides: dict[str, Any],
           node: bool) -> str:
    mode = values['control_mode']
    if mode == 'torque':
        setpoint = f'torque_setpoint {values["torque_setpoint"]:g} N*m'
    else:
        setpoint = f'speed_setpoint {values["speed_setpoint"]:g} rad/s'
    changed = ', '.join(f'{k} {v}' for k, v in overrides.items())
    where = 'into commutator_node over DDS' if node else 'in process'
    drive = f' ({recording.topics.namespace})' if recording.topics.namespace else ''
    if not recording.described:
        return (f'replay of {recording.source}{drive} {where}: the recording has no '
                'commutator_description (a commutator of its own?): the running one\'s '
                'parameters are not checked against it')
    return (f'replay of {recording.source}{drive} {where}: {values["hall_count"]} Halls, '
            f'control_mode {mode}, {setpoint}'
            + (f'; {"expected of it" if node else "overridden"}: {changed}' if changed else ''))


def node_differences(described: dict[str, Any] | None, values: dict[str, Any]) -> list[str]:
    """Where a running commutator's description differs from what the replay expects."""
    if described is None:
        return ['the running commutator published no description: its parameters are not '
                'checked against the recording']
    got = dict(described.get('parameters', {}))
    for name in ('current_loop_in_plant', 'speed_setpoint', 'torque_setpoint'):
        if described.get(name) is not None:
            got[name] = described[name]
    return [f'{name} is {got[name]!r} there, {values[name]!r} in the replay'
            for name in got if name in values and got[name] != values[name]]


def main(argv: list[str]) -> int:
    ours, ros_args = split_ros_args(argv)
    opts = build_parser().parse_args(ours)                  # exits 2 on a bad flag
    if ros_args and not opts.node:
        return user_error(PROG, '--ros-args go to the DDS participant of --node; without '
                          '--node the replay runs in process')
    try:
        recording = Recording(opts.bag, opts.namespace, described=not opts.node)
        given = []
        if opts.commutator_params is not None:
            given += file_values(opts.commutator_params, recording.topics.namespace)
        given += param_values(opts.param)
        overrides = check_overrides(given)
        values = starting_values(recording.description, overrides, recording.source)
        in_process = InProcessCommutator(values)       # the node refuses what this refuses
    except (BagError, UsageError, ParameterError) as exc:
        return user_error(PROG, exc)
    if opts.output is not None:
        try:
            out: TextIO | None = open(opts.output, 'x', newline='')  # noqa: SIM115
        except FileExistsError:
            return user_error(PROG, f'{opts.output} already exists: refusing to overwrite it')
        except OSError as exc:
            return user_error(PROG, f'{opts.output}: {exc.strerror or exc}')
    else:
        out = None
    node = None
    finished = False
    failures: tuple[type[Exception], ...] = (BagError, UsageError, ParameterError)
    try:
        answerer: Any = in_process
        if opts.node:
            from ..nodes.replay_node import NoAnswerError
            failures += (NoAnswerError,)
            node = _connect(recording, values, opts.timeout, ros_args)
            answerer = node
        print(header(recording, values, overrides, opts.node), flush=True)
        code = _report(recording, answerer, out, opts, in_process.drive.params.inputs)
        finished = True
        return code
    except failures as exc:
        return user_error(PROG, exc)
    finally:
        if node is not None:
            node.close()
        if out is not None:
            out.close()
            if not finished:                      # the file this command created, half written
                with contextlib.suppress(OSError):
                    opts.output.unlink()


def _connect(recording: Recording, values: dict[str, Any], timeout: float,
             ros_args: list[str]) -> Any:
    from bldc_commutator_pkg.node.rcl_access import internals_missing  # rclpy: now

    from ..nodes.replay_node import NodeAnswerer
    missing = internals_missing(f'{PROG} --node')
    if missing is not None:
        raise BagError(missing)
    try:
        node = NodeAnswerer(recording.topics, timeout=timeout, ros_args=ros_args, prog=PROG,
                            hall_count=values["hall_count"])
    except Exception as exc:           # a malformed --ros-args (rclpy's own exceptions)
        raise UsageError(f'--ros-args: {exc}') from None
    try:
        node.connect()
    except BaseException:
        node.close()
        raise
    for line in (node_differences(node.description, values) if recording.described else ()):
        print(f'{PROG}: warning: the running commutator differs: {line}', file=sys.stderr)
    return node


def _report(recording: Recording, answerer: Any, out: TextIO | None,
            opts: argparse.Namespace, bits: int) -> int:
    summary, states = Summary(), StateCheck()
    writer = csv.writer(out) if out is not None else None
    if writer is not None:
        writer.writerow(CSV_COLUMNS)
    clock = time.perf_counter if opts.node else time.process_time
    started = clock()
    printed = 0
    for c in compare(recording, answerer, summary, None if opts.node else states):
        if writer is not None:
            writer.writerow(csv_row(c))
        if not c.equal and printed < opts.max_report:
            print(describe(c, bits))
            printed += 1
    summary.seconds = clock() - started
    if summary.differing > printed:
        print(f'... and {summary.differing - printed} more differing stops'
              + ('' if out is not None else ' (-o OUT.csv lists every stop)'))
    ticks = (f' ({summary.ticks} current-loop ticks run by the plant replayed with them)'
             if summary.ticks else '')
    if summary.identical:
        print(f'identical: {summary.stops} of {summary.stops} stops{ticks}')
    else:
        first = summary.first
        assert first is not None
        print(f'first divergence at {describe(first, bits)}')
        print(f'differing: {summary.differing} of {summary.stops} stops'
              + (f', {summary.ticks_differing} of {summary.ticks} current-loop ticks'
                 if summary.ticks else '')
              + (f'; {summary.without_record} without a recorded answer'
                 if summary.without_record else ''))
    if states.compared:
        same = states.compared - len(states.differing)
        text = (f'commutator states sent for the plant\'s shadow: {same} of {states.compared} '
                'identical to the replayed commutator\'s')
        if states.differing:
            text += (f' (the first differs at stop {states.differing[0]}: the replayed '
                     'commutator is not in the recorded one\'s state, e.g. other parameters or '
                     'code, or a node parameter the description does not carry, such as '
                     'pretorque)')
        print(text)
    for note in recording.notes():
        print(f'{PROG}: note: {note}', file=sys.stderr)
    rate = summary.stops_per_s
    how = 'wall time, over DDS' if opts.node else 'CPU time, in process'
    print(f'{PROG}: {summary.stops} stops in {summary.seconds:.3f} s ({how}): '
          f'{rate:,.0f} stops/s' if math.isfinite(rate) else
          f'{PROG}: {summary.stops} stops', file=sys.stderr)
    return 0 if summary.identical else 1
