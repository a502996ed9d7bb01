"""What both sides of the lock-step protocol share: its error, the duties of a bridge turned
off, the phase currents' type and the largest gap between two stops of a run."""

from __future__ import annotations

OFF_DUTIES = (0.0,) * 6
Currents = tuple[float, float, float]
# A stop more than this far past the last one is no stop of a run: the commutator wakes its
# plant at least every standstill_timeout (10 s at most) and every control period.
MAX_STOP_GAP_S = 60.0


class ProtocolError(ValueError):
    """A message the protocol refuses in its state (the text says why)."""
