"""A first start says that it compiles the engine: with an empty numba cache (a fresh
NUMBA_CACHE_DIR) building a plant prints the notice before the compile is done; with the
cache that set-up filled (make's compile_engine step) it prints nothing."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros        # every test starts processes

PROBE = ('from bldc_sim_pkg.plant import Plant, load_params; '
         'Plant(load_params()).advance(1e-3); print("built")')


def run(env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', PROBE], env=env, capture_output=True,
                          text=True, timeout=600)


def test_a_compile_is_announced_and_a_cached_start_is_quiet(tmp_path):
    fresh = run({**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)})
    assert fresh.returncode == 0, fresh.stderr
    assert fresh.stderr.count('compiling the plant engine (first start only') == 1
    assert 'built' in fresh.stdout
    cached = run(dict(os.environ))
    assert cached.returncode == 0 and 'compiling' not in cached.stderr, cached.stderr
