"""BLDC commutator package, in three layers:

- `interface`: the drive's contract, which the plant side imports too (conventions, parameter
  specs, the wire's message layouts and codecs, the lock-step protocol); no ROS;
- `control`: the commutation library (the names below); plain Python/numpy, no ROS;
- `node`: the commutator on ROS 2, the ROS parameter declarations and the spin/main helper
  every node of the project uses.

Beside them, `command_line` (the nodes' and the commands' argument parsing) and `yaml_input`
(the one loader of YAML and files a user gives), both light.

The package's face is the control library's (`from bldc_commutator_pkg import Commutator`),
loaded on first use: a command that only parses its arguments (`--help`) or reads YAML does
not pay for numpy.
"""

import importlib
import pkgutil
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .control import *  # noqa: F403
    from .control import __all__ as __all__
else:
    # A submodule's name is left to the import system (`from . import yaml_input` asks for
    # the attribute first).
    _SUBMODULES = frozenset(m.name for m in pkgutil.iter_modules(__path__))  # noqa: F405

    def __getattr__(name: str) -> Any:
        if name not in _SUBMODULES:
            control = importlib.import_module(f'{__name__}.control')
            if name == '__all__' or name in control.__all__:
                return getattr(control, name)
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
