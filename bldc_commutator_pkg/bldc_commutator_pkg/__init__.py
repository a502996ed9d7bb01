"""BLDC commutator library: 6-state (3-Hall) and 12-state (6-Hall) commutation, Hall faults and
redundancy, speed estimate, PI speed loop and PWM. Pure Python/numpy, no ROS."""

from .calibration import Calibration, calibrate
from .commutator import Commutator, CommutatorOutput, CommutatorStatus
from .faults import Fault, FaultKind
from .hall_geometry import NOMINAL_RISING_DEG, SENSOR_NAMES, HallLayout, code_to_sector
from .params import SPECS, CommutatorParams, SpeedLoopParams

__all__ = [
    'NOMINAL_RISING_DEG', 'SENSOR_NAMES', 'SPECS', 'Calibration', 'Commutator',
    'CommutatorOutput', 'CommutatorParams', 'CommutatorStatus', 'Fault', 'FaultKind',
    'HallLayout', 'SpeedLoopParams', 'calibrate', 'code_to_sector',
]
