"""bldc_teleop in a pseudo-terminal, as a user types at it: each key gives the command
teleop_twist_keyboard's bindings say (TwistStamped by default, Twist with --unstamped), the
speed keys step the speeds by 10 %, Ctrl-C sends a stop and quits with exit code 0; without
a terminal it is one line and exit code 2. Real processes over DDS on an isolated domain."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pytest
from node_harness import Listener, Processes, ros_env  # noqa: E402

from bldc_sim_pkg.cli.teleop import MOVE_BINDINGS, Keyboard  # noqa: E402

TELEOP = [sys.executable, '-m', 'bldc_sim_pkg.cli.teleop']


class Terminal:
    """A child on a pseudo-terminal: type(keys), and what it printed so far."""

    def __init__(self, procs: Processes, argv: list[str], **popen) -> None:
        self.master, slave = os.openpty()
        self.child = procs.start(argv, stdin=slave, stdout=slave, stderr=slave, **popen)
        os.close(slave)
        self.text = ''
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            self.text += data.decode(errors='replace')

    def type(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.text:
            assert time.monotonic() < deadline, f'never printed {text!r}: {self.text!r}'
            time.sleep(0.02)


def twist_of(msg):
    return msg.twist if hasattr(msg, 'header') else msg


def drive(ros, procs, argv, kind, expected):
    """Type each key of `expected` (key, linear.x, angular.z, linear.y), each once the
    previous command has arrived; then Ctrl-C."""
    listener = Listener('teleop_listener')
    try:
        received = listener.subscribe(kind, 'cmd_vel')
        term = Terminal(procs, argv)
        term.wait_for('currently:\tspeed ')
        listener.wait(lambda: listener.node.count_publishers('/cmd_vel') == 1, 60,
                      'the teleop on cmd_vel')
        # DDS matches in both directions: wait for the teleop's writer to see this reader too
        time.sleep(0.5)
        for key, x, th, y in expected:
            before = len(received)
            term.type(key)
            listener.wait(lambda b=before: len(received) > b, 30, f'the command of {key!r}')
            twist = twist_of(received[-1])
            assert (twist.linear.x, twist.angular.z, twist.linear.y) == pytest.approx(
                (x, th, y)), key
        before = len(received)
        term.type('\x03')
        assert term.child.wait(timeout=60) == 0, term.text
        listener.wait(lambda: len(received) > before, 30, 'the stop on Ctrl-C')
        last = twist_of(received[-1])
        assert (last.linear.x, last.angular.z) == (0.0, 0.0)
        return received, term
    finally:
        listener.close()


@pytest.mark.ros
def test_the_keys_give_teleop_twist_keyboard_s_commands_stamped(ros):
    from geometry_msgs.msg import TwistStamped
    expected = [('i', 0.5, 0.0, 0.0), ('q', 0.55, 0.0, 0.0), ('j', 0.0, 1.1, 0.0),
                ('o', 0.55, -1.1, 0.0), ('x', 0.495, -1.1, 0.0), ('k', 0.0, 0.0, 0.0),
                ('e', 0.0, 0.0, 0.0), ('m', -0.495, -1.21, 0.0), ('J', 0.0, 0.0, 0.495),
                ('u', 0.495, 1.21, 0.0), ('?', 0.0, 0.0, 0.0)]
    with Processes() as procs:
        received, term = drive(ros, procs, TELEOP, TwistStamped, expected)
    assert all(m.header.stamp.sec > 0 for m in received)       # the node's clock
    assert 'currently:\tspeed 0.55\tturn 1.1 ' in term.text       # after q


@pytest.mark.ros
def test_unstamped_sends_twist(ros):
    from geometry_msgs.msg import Twist
    expected = [(',', -1.0, 0.0, 0.0), ('l', 0.0, -2.0, 0.0), ('z', 0.0, -1.8, 0.0)]
    with Processes() as procs:
        drive(ros, procs, [*TELEOP, '--unstamped', '--speed', '1', '--turn', '2'], Twist,
              [(k, x, th, y) for k, x, th, y in expected])


def test_the_keyboard_state_machine_is_teleop_twist_keyboard_s():
    keyboard = Keyboard()
    assert keyboard.key('i')[0] == (0.5, 0.0, 0.0, 0.0)
    for _ in range(14):                       # the 15th speed change shows the keys again
        keyboard.key('w')
    command, said = keyboard.key('w')
    assert command[0] == pytest.approx(0.5 * 1.1 ** 15) and len(said) == 2
    assert 'u    i    o' in said[1]
    assert set(MOVE_BINDINGS) == set('uiojlm,.UIOJLM<>tb')          # k: stop, as any other


@pytest.mark.ros
def test_without_a_terminal_it_is_one_line_and_exit_code_2():
    done = subprocess.run(TELEOP, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=60, env=ros_env())
    assert done.returncode == 2
    assert done.stderr == 'bldc_teleop: error: standard input is not a terminal (it reads keys)\n'
    bad = subprocess.run([*TELEOP, '--speed', '-1'], stdin=subprocess.DEVNULL,
                         capture_output=True, text=True, timeout=60, env=ros_env())
    assert bad.returncode == 2 and bad.stderr.count('\n') == 1
