"""The lock-step protocol, both sides, as ROS-free state machines (docs/nodes-and-protocol.md):
protocol.py (what both share), clocks.py, commutator_side.py, plant_side.py.

The plant stops where the commutator acts (a Hall edge, the wake time of the last reply, the
end of the run), sends the stop, and waits for the reply that carries the stop's sequence
number; the commutator replies with the six duties and its next wake time. Nothing depends on
when a message arrives, so a run is repeatable number for number.

- `PlantSide`: numbering the stops, the awaited reply, the predictions of the last reply and
  the stops they answered (sent with the next awaited stop), the shadow commutator of the
  delegated current loop and its ticks, and re-sends.
- `CommutatorSide`: replies (with predictions, or a delegation), the outstanding predictions
  and their check, the predicted stops and the shadow's ticks run again, repeated stops,
  commands held back while a prediction or a delegation is outstanding, and a restart when sim
  time goes back.

The transport is the caller's: the nodes move the wire's bytes (wire.py) between them over
DDS, a composed process and the in-process driver hand StopMessage and Reply objects across
directly. A `Clock` says how times cross: as integer nanoseconds (the wire's), or unrounded
(the in-process closed loop), so both runs share this code.

The commutator is duck-typed: update(t, code[, currents]) -> (duties, wake_time, ...),
snapshot(), restore(), state(), current_params.regulated, status.
"""

from .clocks import (
           EXACT_CLOCK,
           NS_CLOCK,
           Clock,
           ExactClock,
           NanosecondClock,
           QuantisedClock,
           timed_update,
)
from .commutator_side import PREDICTION_HORIZON_SECTORS, CommutatorSide, predictions
from .plant_side import PlantSide, PlantStop
from .protocol import MAX_STOP_GAP_S, OFF_DUTIES, Currents, ProtocolError

__all__ = ['EXACT_CLOCK', 'MAX_STOP_GAP_S', 'NS_CLOCK', 'OFF_DUTIES', 'PREDICTION_HORIZON_SECTORS',
           'Clock', 'CommutatorSide', 'Currents', 'ExactClock', 'NanosecondClock', 'PlantSide',
           'PlantStop', 'ProtocolError', 'QuantisedClock', 'predictions', 'timed_update']
