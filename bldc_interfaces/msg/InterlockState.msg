# The shoot-through interlock's state (part of CommutatorState).

float64[6] output            # [1] the last duties granted, Q1..Q6
float64[6] off_since         # [s] when each switch last went off (-inf: never on)
bool settled                 # the last grant was the request in full
bool has_pattern             # the last request came with its sector's pattern
uint8[6] pattern             # that pattern: per switch 0 off, 1 chopping, 2 fully on
uint64 conflicts             # requests with both switches of a leg on, refused
