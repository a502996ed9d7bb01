"""SIGINT and SIGTERM end every terminal tool cleanly, as real processes: exit code 0, no
traceback, nothing left running; also as a background job of a non-interactive shell, which
starts it with SIGINT ignored (POSIX; dash does so), the case where rclpy's own handlers left a
tool with an ExternalShutdownException.

Each tool is signalled once it is where a user would stop it: publishing, printing messages,
measuring a rate, or waiting on the graph for a node, a service or a topic that is not there
(its DDS participant up), running its square (bldc_base), or comparing bags (bldc_compare,
which may also have finished: either way it ends cleanly). No fixed sleeps: each wait is for
an event (a line printed, the handler installed, the participant's threads started).
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from ros_isolation import Processes  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[2]
BAGS = REPO / 'bags'
TOPIC = [PY, '-m', 'bldc_sim_pkg.cli.topic']
START = 180.0        # s: the longest a tool takes to get where it is stopped (a loaded machine)
END = 60.0           # s: the longest a stopped tool takes to end (measured: under 1 s)
SIGTERM_CAUGHT = 1 << (signal.SIGTERM - 1)      # its bit in /proc/PID/status SigCgt
DDS_THREADS = 4      # a Python process with a DDS participant runs more threads than this


class Run:
    """A tool started directly, or as a background job of `sh -c` (SIGINT ignored at its
    start); its output lines, and its PID either way."""

    def __init__(self, procs: Processes, argv: list[str], background: bool) -> None:
        self.background = background
        wrapped = (['sh', '-c', '"$@" & echo "pid $!"; wait $!; echo "exit $?"', 'sh', *argv]
                   if background else argv)
        self.child = procs.start(wrapped)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.pid = (int(self.wait_for(r'^pid (\d+)$').split()[1]) if background
                    else self.child.pid)

    def _read(self) -> None:
        assert self.child.stdout is not None
        for line in self.child.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern: str, timeout: float = START) -> str:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for line in list(self.lines):
                if rx.search(line):
                    return line
            if self.child.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f'no line matching {pattern!r}; output:\n' + '\n'.join(self.lines))

    def status(self) -> dict[str, str]:
        text = Path(f'/proc/{self.pid}/status').read_text()
        return dict(line.split(':\t', 1) for line in text.splitlines() if ':\t' in line)

    def wait_until(self, ready: Callable[[dict[str, str]], bool], what: str,
                   timeout: float = START) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                if ready(self.status()):
                    return
            except FileNotFoundError:
                break
            time.sleep(0.02)
        raise AssertionError(f'the tool never {what}; output:\n' + '\n'.join(self.lines))

    def stop(self, sig: int) -> int:
        """Send `sig` to the tool by its PID; its exit code (a signal's death as -N)."""
        subprocess.run(['kill', f'-{sig}', str(self.pid)], check=True)
        self.child.wait(END)
        self._reader.join(5.0)
        if not self.background:
            return self.child.returncode
        code = int(self.wait_for(r'^exit \d+$', 5.0).split()[1])
        return -(code - 128) if code > 128 else code

    def output(self) -> str:
        return '\n'.join(self.lines)


def handler_installed(status: dict[str, str]) -> bool:
    return bool(int(status['SigCgt'], 16) & SIGTERM_CAUGHT)


def participant_up(status: dict[str, str]) -> bool:
    return handler_installed(status) and int(status['Threads']) > DDS_THREADS


# (name, argv, what to wait for: a regular expression of its output, or a /proc test)
TOOLS: list[tuple[str, list[str], str | Callable[[dict[str, str]], bool]]] = [
    ('bldc_topic pub -r', [*TOPIC, 'pub', 'chatter', 'std_msgs/msg/String', '{data: hi}',
                           '-r', '20', '-w', '0'], r'^publishing #2'),
    ('bldc_topic echo', [*TOPIC, 'echo', 'chatter', '--wait', '60'], r"^data: 'hi'"),
    ('bldc_topic hz', [*TOPIC, 'hz', 'chatter', '--wait', '60'], r'average rate'),
    ('bldc_topic list --expect', [*TOPIC, 'list', '--expect', '/not_there', '--wait', '60'],
     participant_up),
    ('bldc_param get', [PY, '-m', 'bldc_sim_pkg.cli.param', 'get', 'not_there', 'kp',
                        '--wait', '60'], participant_up),
    ('bldc_service call', [PY, '-m', 'bldc_sim_pkg.cli.service', 'call', 'not_there/enable',
                           'std_srvs/srv/SetBool', '{data: true}', '--wait', '60'],
     participant_up),
    ('bldc_node list --expect', [PY, '-m', 'bldc_sim_pkg.cli.node', 'list', '--expect',
                                 '/not_there', '--wait', '60'], participant_up),
    ('bldc_base', [PY, '-m', 'bldc_sim_pkg.cli.base'], r'^bldc_base: a 1 m square'),
    ('bldc_compare', [PY, '-m', 'bldc_sim_pkg.cli.compare', str(BAGS / 'rated_3hall'),
                      str(BAGS / 'rated_6hall')], handler_installed),
    ('base_node', [PY, '-m', 'bldc_sim_pkg.nodes.base_node'], participant_up),
    ('player_node', [PY, '-m', 'bldc_sim_pkg.cli.play', str(BAGS / 'rated_3hall'), '-l'],
     participant_up),
]
# The publisher the echo and hz tools listen to (stopped by SIGINT like the others).
CHATTER = TOOLS[0][1]
SIGNALS = [('SIGINT', signal.SIGINT, False), ('SIGTERM', signal.SIGTERM, False),
           ('SIGINT to a background job', signal.SIGINT, True)]


@pytest.mark.parametrize('how, sig, background', SIGNALS, ids=[s[0] for s in SIGNALS])
@pytest.mark.parametrize('name, argv, ready', TOOLS, ids=[t[0] for t in TOOLS])
def test_a_stop_signal_ends_the_tool_cleanly(name, argv, ready, how, sig, background):
    with Processes() as procs:
        publisher = None
        if name in ('bldc_topic echo', 'bldc_topic hz'):
            publisher = Run(procs, CHATTER, background=False)
            publisher.wait_for(r'^publishing #1')
        tool = Run(procs, argv, background)
        if callable(ready):
            tool.wait_until(ready, 'got ready')
        else:
            tool.wait_for(ready)
        code = tool.stop(sig)
        text = tool.output()
        assert code == 0, f'{name} after {how}: exit code {code}\n{text}'
        assert 'Traceback' not in text and 'Exception' not in text, text
        if publisher is not None:
            assert publisher.stop(signal.SIGINT) == 0, publisher.output()
        for child in procs.children:
            assert child.poll() is not None, f'{child.args[:4]} still running'
