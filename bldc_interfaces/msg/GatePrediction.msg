# A predicted reply: what the commutator will answer at the previous wake time if no Hall edge
# comes first (its own update run ahead, so it is the reply, bit for bit).

float64[6] duties          # [1] Q1..Q6, each in [0, 1]
int64 wake_ns              # [ns] the wake time of that reply, or GateCommand.NO_WAKE
