"""The launcher's supervision (bldc_sim_pkg.cli.launch.run) on small real processes, no ROS:
which exit ends a run and how it is told, the recorder stopped after the nodes, the wall-time
limit, and the process helpers it stands on."""

from __future__ import annotations

import signal
import subprocess
import sys
from io import StringIO
from pathlib import Path

from bldc_sim_pkg.cli import launch, processes

PY = sys.executable


def child(code: str) -> list[str]:
    return [PY, '-c', code]


def waits_for_sigint(name: str, log: Path) -> list[str]:
    """A child that runs until SIGINT, then writes its name to `log` and exits 0; it makes
    <log>.<name> once it is ready for SIGINT."""
    return child(f'''
import signal, sys, time
def stop(signum, frame):
    with open({str(log)!r}, 'a') as f:
        f.write({name!r} + '\\n')
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
open({str(log)!r} + '.' + {name!r}, 'w').close()
while True:
    time.sleep(0.01)
''')


def after(log: Path, names: list[str], code: str) -> list[str]:
    """A child that waits until the children `names` are ready, then runs `code`."""
    files = [f'{log}.{name}' for name in names]
    return child(f'import os, sys, time\n'
                 f'while not all(os.path.exists(f) for f in {files!r}): time.sleep(0.01)\n'
                 + code)


def test_the_last_child_ending_well_ends_the_run_and_the_recorder_is_stopped_last(tmp_path):
    log = tmp_path / 'stopped'
    out = StringIO()
    outcome = launch.run([('record', waits_for_sigint('record', log)),
                          ('commutator', waits_for_sigint('commutator', log)),
                          ('plant', after(log, ['record', 'commutator'], 'pass'))], out=out)
    assert not outcome.failed and outcome.exit_code == 0, out.getvalue()
    assert outcome.codes == {'plant': 0, 'commutator': 0, 'record': 0}
    assert log.read_text().split() == ['commutator', 'record']
    assert out.getvalue().rstrip().endswith('[launch] the run finished; every child stopped')


def test_a_child_that_fails_ends_the_run_named_with_its_code_and_last_error(tmp_path):
    out = StringIO()
    log = tmp_path / 'stopped'
    outcome = launch.run([
        ('commutator', after(log, ['plant'], 'print("working");'
                             'print("[ERROR] [12.5] [bldc_commutator]: it broke");'
                             'print("goodbye"); sys.exit(3)')),
        ('plant', waits_for_sigint('plant', log))], out=out)
    assert outcome.ended_by == 'commutator' and outcome.code == 3 and outcome.exit_code == 3
    assert outcome.reason == 'it broke'
    assert outcome.codes['plant'] == 0 and (tmp_path / 'stopped').read_text() == 'plant\n'
    assert ('[launch] commutator exited with code 3: it broke; stopped the others'
            in out.getvalue())


def test_a_node_that_ends_well_before_the_plant_is_a_failure_and_a_traceback_is_its_reason():
    outcome = launch.run([('commutator', child('pass')),
                          ('plant', child('import time; time.sleep(600)'))], out=StringIO())
    assert outcome.ended_by == 'commutator' and outcome.code == 0 and outcome.exit_code == 1
    outcome = launch.run([('plant', child('raise ValueError("no such motor")'))],
                         out=StringIO())
    assert outcome.reason == 'ValueError: no such motor' and outcome.exit_code == 1


def test_a_run_that_outlives_its_wall_time_is_stopped_and_failed(tmp_path):
    out = StringIO()
    outcome = launch.run([('plant', waits_for_sigint('plant', tmp_path / 'stopped'))],
                         out=out, timeout=1.0)
    assert outcome.failed and outcome.exit_code == 1 and outcome.timed_out == 1.0
    assert '[launch] the run took over 1 s of wall time: stopped' in out.getvalue()
    assert 'plant' in outcome.codes


def test_a_child_that_ignores_sigint_and_sigterm_is_killed_after_the_grace():
    ignores = child('import signal, time\n'
                    'for s in (signal.SIGINT, signal.SIGTERM): signal.signal(s, signal.SIG_IGN)\n'
                    'print("ready", flush=True)\n'
                    'time.sleep(600)')
    proc = processes.start(ignores, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline() == 'ready\n'
    assert processes.stop(proc, 0.5) == -signal.SIGKILL
    proc.stdout.close()


def test_a_child_is_ended_when_its_parent_is_killed():
    # The parent starts a child with processes.start, prints its pid, and waits; SIGKILL of
    # the parent ends the child through the parent-death signal.
    parent = processes.start(child(
        'import sys, time\n'
        'from bldc_sim_pkg.cli import processes\n'
        f'c = processes.start([{PY!r}, "-c", "import time; time.sleep(600)"])\n'
        'print(c.pid, flush=True)\n'
        'time.sleep(600)'), stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    grandchild = int(parent.stdout.readline())
    assert processes.alive(grandchild) and grandchild in processes.descendants(parent.pid)
    parent.kill()
    assert parent.wait(timeout=60) == -signal.SIGKILL
    assert not processes.wait_gone([grandchild], 30)
    processes.reap([grandchild])               # an orphan comes to the test process
    parent.stdout.close()
