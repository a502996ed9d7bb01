"""bldc_launch: start the plant and the commutator as separate processes from one YAML config.

Each child's output is printed with its name in front. A run ends when the plant finishes
(its `duration`), when any child exits otherwise (a node that fails, or the plant at a fault:
the launcher sets its exit_on_fault), or on Ctrl-C, SIGTERM or SIGHUP. Then every child still
running is stopped by its PID, the nodes together, then a recorder (so it records all they
say): SIGINT, then SIGTERM and SIGKILL after a grace period each. The launcher says which
child ended the run, with its exit code and its last error line, and exits non-zero if one
failed; 0 when the run finished or was stopped. A child dies with the launcher, even with a
SIGKILL of it (the kernel's parent-death signal). --composed runs both nodes in one process;
--record (or -o/--output DIR) also records the run: with bldc_bag record, or with --composed
from inside the drive's process (every message as it is published, no DDS in between).
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TextIO

import yaml

from bldc_commutator_pkg.interface.specs import Spec

from ..argtypes import (
    OneLineParser,
    UsageError,
    spec_value,
    user_error,
    warn_deprecated,
)
from . import processes
from .options import add_output, default_bag_dir
from .ros_values import load_yaml_file

GRACE = Spec('grace', 's', 'seconds a child stopped is given after SIGINT, then after '
             'SIGTERM, before SIGKILL', default=5.0, low=0.0, low_open=True, high=3600.0)
NODE_NAMES = {'plant': 'bldc_plant', 'commutator': 'bldc_commutator'}
RECORDER = 'record'          # the child that records the run: started first, stopped last
MODULES = {'plant': 'bldc_sim_pkg.nodes.plant_node',
           'commutator': 'bldc_commutator_pkg.node.commutator_node',
           'composed': 'bldc_sim_pkg.nodes.composed'}


def default_config() -> Path:
    return Path(str(resources.files('bldc_sim_pkg').joinpath('config', 'launch_default.yaml')))


def read_config(path: Path) -> dict:
    config = load_yaml_file(path, f'config {path}')
    if not isinstance(config, dict):
        raise UsageError(f'config {path}: expected a mapping with plant: and commutator:')
    allowed = ('namespace', 'plant', 'commutator')
    unknown = sorted(set(config) - set(allowed))
    if unknown:
        raise UsageError(f'config {path}: unknown key(s) {", ".join(unknown)} (allowed: '
                         f'{", ".join(allowed)})')
    for key in ('plant', 'commutator'):
        config[key] = config.get(key) or {}
        if not isinstance(config[key], dict):
            raise UsageError(f'config {path}: {key} must be a mapping of ROS parameters')
    ns = config.get('namespace') or ''
    if ns and not ns.startswith('/'):
        ns = '/' + ns
    config['namespace'] = ns.rstrip('/')
    return config


def params_file(config: dict, directory: str) -> str:
    """The config's node parameters as a ROS params file (fully qualified node names)."""
    ns = config['namespace']
    content = {f'{ns}/{NODE_NAMES[key]}': {'ros__parameters': config[key]}
               for key in ('plant', 'commutator')}
    path = os.path.join(directory, 'bldc_launch_params.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(content, f)
    return path


def check_new_bag(directory: Path) -> None:
    if directory.exists():
        raise UsageError(f'-o/--output {directory}: it exists already (a bag is never '
                         'overwritten)')


def recorder_command(directory: Path, namespace: str) -> list[str]:
    """`bldc_bag record` of the drive's topics (all of them without a namespace) into the new
    bag directory `directory`; the launcher starts it first and stops it last."""
    check_new_bag(directory)
    argv = [sys.executable, '-m', 'bldc_sim_pkg.cli.bag', 'record', '-o', str(directory)]
    if not namespace:
        return argv + ['-a']
    return argv + ['-e', f'^({re.escape(namespace)}/.*|/clock|/diagnostics)$']


# A line a child prints that says what went wrong: a ROS log line at ERROR or FATAL (its level,
# stamp and node name dropped), the last line of a Python traceback, or a command's one-line
# error.
ROS_ERROR = re.compile(r'^\[(?:ERROR|FATAL)\] \[[^\]]*\] \[[^\]]*\]: (.*)$')
EXCEPTION = re.compile(r'^[A-Za-z_][\w.]*(?:Error|Exception|Interrupt)\b(?::.*)?$')
COMMAND_ERROR = re.compile(r'^[\w ]+: (?:error: )?.*\b(?:error|must|refused|cannot|not)\b')


def error_text(line: str) -> str | None:
    """What `line` says went wrong, or None if it is not an error line."""
    line = line.strip()
    found = ROS_ERROR.match(line)
    if found:
        return found.group(1)
    return line if EXCEPTION.match(line) or COMMAND_ERROR.match(line) else None


class Child:
    """A started child whose output is relayed line by line, its name in front, to `out`; the
    last error line it printed (or its last line) is kept for the reason a run ended."""

    def __init__(self, name: str, argv: list[str], out: TextIO, env: dict[str, str],
                 keep_fds: tuple[int, ...] = ()):
        self.name = name
        self.out = out
        self.last_line = ''
        self.last_error = ''
        self.proc = processes.start(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True, env={**env, 'PYTHONUNBUFFERED': '1'},
                                    pass_fds=keep_fds)
        self.reader = threading.Thread(target=self._relay, daemon=True)
        self.reader.start()
        say(out, f'started {name} (pid {self.proc.pid})')

    def _relay(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.out.write(f'[{self.name}] {line}')
            self.out.flush()
            if line.strip():
                self.last_line = line.strip()
                self.last_error = error_text(line) or self.last_error

    def reason(self) -> str:
        """Its last error line, or else its last line."""
        self.reader.join(1.0)                  # the output it printed before it exited
        return self.last_error or self.last_line or 'it printed nothing'

    def stop(self, grace: float) -> int:
        return stop_together([self], grace)[0]


def stop_together(children: list[Child], grace: float) -> list[int]:
    codes = processes.stop_together([c.proc for c in children], grace)
    for child in children:
        child.reader.join(1.0)
    return codes


def say(out: TextIO, text: str) -> None:
    out.write(f'[launch] {text}\n')
    out.flush()


@dataclass
class Outcome:
    """How a run ended. ended_by: the child whose exit ended it, with its exit code and
    reason (None: the plant finished, or a stop signal came); signal: the stop signal
    received; codes: every child's exit code; stopped_badly: those stopped that exited
    otherwise than cleanly."""

    codes: dict[str, int]
    ended_by: str | None = None
    code: int = 0
    reason: str = ''
    signal: int | None = None
    stopped_badly: dict[str, int] = field(default_factory=dict)
    timed_out: float | None = None          # the run outlived this many seconds

    @property
    def failed(self) -> bool:
        return self.ended_by is not None or bool(self.stopped_badly) or bool(self.timed_out)

    @property
    def exit_code(self) -> int:
        """The launcher's: the failed child's code (1 if it was a signal or 0), 1 if one
        stopped badly, else 0 (a finished run, or one stopped by a signal)."""
        if self.ended_by is not None:
            return self.code if self.code > 0 else 1
        return 1 if self.stopped_badly or self.timed_out else 0

    def describe(self) -> str:
        """One line: why the run ended."""
        if self.ended_by is not None:
            killed = f' ({processes.signal_name(-self.code)})' if self.code < 0 else ''
            text = f'{self.ended_by} exited with code {self.code}{killed}: {self.reason}'
        elif self.signal is not None:
            text = f'stopped by {processes.signal_name(self.signal)}'
        elif self.timed_out:
            text = f'the run took over {self.timed_out:g} s of wall time: stopped'
        else:
            text = 'the run finished'
        if self.stopped_badly:
            text += '; when stopped, ' + ', '.join(f'{name} exited with code {code}' for
                                                   name, code in self.stopped_badly.items())
        return text


CLEAN_STOP = (0, -signal.SIGINT, processes.exit_code_of(signal.SIGINT))


def run(plan: list[tuple[str, list[str]]], *, grace: float = GRACE.default,
        env: dict[str, str] | None = None, out: TextIO | None = None,
        keep_fds: tuple[int, ...] = (), timeout: float | None = None) -> Outcome:
    """Start the children of `plan` (name, argv) in order; the last one (the plant, or the
    composed process) ends a run when it exits 0. Any other exit of a child, or SIGINT,
    SIGTERM or SIGHUP to this process, ends the run too. Then every child still running is
    stopped by its PID, the nodes together, then a recorder (named RECORDER) last, `grace`
    seconds for each of SIGINT, SIGTERM and SIGKILL. Call from the main thread. keep_fds:
    descriptors the children inherit (the ROS domain's lock). timeout: the wall time after
    which a run that has not ended is stopped, a failure."""
    out = out or sys.stdout
    env = dict(os.environ) if env is None else env
    children: list[Child] = []
    outcome = Outcome(codes={})
    with processes.StopSignals() as stop:
        try:
            for name, argv in plan:
                if stop.event.is_set():
                    break
                children.append(Child(name, argv, out, env, keep_fds))
            deadline = None if timeout is None else time.monotonic() + timeout
            while not stop.event.is_set() and children:
                if deadline is not None and time.monotonic() > deadline:
                    outcome.timed_out = timeout
                    break
                ended = next((c for c in children if processes.exited(c.proc.pid)), None)
                if ended is not None:
                    code = outcome.codes[ended.name] = ended.stop(grace)    # reaped only now
                    if code != 0 or ended is not children[-1]:
                        outcome.ended_by, outcome.code = ended.name, code
                        outcome.reason = ended.reason()
                        say(out, f'{ended.name} exited with code {code}: stopping the others')
                    break
                stop.event.wait(0.05)
        finally:
            # The nodes together, then a recorder (started first), so that it records all
            # they say until they end.
            left = [c for c in children if c.name not in outcome.codes]
            for stage in ([c for c in left if c.name != RECORDER],
                          [c for c in left if c.name == RECORDER]):
                running = {c.name for c in stage if not processes.exited(c.proc.pid)}
                for child, code in zip(stage, stop_together(stage, grace), strict=True):
                    outcome.codes[child.name] = code
                    if child.name in running and code not in CLEAN_STOP:
                        outcome.stopped_badly[child.name] = code
        outcome.signal = stop.received
    say(out, outcome.describe() + ('; stopped the others' if outcome.ended_by else '')
        if outcome.failed else f'{outcome.describe()}; every child stopped')
    return outcome


def plant_duration() -> Spec:
    from ..cosim.plant_run import PLANT_RUN_SPECS  # numpy and the plant: only for --duration
    return PLANT_RUN_SPECS['duration']


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Shows --record as the flag it now is: its old value (`--record DIR`) stays unlisted."""

    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if action.dest == 'record':
            return ''
        return super()._format_args(action, default_metavar)

    def _format_action_invocation(self, action: argparse.Action) -> str:
        if action.dest == 'record':
            return ', '.join(action.option_strings)
        return super()._format_action_invocation(action)


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = OneLineParser(prog='bldc_launch', description=__doc__, formatter_class=HelpFormatter)
    ap.add_argument('config', nargs='?', type=Path, default=None,
                    help='YAML config (default: the packaged config/launch_default.yaml)')
    ap.add_argument('--composed', action='store_true',
                    help='both nodes in one process')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), default=None,
                    help='overrides plant.mode: lockstep (deterministic) or realtime (paced '
                         'to the wall clock; with --composed still exact, for a robot stack)')
    ap.add_argument('--duration', type=spec_value(plant_duration, 'plant'), default=None,
                    help='sim time to run [s], overriding plant.duration (0: until Ctrl-C)')
    ap.add_argument('--namespace', default=None, help='overrides the config namespace')
    # nargs='?': `--record DIR`, the form before -o/--output, works for one more release.
    ap.add_argument('--record', nargs='?', const=True, default=False,
                    help='also record the run with bldc_bag record (the drive\'s topics, or '
                         'every topic when there is no namespace); with --composed from '
                         'inside its process (the drive\'s topics, every message)')
    add_output(ap, 'the bag directory of --record, which it implies (default: '
               'rosbag2_YYYY_MM_DD-HH_MM_SS, as ros2 bag\'s); an existing one is refused')
    ap.add_argument('--grace', type=spec_value(GRACE), default=GRACE.default,
                    help=f'{GRACE.description} (default {GRACE.default:g})')
    args = ap.parse_args(argv)
    if isinstance(args.record, str):
        value, args.record = Path(args.record), True
        if args.config is None and (value.suffix in ('.yaml', '.yml') or value.is_file()):
            args.config = value                  # `bldc_launch --record config.yaml`
        elif args.output is not None:
            ap.error('give the bag directory once, with -o/--output (--record DIR is its old '
                     'form)')
        else:
            warn_deprecated(ap.prog, '--record DIR', '--record -o DIR (or -o DIR alone)')
            args.output = value
    args.record = args.record or args.output is not None
    return args


def prepare(config: dict, *, composed: bool, record: Path | None, directory: str
            ) -> list[tuple[str, list[str]]]:
    """The children of a run of `config`, in their start order (name, argv): the recorder
    first (with `record`, a new bag directory), the plant (or the composed process) last. The
    params file goes into `directory`. Completes the config as a launched run needs it: the
    plant ends its process at a fault (so the run ends, with the reason), and with a recorder
    it starts once the recorder reads its telemetry and its stops."""
    config['plant'].setdefault('exit_on_fault', True)
    plan = []
    if record is not None and composed:
        # In process: every message written as it is published, no recorder to wait for.
        check_new_bag(record)
        config['plant']['storage'] = {'uri': str(record)}
    elif record is not None:
        plan.append((RECORDER, recorder_command(record, config['namespace'])))
        # Hall readers: the commutator and the recorder; so no sample is lost and the bag
        # replays from stop 0.
        config['plant'].setdefault('telemetry_readers', 1)
        config['plant'].setdefault('hall_readers', 2)
        # The commutator keeps its replies for the same recorder.
        config['commutator'].setdefault('gates_readers', 2)
    ros_args = ['--ros-args', '--params-file', params_file(config, directory)]
    if config['namespace']:
        ros_args += ['-r', f'__ns:={config["namespace"]}']
    nodes = ('composed',) if composed else ('commutator', 'plant')
    return plan + [(name, [sys.executable, '-m', MODULES[name], *ros_args]) for name in nodes]


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)      # exits 2 on a bad flag
    try:
        config = read_config(args.config or default_config())
        if args.duration is not None:
            config['plant']['duration'] = float(args.duration)
        if args.mode is not None:
            config['plant']['mode'] = args.mode
        if args.namespace is not None:
            config['namespace'] = ('/' + args.namespace.strip('/')) if args.namespace.strip(
                '/') else ''
        record = (args.output or default_bag_dir()) if args.record else None
        with tempfile.TemporaryDirectory(prefix='bldc_launch_') as tmp:
            plan = prepare(config, composed=args.composed, record=record, directory=tmp)
            outcome = run(plan, grace=args.grace)
    except UsageError as exc:
        return user_error('bldc_launch', exc)
    return outcome.exit_code


if __name__ == '__main__':
    sys.exit(main())
