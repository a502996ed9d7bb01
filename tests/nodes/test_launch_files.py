"""The launch/ files for a full ROS 2 install load (skipped where launch_ros is missing)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

LAUNCH_DIR = Path(__file__).resolve().parents[2] / 'bldc_sim_pkg' / 'launch'


@pytest.mark.parametrize('path', sorted(LAUNCH_DIR.glob('*.launch.py')), ids=lambda p: p.name)
def test_launch_file_loads(path):
    pytest.importorskip('launch_ros')
    spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    names = [type(e).__name__ for e in description.entities]
    assert names.count('Node') == 2


def test_there_is_a_launch_file():
    assert list(LAUNCH_DIR.glob('*.launch.py'))
