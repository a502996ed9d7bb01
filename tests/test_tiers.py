"""The fast tier holds what it says: under `pytest --fast` (make check) a test that starts a
process, a process pool or a DDS participant (itself or through the ros fixture) fails, naming
the mark it lacks; without --fast the same test runs. The probe runs as a pytest of its own
with this suite's conftest."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros        # runs pytest as a process

ROOT = Path(__file__).resolve().parents[1]
PROBE = '''
import multiprocessing
import subprocess
import sys


def test_starts_a_process():
    subprocess.run([sys.executable, '-c', 'pass'], check=True)


def test_starts_a_pool():
    with multiprocessing.get_context('fork').Pool(1) as pool:
        assert pool.apply(abs, (-1,)) == 1


def test_starts_a_participant():
    import rclpy
    rclpy.init()
    rclpy.shutdown()


def test_uses_the_ros_fixture(ros):
    assert ros.ok()


def test_plain():
    assert sum(range(4)) == 6
'''


def run_probe(tmp_path: Path, *flags: str) -> str:
    (tmp_path / 'test_probe.py').write_text(PROBE)
    done = subprocess.run([sys.executable, '-m', 'pytest', '-c', str(ROOT / 'pyproject.toml'),
                           '-p', 'conftest', '-p', 'no:cacheprovider', '-q', *flags,
                           str(tmp_path / 'test_probe.py')],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    return done.stdout + done.stderr


def test_under_fast_a_test_that_starts_a_process_fails_naming_the_mark(tmp_path):
    out = run_probe(tmp_path, '--fast')
    assert '3 failed, 1 passed, 1 error' in out, out   # the ros fixture's failure: an error
    for what in ('starts a process', 'starts a process pool', 'starts a DDS participant'):
        assert f'this test {what} ' in out, out
    assert 'this test uses the ros fixture' in out, out
    assert out.count('mark its module pytestmark = pytest.mark.ros') >= 4, out


def test_without_fast_the_same_tests_run(tmp_path):
    out = run_probe(tmp_path)
    assert '5 passed' in out, out
