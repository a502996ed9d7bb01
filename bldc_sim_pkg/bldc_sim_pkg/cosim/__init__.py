"""Plant-side co-simulation logic, ROS-free: lock-step and real-time pacing over any transport.

The plant node drives these classes with DDS messages; `run_in_process` drives the same class
with the commutator called directly, so the two runs can be compared number for number.
"""

from .lockstep import LockstepPlant, Stop, run_in_process
from .realtime import LatencyStats, RealtimePlant

__all__ = ['LatencyStats', 'LockstepPlant', 'RealtimePlant', 'Stop', 'run_in_process']
