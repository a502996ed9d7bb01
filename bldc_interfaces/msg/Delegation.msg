# The commutator lets the plant run its current loop on a copy (the shadow) at the ticks that
# follow, until the next Hall edge, the end of the run or the 512th tick.

int64 state_version        # the commutator state the plant's copy must hold
CommutatorState[<=1] state # that state, sent when the stop said the plant holds another one
