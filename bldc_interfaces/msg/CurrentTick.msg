# A current-loop tick the plant ran on its copy of the commutator (a delegated current loop),
# with what it applied. It travels inside the next HallStop, where the commutator runs it
# again and checks the answer.

int64 stamp_ns             # [ns] sim time of the tick
uint8 hall_code            # the Hall code there
float64 ia                 # [A] phase currents measured at the tick
float64 ib                 # [A]
float64 ic                 # [A]
float64[6] duties          # [1] the duties applied, Q1..Q6, each in [0, 1]
int64 wake_ns              # [ns] the wake time applied (GateCommand.NO_WAKE: none)
