"""The speed x load map: points in parallel (local processes, a local Dask cluster), honest
marks where a mode cannot do what was asked."""

import subprocess
import sys

import pytest

from bldc_sim_pkg.analysis import sweep

pytestmark = pytest.mark.ros        # every test starts processes


def test_rated_speed_light_load_hurts_rated_load_helps():
    results = sweep.run_local(sweep.grid([167.55], [0.5, 2.0]), workers=2)
    light, rated = sweep.cells(results)
    assert light.valid and rated.valid
    assert light.change_percent > 30          # 6 Halls worse at light load
    assert rated.change_percent < -10         # and better at rated load
    lines = list(sweep.summary([light, rated]))
    assert '1 where 6 Halls lower the p-p ripple, 1 where they raise it' in lines[0]


STOPPED_POOL = """
import os, signal
from bldc_sim_pkg.analysis import sweep
from bldc_sim_pkg.cli import processes
signal.signal(signal.SIGTERM, lambda signum, frame: None)    # as rclpy.init installs one
def stop_after_the_first(done, total):
    print(*processes.descendants(os.getpid()), flush=True)
    raise KeyboardInterrupt
try:
    sweep.run_local(sweep.grid([20.0, 100.0, 160.0], [0.0, 2.0]), workers=2,
                    progress=stop_after_the_first)
except KeyboardInterrupt:
    print('stopped', flush=True)
"""


def test_the_local_pool_ends_its_workers_on_an_exception_whatever_handles_sigterm_here():
    # Regression: a SIGTERM handler in the parent (rclpy's, once a test ran rclpy.init) was
    # inherited by the forked workers, and terminating the pool on an exception hung.
    from bldc_sim_pkg.cli import processes
    done = subprocess.run([sys.executable, '-c', STOPPED_POOL], capture_output=True,
                          text=True, timeout=120)
    workers, stopped = done.stdout.splitlines()
    assert done.returncode == 0 and stopped == 'stopped', done.stdout + done.stderr
    assert len(workers.split()) == 2
    assert not processes.wait_gone([int(pid) for pid in workers.split()], 30)


def test_a_point_beyond_the_drive_is_marked_not_plotted():
    (cell,) = sweep.cells(sweep.run_local(sweep.grid([228.0], [2.0]), workers=1))
    assert not cell.valid and cell.change_percent != cell.change_percent   # nan
    assert 'duty saturated' in cell.problem and 'speed not reached' in cell.problem
    assert any('not compared at 228 rad/s' in line for line in sweep.summary([cell]))


def test_the_same_points_on_a_local_dask_cluster():
    distributed = pytest.importorskip('dask.distributed')
    points = sweep.grid([135.0], [2.0])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        on_dask = sweep.run_dask(points, cluster.scheduler_address)
    local = sweep.run_local(points, workers=1)
    key = lambda r: r['hall_count']  # noqa: E731
    for a, b in zip(sorted(on_dask, key=key), sorted(local, key=key), strict=True):
        assert a['ripple_pp_median'] == b['ripple_pp_median']


def test_the_command_writes_the_map_and_refuses_nonsense(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.map', '--speeds', '135',
                           '--loads', '2', '--workers', '1', '-o', str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'map.png').stat().st_size > 10_000
    assert 'Ud = 4E at 120.0 rad/s' in (tmp_path / 'map.md').read_text()
    for argv in (['--speeds', '1:2'], ['--loads', 'nan'], ['--workers', '0'],
                 ['--motor', str(tmp_path / 'absent.yaml')]):
        bad = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.map', *argv],
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and 'Traceback' not in bad.stderr, argv
        assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]   # one line, no usage
        assert bad.stderr.startswith('bldc_map: error: ')


# -- the control mode as a dimension ----------------------------------------------------------

def test_torque_control_points_reproduce_the_feedback_finding():
    """Torque control at 100 rad/s, rated load (a fixed-speed plant commanded 2 N*m): with the
    torque estimate 6 Halls lower the p-p ripple and the mean torque is the command within 1 %;
    with the DC-link current they raise it. Counts are in the results."""
    results = sweep.run_local(
        sweep.grid([100.0], [2.0], 'torque', 'torque_estimate')
        + sweep.grid([100.0], [2.0], 'torque', 'dc_link'), workers=2)
    by = {(r['feedback'], r['hall_count']): r for r in results}
    assert all(r['control'] == 'torque' for r in results)
    estimate = sweep.cells([by['torque_estimate', 3], by['torque_estimate', 6]])[0]
    shunt = sweep.cells([by['dc_link', 3], by['dc_link', 6]])[0]
    assert estimate.valid and estimate.change_percent < -40
    assert shunt.valid and shunt.change_percent > 20
    for h in (3, 6):
        assert by['torque_estimate', h]['mean_torque'] == pytest.approx(2.0, rel=0.01)
        assert 0 <= by['torque_estimate', h]['saturated_commutations'] \
            <= by['torque_estimate', h]['commutations'] > 10
    assert by['torque_estimate', 3]['saturated_commutations'] == 0


def test_current_control_point_holds_the_speed():
    (result,) = sweep.run_local([sweep.Point(120.0, 2.0, 3, 'current', 'torque_estimate')], 1)
    assert result['valid'], result['problem']
    assert result['mean_speed'] == pytest.approx(120.0, rel=0.005)


def test_cascade_points_from_standstill_reproduce_the_feedback_finding():
    """The table over speed in docs/commutator.md: the cascade at 80 rad/s against the rated
    load from standstill (preloaded: without it the load rolls the 6-Hall rotor back and the window
    never settles). The torque estimate lets 6 Halls lower the p-p ripple, the DC-link current
    makes them raise it; both hold the speed."""
    results = sweep.run_local(sweep.grid([80.0], [2.0], 'current', 'torque_estimate')
                              + sweep.grid([80.0], [2.0], 'current', 'dc_link'), workers=2)
    by = {(r['feedback'], r['hall_count']): r for r in results}
    estimate = sweep.cells([by['torque_estimate', 3], by['torque_estimate', 6]])[0]
    shunt = sweep.cells([by['dc_link', 3], by['dc_link', 6]])[0]
    assert estimate.valid and shunt.valid, (estimate.problem, shunt.problem)
    assert estimate.change_percent < -50
    assert shunt.change_percent > 100
    for r in results:
        assert r['mean_speed'] == pytest.approx(80.0, rel=0.01)
        assert r['mean_torque'] == pytest.approx(2.0, rel=0.01)     # the load, in steady state


def test_points_refuse_a_feedback_without_a_current_loop():
    with pytest.raises(ValueError, match='feedback'):
        sweep.Point(100.0, 2.0, 3, 'voltage', 'dc_link')
    with pytest.raises(ValueError, match='control'):
        sweep.Point(100.0, 2.0, 3, 'speed')
    with pytest.raises(ValueError, match='feedback'):
        sweep.Point(100.0, 2.0, 3, 'torque', 'shunt')


def test_the_command_carries_the_control_mode(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.map', '--speeds', '100',
                           '--loads', '2', '--workers', '2', '--control', 'torque',
                           '--feedback', 'torque_estimate', '-o', str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    text = (tmp_path / 'map.md').read_text()
    assert 'torque control (torque_estimate feedback)' in text and 'fixed-speed plant' in text
    header = (tmp_path / 'map.csv').read_text().splitlines()[0].split(',')
    assert header[:2] == ['control', 'feedback'] and 'saturated_commutations' in header
    bad = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.map', '--feedback',
                          'dc_link'], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and '--feedback needs --control' in bad.stderr
