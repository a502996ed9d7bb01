"""Whatever ends a command that starts processes, none of its processes is left: SIGINT (as a
Ctrl-C at the terminal sends it, to the command's process group), SIGTERM and SIGKILL to the
command, for bldc_launch (recording), bldc_demo over ROS 2, bldc_map on local workers,
base_node and bldc_bag record. Every process under the command is read from /proc (by PID) once
it runs, and each must be gone within a bounded time after the signal.

The test process is a subreaper (tests/conftest.py): a child orphaned by a SIGKILL comes to it,
so it is reaped here once dead.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable

import pytest
from node_harness import LAUNCH, Output, Processes  # noqa: E402

from bldc_sim_pkg.cli import processes  # noqa: E402

PY = sys.executable
START_S = 120        # s: the longest start of a run (numba may compile on a cold cache)
GONE_S = 30          # s: bound for the last process to go (a node's shutdown is about 4 s)
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]
# The exit code of each command after each signal: the launcher, the nodes and the recorder
# end a stopped run cleanly; the demo and the map say they were stopped (128 + the signal).
STOPPED = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -signal.SIGKILL}
CLEAN = {signal.SIGINT: 0, signal.SIGTERM: 0, signal.SIGKILL: -signal.SIGKILL}


def wait_until(condition: Callable[[], bool], what: str, child, out: Output) -> None:
    deadline = time.monotonic() + START_S
    while not condition():
        if child.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f'{what}: not within {START_S} s (exit code '
                                 f'{child.poll()}); output:\n{out.text()}')
        time.sleep(0.05)


def signal_and_check(procs: Processes, child, out: Output, sig: int, codes: dict[int, int]
                     ) -> set[int]:
    """Send `sig` to `child` (SIGINT to its process group, as a terminal does), then assert its
    exit code and that every process under it before the signal is gone; those processes."""
    family = processes.descendants(child.pid)
    if sig == signal.SIGINT:
        os.killpg(child.pid, sig)
    else:
        os.kill(child.pid, sig)
    code = child.wait(timeout=START_S)
    left = processes.wait_gone(family, GONE_S)
    processes.reap(family)                 # orphans of a SIGKILL come to this process
    assert not left, {pid: processes.command_line(pid) for pid in left}
    assert code == codes[sig], out.text()
    return family


def started(out: Output, name: str) -> bool:
    return any(f'started {name} (pid' in line for line in out.lines)


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_the_launcher_leaves_no_process(tmp_path, sig):
    with Processes() as procs:
        launcher = procs.start(LAUNCH + ['--grace', '10', '-o', str(tmp_path / 'bag')])
        out = Output(launcher)
        wait_until(lambda: any('lockstep run' in line for line in out.lines),
                   'the plant running', launcher, out)
        family = signal_and_check(procs, launcher, out, sig, CLEAN)
    assert len(family) == 3, family           # the recorder, the commutator, the plant
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()     # the recorder ended its bag


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_the_demo_leaves_no_process(tmp_path, sig):
    demo = tmp_path / 'demo'
    log = demo / '3hall_launch.log'
    with Processes() as procs:
        child = procs.start([PY, '-m', 'bldc_sim_pkg.cli.demo', '-o', str(demo)])
        out = Output(child)
        wait_until(lambda: log.exists() and 'lockstep run' in log.read_text(),
                   'the 3-Hall plant running', child, out)
        family = signal_and_check(procs, child, out, sig, STOPPED)
    assert len(family) == 3, family
    if sig != signal.SIGKILL:
        assert f'bldc_demo: stopped by {sig.name} during the 3-Hall run' in out.text()
        assert f'stopped by {sig.name}; every child stopped' in log.read_text()


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_the_map_leaves_no_worker(tmp_path, sig):
    with Processes() as procs:
        child = procs.start([PY, '-m', 'bldc_sim_pkg.cli.map', '--speeds', '20:220:10',
                             '--loads', '0:3:10', '--workers', '2', '-o', str(tmp_path)])
        out = Output(child)
        wait_until(lambda: len(processes.descendants(child.pid)) >= 2, 'two workers', child,
                   out)
        family = signal_and_check(procs, child, out, sig, STOPPED)
    assert len(family) >= 2
    assert not (tmp_path / 'map.csv').exists()
    if sig != signal.SIGKILL:
        assert 'Traceback' not in out.text(), out.text()
        assert f'bldc_map: stopped by {sig.name}; its workers are stopped' in out.text()


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_the_base_node_leaves_no_process(sig):
    with Processes() as procs:
        child = procs.start([PY, '-m', 'bldc_sim_pkg.nodes.base_node'])
        out = Output(child)
        wait_until(lambda: any('base on' in line for line in out.lines), 'the base running',
                   child, out)
        family = signal_and_check(procs, child, out, sig, CLEAN)
    assert family == set()                 # it starts no process: both drives run in it


@pytest.mark.parametrize('sig', SIGNALS, ids=lambda s: s.name)
def test_the_recorder_leaves_no_process(tmp_path, sig):
    with Processes() as procs:
        child = procs.start([PY, '-m', 'bldc_sim_pkg.cli.bag', 'record', '-a', '-o',
                             str(tmp_path / 'bag')])
        out = Output(child)
        wait_until(lambda: any('recording to' in line for line in out.lines), 'recording',
                   child, out)
        family = signal_and_check(procs, child, out, sig, CLEAN)
    assert family == set()                 # the recorder starts no process
