"""bldc_launch: start the plant and the commutator as separate processes from one YAML config.

Each child's output is printed with its name in front. Ctrl-C (or SIGTERM) stops every child
by its PID: SIGINT, then SIGTERM and SIGKILL after a grace period each. The launcher exits 0
when the run ended well (the plant finished, or Ctrl-C), non-zero if a child failed; either
way no child is left running. --composed runs both nodes in one process; --record (or
-o/--output DIR) also records the run with bldc_bag record.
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
from importlib import resources
from pathlib import Path

import yaml

from ..argtypes import OneLineParser, UsageError, nonnegative_float, user_error, warn_deprecated
from .options import add_output, default_bag_dir
from .ros_values import load_yaml_file

GRACE_S = 5.0
NODE_NAMES = {'plant': 'bldc_plant', 'commutator': 'bldc_commutator'}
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


def recorder_command(directory: Path, namespace: str) -> list[str]:
    """`bldc_bag record` of the drive's topics (all of them without a namespace) into the new
    bag directory `directory`; the launcher starts it first and stops it last."""
    if directory.exists():
        raise UsageError(f'-o/--output {directory}: it exists already (a bag is never '
                         'overwritten)')
    argv = [sys.executable, '-m', 'bldc_sim_pkg.cli.bag', 'record', '-o', str(directory)]
    if not namespace:
        return argv + ['-a']
    return argv + ['-e', f'^({re.escape(namespace)}/.*|/clock|/diagnostics)$']


class Child:
    def __init__(self, name: str, argv: list[str]):
        self.name = name
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, start_new_session=True,
                                     env={**os.environ, 'PYTHONUNBUFFERED': '1'})
        self.reader = threading.Thread(target=self._relay, daemon=True)
        self.reader.start()
        print(f'[launch] started {name} (pid {self.proc.pid})', flush=True)

    def _relay(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            sys.stdout.write(f'[{self.name}] {line}')
            sys.stdout.flush()

    def stop(self, grace: float = GRACE_S) -> int:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                break
            deadline = time.monotonic() + grace
            while self.proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
        code = self.proc.wait()
        self.reader.join(1.0)
        return code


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
                    help='both nodes in one process on the EventsExecutor')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), default=None,
                    help='overrides plant.mode: lockstep (deterministic) or realtime (paced '
                         'to the wall clock; with --composed still exact, for a robot stack)')
    ap.add_argument('--duration', type=nonnegative_float, default=None,
                    help='sim time to run [s], overriding plant.duration (0: until Ctrl-C)')
    ap.add_argument('--namespace', default=None, help='overrides the config namespace')
    # nargs='?': `--record DIR`, the form before -o/--output, works for one more release.
    ap.add_argument('--record', nargs='?', const=True, default=False,
                    help='also record the run with bldc_bag record (the drive\'s topics, or '
                         'every topic when there is no namespace)')
    add_output(ap, 'the bag directory of --record, which it implies (default: '
               'rosbag2_YYYY_MM_DD-HH_MM_SS, as ros2 bag\'s); an existing one is refused')
    ap.add_argument('--grace', type=nonnegative_float, default=GRACE_S,
                    help=f'seconds between SIGINT, SIGTERM and SIGKILL (default {GRACE_S:g})')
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
        recorder = None
        if args.record:
            recorder = recorder_command(args.output or default_bag_dir(), config['namespace'])
            # The plant starts once the recorder reads its telemetry and its stops (hall
            # readers: the commutator and the recorder), so no sample is lost and the bag
            # replays from stop 0.
            config['plant'].setdefault('telemetry_readers', 1)
            config['plant'].setdefault('hall_readers', 2)
    except UsageError as exc:
        return user_error('bldc_launch', exc)
    with tempfile.TemporaryDirectory(prefix='bldc_launch_') as tmp:
        ros_args = ['--ros-args', '--params-file', params_file(config, tmp)]
        if config['namespace']:
            ros_args += ['-r', f'__ns:={config["namespace"]}']
        if args.composed:
            plan = [('composed', MODULES['composed'])]
        else:
            plan = [('commutator', MODULES['commutator']), ('plant', MODULES['plant'])]
        return run(plan, ros_args, recorder, args.grace)


def run(plan, ros_args, recorder, grace) -> int:
    stopping = threading.Event()

    def on_signal(signum, frame):
        stopping.set()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    children: list[Child] = []
    failed = None
    try:
        if recorder:
            children.append(Child('record', recorder))
        for name, module in plan:
            if stopping.is_set():
                break
            children.append(Child(name, [sys.executable, '-m', module, *ros_args]))
        main_child = children[-1]            # the plant (or the composed process) ends a run
        while not stopping.is_set():
            for child in children:
                code = child.proc.poll()
                if code is None:
                    continue
                if code != 0:
                    failed = (child.name, code)
                stopping.set()
                if code == 0 and child is not main_child:
                    failed = (child.name, code)      # a node must not end by itself
                break
            stopping.wait(0.05)
    finally:
        codes = {}
        for child in reversed(children):
            codes[child.name] = child.stop(grace)
        for s, handler in old.items():
            signal.signal(s, handler)
    if failed:
        name, code = failed
        print(f'[launch] {name} exited with code {code}; stopped the others', flush=True)
        return code if code > 0 else 1
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT, 130)}
    if bad:
        print(f'[launch] children exited with {bad}', flush=True)
        return 1
    print('[launch] every child stopped', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
