"""The README's tour of the base, run as a user runs it: the block under "The base in the
tour" is read from the README (the format of tests/cli/test_terminal_tour.py: `# shell N`,
the ready line, trailing comments), so the two cannot drift apart. Shell 1 (base_node) runs in
the background; shell 2's bldc_teleop in a pseudo-terminal, where the test types the key its
comment names; shell 3's commands one after another, each exit code 0 and printing what its
comment promises. Real processes on an isolated domain, each stopped by PID."""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

import pytest
from node_harness import Output, Processes, ros_env  # noqa: E402
from test_teleop import Terminal  # noqa: E402
from test_terminal_tour import parse_tour  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
RETRIES = 10            # runs of an echo until the base shows the motion typed
STATUS_RETRIES = 10     # /diagnostics: until the base follows cmd_vel


def base_block(text: str) -> list[str]:
    section = text.split('**The base in the tour.**', 1)[1]
    return re.search(r'```sh\n(.*?)```', section, flags=re.S).group(1).splitlines()


def test_the_base_tour_block_parses():
    shells = parse_tour(base_block((ROOT / 'README.md').read_text()))
    assert [s.commands[0][0] for s in shells[:2]] == ['base_node', 'bldc_teleop']
    assert all((BIN / argv[0]).exists() for s in shells for argv in s.commands)


def tour_env() -> dict[str, str]:
    env = ros_env()
    env['PATH'] = f'{BIN}{os.pathsep}{env.get("PATH", "")}'
    return env


def yaml_number(text: str, key: str) -> float:
    return float(re.search(rf'^ *{key}: ([-\d.e+]+)$', text, flags=re.M).group(1))


def check(argv: list[str], text: str) -> bool:
    """What the block's comments promise; False: run it again (the base not there yet)."""
    if argv[:3] == ['bldc_topic', 'echo', 'odom']:
        linear = text.split('twist:\n  twist:\n', 1)[1]
        return yaml_number(text, 'x') > 0.0 and abs(yaml_number(linear, 'x') - 0.5) < 0.05
    if argv[:3] == ['bldc_topic', 'echo', '/tf']:
        assert "frame_id: 'odom'" in text and "child_frame_id: 'base_link'" in text, text
        return yaml_number(text, 'x') > 0.0
    if argv[:3] == ['bldc_topic', 'echo', '/diagnostics']:
        # three publishers, each once a second: three statuses hold the base's (the wheels'
        # may all come first, their timers served in the same turn)
        return "name: '/bldc_base: base'\n  message: 'following cmd_vel'" in text
    if argv[:2] == ['bldc_base', '--urdf']:
        assert text.strip() == f'wrote {argv[2]}', text
        return True
    raise AssertionError(f'the base tour test does not know what {argv} promises: add it')


@pytest.mark.ros
def test_the_base_tour(tmp_path):
    shells = parse_tour(base_block((ROOT / 'README.md').read_text()))
    base, teleop, looks = shells
    env = tour_env()
    with Processes() as procs:
        node = procs.start(base.commands[0], env=env, cwd=tmp_path)
        out = Output(node)
        out.wait_for(base.ready[0], 120)
        keys = Terminal(procs, teleop.commands[0], env=env, cwd=tmp_path)
        keys.wait_for('currently:\tspeed ')
        typed = re.search(r'# type (\w)', (ROOT / 'README.md').read_text()).group(1)
        keys.type(typed)                     # --repeat-rate sends it on until it is matched
        for argv in looks.commands:
            statuses = argv[:3] == ['bldc_topic', 'echo', '/diagnostics']
            base_said = []
            for _ in range(STATUS_RETRIES if statuses else RETRIES):
                done = procs.start(argv, env=env, cwd=tmp_path)
                text = Output(done)
                code = done.wait(timeout=300)
                assert code == 0, f'{argv}: {code}\n{text.text()}'
                if check(argv, text.text()):
                    break
                base_said += re.findall(r"name: '/bldc_base: base'\n  message: '([^']*)'",
                                        text.text())
                time.sleep(0.2 if statuses else 1.0)
            else:
                pytest.fail(f'{argv}: none of its runs showed what the tour says (the base\'s '
                            f'statuses: {base_said}); the last:\n{text.text()}\nthe base '
                            f'said:\n{out.text()[-3000:]}')
        keys.type('\x03')                    # Ctrl-C in shell 2: a stop, and it quits
        assert keys.child.wait(timeout=60) == 0
        assert Processes.stop(node) == 0
    assert (tmp_path / 'base.urdf').read_text().startswith('<?xml')
