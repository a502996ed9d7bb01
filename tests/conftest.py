"""Shared test settings: the two tiers, the `ros` fixture, derandomized hypothesis under CI,
and no test leaves a process behind.

Tiers. A test that starts a process or a DDS participant is marked `ros`: every test in
tests/nodes and tests/cli, and elsewhere the modules that say so (`pytestmark`). One that runs
for many seconds of CPU is marked `slow`. `pytest --fast` (`make check`) runs the others, and
there a test that starts a process or a participant fails, naming the mark it lacks, so the
tier cannot drift.

The test process is made a subreaper (PR_SET_CHILD_SUBREAPER), so a process whose parent died
(a launcher's node after a SIGKILL of the launcher) stays among its descendants instead of
going to init. After each test, and after each module (its module-scoped fixtures), every
descendant that was not there before it is given a grace to exit; one still running after that
fails the test, named with its command line, and is killed so that it does not blame the next.
"""

import contextlib
import multiprocessing.pool
import os
import signal
import subprocess
from multiprocessing import resource_tracker
from pathlib import Path

import pytest
from hypothesis import settings
from ros_isolation import use_isolated_ros_domain

from bldc_sim_pkg.cli import processes

settings.register_profile('ci', derandomize=True, print_blob=True)
if os.environ.get('CI'):
    settings.load_profile('ci')

# s a process started by a test may take to exit after it: a node's shutdown (up to 4 s for
# its readers' acknowledgements) on a loaded machine, with room to spare.
LEFT_BEHIND_GRACE_S = 30.0
SUBREAPER = processes.become_subreaper()
# multiprocessing's resource tracker serves this process until it exits (Dask's local cluster
# starts it): started now, it is there before every test, not left by one.
resource_tracker.ensure_running()


# Folders whose every test starts nodes or terminal commands as processes.
ROS_FOLDERS = frozenset({'nodes', 'cli'})


def pytest_addoption(parser):
    parser.addoption('--fast', action='store_true',
                     help='the fast tier: skip tests marked ros or slow, and fail a test that '
                          'starts a process or a DDS participant')


def pytest_configure(config):
    config.addinivalue_line('markers', 'ros: starts a process or a DDS participant')
    config.addinivalue_line('markers', 'slow: runs for many seconds of CPU')


def pytest_collection_modifyitems(config, items):
    for item in items:
        if Path(str(item.fspath)).parent.name in ROS_FOLDERS:
            item.add_marker(pytest.mark.ros)
    if not config.getoption('--fast'):
        return
    kept, dropped = [], []
    for item in items:
        slow_or_ros = item.get_closest_marker('ros') or item.get_closest_marker('slow')
        (dropped if slow_or_ros else kept).append(item)
    config.hook.pytest_deselected(items=dropped)
    items[:] = kept


def _refuse(what: str):
    def refuse(*args, **kwargs):
        raise RuntimeError(f'this test {what} under --fast: mark its module '
                           f'pytestmark = pytest.mark.ros')
    return refuse


@pytest.fixture(autouse=True)
def fast_tier_guard(request, monkeypatch):
    """Under --fast, starting a process or a DDS participant fails the test."""
    if request.config.getoption('--fast'):
        # __new__, not __init__: no half-made object is left for its __del__ to trip on.
        monkeypatch.setattr(subprocess.Popen, '__new__', _refuse('starts a process'))
        monkeypatch.setattr(os, 'fork', _refuse('forks a process'))
        monkeypatch.setattr(multiprocessing.pool.Pool, '__new__',
                            _refuse('starts a process pool'))
        from rclpy.context import Context
        monkeypatch.setattr(Context, 'init', _refuse('starts a DDS participant (rclpy.init)'))
    yield


@pytest.fixture(scope='module')
def ros(request):
    """rclpy of this test process, in a ROS domain of the module's own (discovery on this
    host): the tests' own publishers, subscribers and service clients."""
    if request.config.getoption('--fast'):        # module-scoped: set up before the guard
        pytest.fail('this test uses the ros fixture (a DDS participant) under --fast: mark its '
                    'module pytestmark = pytest.mark.ros', pytrace=False)
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()


def _check_left_behind(before: set[int], what: str) -> None:
    new = processes.descendants(os.getpid()) - before
    left = processes.wait_gone(new, LEFT_BEHIND_GRACE_S)
    processes.reap(new - left)             # orphans handed to this process, now dead
    if not left:
        return
    lines = [f'{pid}: {processes.command_line(pid)}' for pid in sorted(left)]
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    processes.wait_gone(left, 5.0)
    processes.reap(left)
    pytest.fail(f'{what} left {len(left)} process(es) running {LEFT_BEHIND_GRACE_S:g} s after '
                f'it ended:\n' + '\n'.join(lines), pytrace=False)


@pytest.fixture(autouse=True, scope='module')
def no_process_left_by_the_module(request):
    before = processes.descendants(os.getpid())
    yield
    _check_left_behind(before, f'module {request.module.__name__}')


@pytest.fixture(autouse=True)
def no_process_left_by_the_test(request):
    before = processes.descendants(os.getpid())
    yield
    _check_left_behind(before, request.node.nodeid)
