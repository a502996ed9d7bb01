"""Hostile YAML and files through every entry point that reads them, as real processes.

Each kind of input a probe of the tools found ending them with a traceback, a hang or gigabytes
(a typed tag with a bad value, `!!bool maybe`, a date 2001-13-45, a bad byte, 20,000 levels of
nesting, an alias bomb, a recursive alias, an integer of 5000 digits, an unknown tag; as files
also a FIFO, /dev/zero, a directory, a huge file, one just over the size cap) goes through
each entry point as a user gives it: as text (bldc_topic pub VALUES, bldc_param set VALUE,
bldc_service call VALUES, bldc_bag replay -p) or as a file (bldc_launch CONFIG, bldc_bag
replay --commutator-params, bldc_map --motor, plant_node's and base_node's motor_file, and
--params-file of commutator_node and bldc_param; the other nodes and tools, and the bag
player, take --params-file through the same check, each tried with a FIFO and an alias bomb).

Each must end with exit code 2 and one line on stderr naming the argument or file, no
traceback, within 10 s of CPU time and within 100 MB of what the same entry point uses to
refuse a missing file (or text that is not YAML). CPU time, not wall time: on a machine
loaded by other test runs a plant_node that takes 2 s to refuse took 50 s of wall time, while
what the bound is for (an alias bomb expanded, /dev/zero read) costs CPU whatever the load. A
child that has not ended after WALL_S (a FIFO waited on for ever) is killed by its PID and
fails. The measured figures are in docs/nodes-and-protocol.md#hostile-input. Each child has
4 GiB of address space at most, so a regression cannot take the machine's memory.
"""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from ros_isolation import ros_env  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[2]
BAG = str(REPO / 'bags' / 'rated_3hall')
CPU_S = 10.0                  # s of CPU time a refusal may take (measured: 0.2-2 s)
WALL_S = 180.0                # s: a child still running then has hung (measured: 0.3-2.5 s)
EXTRA_MB = 100.0              # MB above the entry point's own refusal of a plain mistake
ADDRESS_SPACE = 4 << 30       # bytes a child may map (a node maps about 1 GB)
WORKERS = 2                   # children at a time (a 2-core machine)


def _laughs() -> str:
    """Nine levels of nine aliases under `data`: 9^9 (387 million) strings once expanded
    (before the loader, a message naming the value printed it: 5.8 GB and a minute)."""
    lines = ['data:', '  a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    for i in range(8):
        name, previous = chr(98 + i), chr(97 + i)
        lines.append(f'  {name}: &{name} [{", ".join([f"*{previous}"] * 9)}]')
    return '\n'.join(lines) + '\n'


# Text an argument can hold (bytes: a byte that is not UTF-8, as a shell passes it).
TEXTS: dict[str, str | bytes] = {
    'float_of_text': '{data: !!float abc}',
    'int_of_text': '{data: !!int abc}',
    'bad_timestamp': '{data: !!timestamp 2001-13-45}',
    'bad_plain_date': '{data: 2001-13-45}',
    'bool_maybe': '{data: !!bool maybe}',
    'not_utf8': b'{data: "\xff\xfe"}',
    'deep_lists': '[' * 20_000 + ']' * 20_000,
    'deep_mappings': '{a: ' * 20_000 + '1' + '}' * 20_000,
    'alias_bomb': _laughs(),
    'recursive_alias': '&a [*a, *a]',
    'huge_integer': '{data: ' + '7' * 5000 + '}',
    'python_tag': '!!python/object/apply:os.system [echo hi]',
    'control_character': '{data: "\x07"}',
}
PLAIN_TEXT_MISTAKE = '{data: [1'          # the baseline: text that is not YAML


def make_files(directory: Path) -> dict[str, str]:
    """Each kind as a file, and the files that are no text at all."""
    files = {}
    for name, text in TEXTS.items():
        path = directory / f'{name}.yaml'
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        files[name] = str(path)
    fifo = directory / 'fifo.yaml'
    os.mkfifo(fifo)
    files['fifo'] = str(fifo)
    files['dev_zero'] = '/dev/zero'
    (directory / 'directory.yaml').mkdir()
    files['directory'] = str(directory / 'directory.yaml')
    huge = directory / 'huge.yaml'
    with open(huge, 'wb') as f:
        f.truncate(3 << 30)                              # sparse: 3 GiB of zero bytes
    files['huge'] = str(huge)
    over = directory / 'just_over_the_cap.yaml'
    over.write_bytes(b'#' * ((1 << 20) + 1))
    files['just_over_the_cap'] = str(over)
    return files


def _text_arg(prefix: str, value: str | bytes) -> str | bytes:
    return prefix.encode() + value if isinstance(value, bytes) else prefix + value


TEXT_ENTRY_POINTS = {
    'bldc_topic pub VALUES': lambda v: [PY, '-m', 'bldc_sim_pkg.cli.topic', 'pub',
                                        'speed_command', 'std_msgs/msg/Float64', v, '--once'],
    'bldc_param set VALUE': lambda v: [PY, '-m', 'bldc_sim_pkg.cli.param', 'set',
                                       'bldc_commutator', 'kp', v],
    'bldc_service call VALUES': lambda v: [PY, '-m', 'bldc_sim_pkg.cli.service', 'call',
                                           'bldc_commutator/enable', 'std_srvs/srv/SetBool', v],
    'bldc_bag replay -p': lambda v: [PY, '-m', 'bldc_sim_pkg.cli.bag', 'replay', BAG, '-p',
                                     _text_arg('kp:=', v)],
}
PLANT = [PY, '-m', 'bldc_sim_pkg.nodes.plant_node']
BASE = [PY, '-m', 'bldc_sim_pkg.nodes.base_node']
COMMUTATOR = [PY, '-m', 'bldc_commutator_pkg.node.commutator_node']
FILE_ENTRY_POINTS = {
    'bldc_launch CONFIG': lambda f: [PY, '-m', 'bldc_sim_pkg.cli.launch', f],
    'bldc_bag replay --commutator-params': lambda f: [PY, '-m', 'bldc_sim_pkg.cli.bag', 'replay',
                                                      BAG, '--commutator-params', f],
    'bldc_map --motor': lambda f: [PY, '-m', 'bldc_sim_pkg.cli.map', '--motor', f],
    'plant_node motor_file': lambda f: [*PLANT, '--ros-args', '-p', f'motor_file:={f}'],
    'base_node motor_file': lambda f: [*BASE, '--ros-args', '-p', f'motor_file:={f}'],
    'commutator_node --params-file': lambda f: [*COMMUTATOR, '--ros-args', '--params-file', f],
    'bldc_param --params-file': lambda f: [PY, '-m', 'bldc_sim_pkg.cli.param', 'get',
                                           'bldc_commutator', 'kp', '--ros-args',
                                           '--params-file', f],
}
# The same --params-file check, in every other node and tool: two kinds each.
PARAMS_FILE_ENTRY_POINTS = {
    'plant_node --params-file': PLANT,
    'base_node --params-file': BASE,
    'bldc_topic --params-file': [PY, '-m', 'bldc_sim_pkg.cli.topic', 'list'],
    'bldc_service --params-file': [PY, '-m', 'bldc_sim_pkg.cli.service', 'list'],
    'bldc_node --params-file': [PY, '-m', 'bldc_sim_pkg.cli.node', 'list'],
    'player_node --params-file': [PY, '-m', 'bldc_sim_pkg.cli.play', BAG],
}


@dataclass
class Ended:
    code: int | str
    wall: float
    cpu: float
    peak_mb: float
    stdout: str
    stderr: str


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def run_measured(argv: list, timeout: float = WALL_S) -> Ended:
    """One child to its end: exit code ('killed' if it outlived `timeout`, then stopped by
    its PID), wall and CPU time, peak resident memory (its own rusage, from wait4)."""
    start = time.monotonic()
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=ros_env(), start_new_session=True,
                            preexec_fn=_limit_address_space)
    out: list[bytes] = []
    err: list[bytes] = []
    readers = [threading.Thread(target=lambda s=s, b=b: b.append(s.read()), daemon=True)
               for s, b in ((proc.stdout, out), (proc.stderr, err))]
    for reader in readers:
        reader.start()
    killed = threading.Event()

    def kill() -> None:
        killed.set()
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGKILL)
    timer = threading.Timer(timeout, kill)
    timer.start()
    try:
        _, status, usage = os.wait4(proc.pid, 0)
    finally:
        timer.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)     # reaped here, not by Popen
    wall = time.monotonic() - start
    for reader in readers:
        reader.join(10.0)
    for stream in (proc.stdout, proc.stderr):
        stream.close()
    try:                      # nothing of its session left (a node it might have started)
        os.killpg(proc.pid, 0)
        left = True
    except (ProcessLookupError, PermissionError):
        left = False
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not left, f'{argv[:4]}: processes of its session were left running'
    return Ended('killed' if killed.is_set() else proc.returncode, wall,
                 usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0,
                 b''.join(out).decode(errors='replace'), b''.join(err).decode(errors='replace'))


def refusal_problems(label: str, ended: Ended, names: str, baseline_mb: float) -> list[str]:
    """What is wrong with how a hostile run ended (nothing: a one-line refusal in bounds)."""
    problems = []
    lines = [line for line in ended.stderr.splitlines() if line.strip()]
    if ended.code == 'killed':
        problems.append(f'still running after {WALL_S:g} s (killed by its PID)')
    elif ended.code != 2:
        problems.append(f'exit code {ended.code}, not 2')
    if 'Traceback' in ended.stderr + ended.stdout:
        problems.append('a traceback')
    if len(lines) != 1:
        problems.append(f'{len(lines)} lines on stderr, not 1: {lines[-3:]}')
    elif names not in lines[0]:
        problems.append(f'the line does not name {names!r}: {lines[0]!r}')
    if ended.cpu >= CPU_S:
        problems.append(f'{ended.cpu:.1f} s of CPU time, not under {CPU_S:g} s')
    if ended.peak_mb > baseline_mb + EXTRA_MB:
        problems.append(f'{ended.peak_mb:.0f} MB peak, above {baseline_mb:.0f} + {EXTRA_MB:g}')
    return [f'{label}: {problem}' for problem in problems]


def run_all(cases: list[tuple[str, list, str]], baseline_argv: list) -> tuple[list[str], list]:
    """The problems of every case (label, argv, the text its line must hold), run WORKERS at a
    time, against the peak memory of `baseline_argv` (a plain mistake, also refused)."""
    baseline = run_measured(baseline_argv)
    assert baseline.code == 2, (baseline_argv, baseline.stderr)
    with ThreadPoolExecutor(WORKERS) as pool:
        ended = list(pool.map(lambda case: run_measured(case[1]), cases))
    problems = []
    for (label, _, names), end in zip(cases, ended, strict=True):
        problems += refusal_problems(label, end, names, baseline.peak_mb)
    return problems, [(label, end) for (label, _, _), end in zip(cases, ended, strict=True)]


@pytest.mark.parametrize('entry', list(TEXT_ENTRY_POINTS))
def test_hostile_text_is_one_line_and_exit_code_2(entry):
    argv_of = TEXT_ENTRY_POINTS[entry]
    names = 'kp:=' if entry.endswith('-p') else entry.split()[-1]
    cases = [(f'{entry} {kind}', argv_of(text), names) for kind, text in TEXTS.items()]
    problems, _ = run_all(cases, argv_of(PLAIN_TEXT_MISTAKE))
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize('entry', list(FILE_ENTRY_POINTS))
def test_hostile_file_is_one_line_and_exit_code_2(entry, tmp_path):
    argv_of = FILE_ENTRY_POINTS[entry]
    files = make_files(tmp_path)
    cases = [(f'{entry} {kind}', argv_of(path), path) for kind, path in files.items()]
    problems, _ = run_all(cases, argv_of(str(tmp_path / 'missing.yaml')))
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize('entry', list(PARAMS_FILE_ENTRY_POINTS))
def test_every_node_and_tool_checks_its_params_file(entry, tmp_path):
    files = make_files(tmp_path)
    argv = PARAMS_FILE_ENTRY_POINTS[entry]
    cases = [(f'{entry} {kind}', [*argv, '--ros-args', '--params-file', files[kind]],
              files[kind]) for kind in ('fifo', 'alias_bomb')]
    problems, _ = run_all(cases, [*argv, '--ros-args', '--params-file',
                                  str(tmp_path / 'missing.yaml')])
    assert not problems, '\n'.join(problems)
