# A stop the plant answered with a prediction of the last reply, without waiting for the
# commutator (no Hall edge came first). It travels inside the next HallStop.

uint64 seq                 # the stop's sequence number
int64 stamp_ns             # [ns] sim time of the stop: the wake time the prediction answers
uint8 hall_code            # the Hall code there (that of the stop replied to)
float64 ia                 # [A] phase currents sampled at the stop
float64 ib                 # [A]
float64 ic                 # [A]
