"""The README's terminal tour, run as a user runs it: its commands are read from the README's
tour block, so the README and this test cannot drift apart.

The block's format (kept simple on purpose):

- `# shell N: ...` starts the commands of shell N; every shell but the last runs in the
  background (the nodes, each until Ctrl-C), the last one's commands run one after another
  and each must end with exit code 0;
- a comment line right after a background command, `# [INFO] [...] [node]: text`, is the line
  that shell prints once it is ready (`[...]` stands for anything); the test waits for it;
- a command's trailing comment says what it prints; `Ctrl-C after N s` in it means the test
  interrupts the command (SIGINT) after N seconds, as the user does.

The test runs them on an isolated ROS domain (the tour's `export ROS_DOMAIN_ID=...` line is the
user's way to do the same), with .venv/bin first on the PATH, in a scratch folder where
`bags/` is the repository's, and checks what the tour's comments promise.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from ros_isolation import Processes, ros_env

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
BIN = Path(sys.executable).parent
START = 120       # s: the longest start of a node (numba may compile on a cold cache)
COMMAND = 300     # s: the longest run of one tour command (bldc_compare analyses two bags)
RETRIES = 5       # runs of an echo whose few messages may all come from the other node


@dataclass
class Shell:
    number: int
    commands: list[list[str]] = field(default_factory=list)
    ready: dict[int, str] = field(default_factory=dict)        # command index -> line regex
    interrupt_after: dict[int, float] = field(default_factory=dict)


def tour_block(text: str) -> list[str]:
    """The lines of the first ```sh block under '## A terminal tour' that has '# shell 1'."""
    section = text.split('## A terminal tour', 1)[1].split('\n## ', 1)[0]
    for block in re.findall(r'```sh\n(.*?)```', section, flags=re.S):
        if re.search(r'^# shell 1\b', block, flags=re.M):
            return block.splitlines()
    raise AssertionError('README.md: no tour block with "# shell 1" under "## A terminal tour"')


def parse_tour(lines: list[str]) -> list[Shell]:
    shells: list[Shell] = []
    for line in lines:
        stripped = line.strip()
        if not stripped:
            continue
        shell = re.match(r'# shell (\d+)\b', stripped)
        if shell:
            shells.append(Shell(int(shell.group(1))))
            continue
        assert shells, f'README tour: {line!r} comes before any "# shell N"'
        current = shells[-1]
        if stripped.startswith('#'):
            said = stripped[1:].strip()
            if said.startswith('[') and current.commands:
                pattern = re.escape(said).replace(re.escape('[...]'), '.*')
                current.ready[len(current.commands) - 1] = pattern
            continue
        argv = shlex.split(stripped, comments=True)
        comment = stripped.partition('  #')[2]
        after = re.search(r'Ctrl-C after (\d+(?:\.\d+)?) s', comment)
        if after:
            current.interrupt_after[len(current.commands)] = float(after.group(1))
        current.commands.append(argv)
    return shells


def test_the_tour_block_parses():
    shells = parse_tour(tour_block(README.read_text()))
    assert [s.number for s in shells] == list(range(1, len(shells) + 1)) and len(shells) >= 2
    background, foreground = shells[:-1], shells[-1]
    assert all(s.commands for s in shells)
    assert all(len(s.commands) == 1 for s in background), 'one node per background shell'
    names = {argv[0] for s in shells for argv in s.commands}
    missing = [n for n in names if not (BIN / n).exists()]
    assert not missing, f'the tour runs commands that .venv/bin lacks: {missing}'
    assert any(argv[:2] == ['bldc_topic', 'pub'] for argv in foreground.commands)


@pytest.fixture
def scratch(tmp_path):
    (tmp_path / 'bags').symlink_to(ROOT / 'bags')
    return tmp_path


def tour_env() -> dict[str, str]:
    env = ros_env()
    env['PATH'] = f'{BIN}{os.pathsep}{env.get("PATH", "")}'
    env['VIRTUAL_ENV'] = str(BIN.parent)
    return env


class Reader:
    """A child's output lines, read in a thread (so the child never blocks on a full pipe)."""

    def __init__(self, child: subprocess.Popen) -> None:
        self.child = child
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        try:
            for line in self.child.stdout:
                self.lines.append(line)
        except (ValueError, OSError):         # the stream closed by Processes.stop
            pass

    def wait_for(self, pattern: str, timeout: float) -> bool:
        """Until a line matches `pattern` (True), the child ends or `timeout` s pass."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(re.search(pattern, line) for line in list(self.lines)):
                return True
            if self.child.poll() is not None and not self.thread.is_alive():
                return False
            time.sleep(0.05)
        return False

    def text(self) -> str:
        self.thread.join(5)
        return ''.join(self.lines)


def run_command(argv: list[str], cwd: Path, env: dict[str, str], procs: Processes,
                interrupt_after: float | None) -> tuple[int, str]:
    """One foreground command: (exit code, its output). With `interrupt_after`, SIGINT that
    long after its first line of output (when it has begun its work), as the user's Ctrl-C."""
    child = procs.start(argv, env=env, cwd=cwd)
    out = Reader(child)
    if interrupt_after is not None and out.wait_for('.', COMMAND):
        deadline = time.monotonic() + interrupt_after
        while child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    try:
        code = child.wait(timeout=COMMAND)
    except subprocess.TimeoutExpired:
        Processes.stop(child)
        raise AssertionError(f'{shlex.join(argv)} ran over {COMMAND} s:\n{out.text()}') from None
    return code, out.text()


def check(argv: list[str], out: str, state: dict[str, str]) -> bool:
    """What the tour's comments promise of this command's output; False: run it again (an
    echo whose few messages all came from the other node)."""
    line = shlex.join(argv)
    if argv[:2] == ['bldc_topic', 'pub']:
        assert 'publishing #1: ' in out, out
        if argv[2] == 'speed_command':
            state['speed'] = re.search(r'data: ([-\d.]+)', argv[4]).group(1)
    elif argv[:3] == ['bldc_topic', 'echo', 'commutator_description']:
        assert f'"speed_setpoint": {state["speed"]}' in out, out
    elif argv[:3] == ['bldc_topic', 'echo', '/diagnostics']:
        assert "message: 'running'" in out or "message: 'gates disabled'" in out, out
        ours = [block for block in out.split('\n- level:')
                if "name: '/bldc_commutator: commutator'" in block]
        if state.get('gates') == 'off':
            return any("message: 'gates disabled'" in b for b in ours)
    elif argv[:2] == ['bldc_param', 'get']:
        assert re.match(r'Double value is: [\d.]+\n', out), out
    elif argv[:2] == ['bldc_param', 'set']:
        assert out.strip() == 'Set parameter successful', out
    elif argv[:2] == ['bldc_service', 'call']:
        assert 'response:\nsuccess: True' in out, out
        if 'enable' in argv[2]:
            state['gates'] = 'off' if 'false' in argv[-1] else 'on'
            assert ('gates disabled' if state['gates'] == 'off' else 'gates enabled') in out
    elif argv[:3] == ['bldc_bag', 'record', '-a']:
        assert re.search(r'^recording to run1: \d+ topics \(', out, re.M), out
        assert re.search(r'wrote \d+ messages on \d+ topics to run1', out), out
    elif argv[:2] == ['bldc_bag', 'info']:          # a recording of the running drive
        assert re.search(r'Complete: +no \(a part of its run: /hall starts at stop \d+', out)
        assert re.search(r'Lossless: +\w', out), out
    elif argv[:2] == ['bldc_bag', 'replay']:
        assert re.search(r'^identical: (\d+) of \1 stops', out, re.M), out
    elif argv[0] == 'bldc_compare':
        assert 'p-p ripple 6-Hall vs 3-Hall' in out and 'report: out/reference/report.md' in out
    elif argv[:2] == ['bldc_node', 'list']:
        assert '/bldc_commutator' in out or '/bldc_plant' in out, out
    else:
        raise AssertionError(f'the tour test does not know what {line} promises: add it here')
    return True


def test_the_terminal_tour(scratch):
    shells = parse_tour(tour_block(README.read_text()))
    env = tour_env()
    state: dict[str, str] = {}
    with Processes() as procs:
        background = [(shell, Reader(procs.start(shell.commands[0], env=env, cwd=scratch)))
                      for shell in shells[:-1]]
        for shell, out in background:
            pattern = shell.ready.get(0)
            assert pattern is None or out.wait_for(pattern, START), (
                f'shell {shell.number} never printed {pattern!r}:\n{out.text()}')
        foreground = shells[-1]
        for i, argv in enumerate(foreground.commands):
            for _ in range(RETRIES):
                code, text = run_command(argv, scratch, env, procs,
                                         foreground.interrupt_after.get(i))
                assert code == 0 and 'Traceback' not in text, (
                    f'{shlex.join(argv)} ended with {code}:\n{text}')
                if check(argv, text, state):
                    break
            else:
                raise AssertionError(f'{shlex.join(argv)}: {RETRIES} runs, none showed what '
                                     f'the tour says:\n{text}')
            for shell, out in background:
                assert out.child.poll() is None, (f'shell {shell.number} ended during the tour:'
                                                  f'\n{out.text()}')
        # Ctrl-C in the background shells, the last started first, ends each node cleanly.
        for shell, out in reversed(background):
            assert Processes.stop(out.child) == 0, (f'shell {shell.number} did not end cleanly:'
                                                    f'\n{out.text()}')
    assert (scratch / 'out' / 'reference' / 'report.md').is_file()
