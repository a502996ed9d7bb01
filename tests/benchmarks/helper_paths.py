"""Puts the tests' helper folders on sys.path for a benchmark run as a script: the same list
pytest reads from pyproject.toml (`pythonpath`), so `import helper_paths` first, then
`from node_harness import ...`."""

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
with (ROOT / 'pyproject.toml').open('rb') as _file:
    _ENTRIES = tomllib.load(_file)['tool']['pytest']['ini_options']['pythonpath']
for _entry in reversed(_ENTRIES):
    if str(ROOT / _entry) not in sys.path:
        sys.path.insert(0, str(ROOT / _entry))
