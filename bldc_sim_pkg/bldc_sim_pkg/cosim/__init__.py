"""The plant side's drivers over the interface's lock-step protocol, ROS-free: the one
in-process driver (LockstepPlant, run_in_process), the closed loop of the analysis on it
(ClosedLoop), real-time pacing (RealtimePlant) and the plant node's run (PlantRun)."""

from .closed_loop import ClosedLoop, HallHarness, Trace, torque_figures
from .lockstep_plant import LockstepPlant, run_in_process
from .realtime import LatencyStats, RealtimePlant

__all__ = ['ClosedLoop', 'HallHarness', 'LatencyStats', 'LockstepPlant', 'RealtimePlant',
           'Trace', 'run_in_process', 'torque_figures']
