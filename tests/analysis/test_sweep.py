"""The speed x load map: points in parallel (local processes, a local Dask cluster), honest
marks where a mode cannot do what was asked."""

import subprocess
import sys

import pytest

from bldc_sim_pkg.analysis import sweep


def test_rated_speed_light_load_hurts_rated_load_helps():
    results = sweep.run_local(sweep.grid([167.55], [0.5, 2.0]), workers=2)
    light, rated = sweep.cells(results)
    assert light.valid and rated.valid
    assert light.change_percent > 30          # 6 Halls worse at light load
    assert rated.change_percent < -10         # and better at rated load
    lines = list(sweep.summary([light, rated]))
    assert '1 where 6 Halls lower the p-p ripple, 1 where they raise it' in lines[0]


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
                           '--loads', '2', '--workers', '1', '--out', str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'map.png').stat().st_size > 10_000
    assert 'Ud = 4E at 120.0 rad/s' in (tmp_path / 'map.md').read_text()
    for argv in (['--speeds', '1:2'], ['--loads', 'nan'], ['--workers', '0'],
                 ['--motor', str(tmp_path / 'absent.yaml')]):
        bad = subprocess.run([sys.executable, '-m', 'bldc_sim_pkg.cli.map', *argv],
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and 'Traceback' not in bad.stderr, argv
        assert bad.stderr.strip().splitlines()[-1].startswith('bldc_map: error: ')
