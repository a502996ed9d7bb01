"""The commutator library stays light: importing it loads neither numba nor the simulator."""

import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros        # every test starts processes


def test_importing_the_commutator_loads_neither_numba_nor_the_simulator():
    # A fresh interpreter: this test process has loaded both already.
    probe = ('import sys, bldc_commutator_pkg; '
             'print(sorted(m for m in sys.modules '
             'if m.split(".")[0] in ("numba", "bldc_sim_pkg", "rclpy")))')
    result = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                            check=True, timeout=60)
    assert result.stdout.strip() == '[]', result.stdout
