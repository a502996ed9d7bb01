"""Replaying a recorded drive into a fresh commutator and comparing its answers with the
recorded ones (`bldc_bag replay`), no rclpy: the recording read back (recording.py), the
parameters it starts from (start.py), who answers (answerers.py), what is compared
(answer.py) and the comparison stop by stop (stop_by_stop.py)."""

from .answer import Answer, StopComparison, Summary, TickDifference, seconds_text, state_bytes
from .answerers import Answerer, InProcessCommutator, Outcome
from .recording import REORDER_WINDOW, DriveTopics, RecordedStop, Recording, drive_topics
from .start import check_overrides, close_names, starting_values
from .stop_by_stop import StateCheck, compare

__all__ = ['REORDER_WINDOW', 'Answer', 'Answerer', 'DriveTopics', 'InProcessCommutator',
           'Outcome', 'RecordedStop', 'Recording', 'StateCheck', 'StopComparison', 'Summary',
           'TickDifference', 'check_overrides', 'close_names', 'compare', 'drive_topics',
           'seconds_text', 'starting_values', 'state_bytes']
