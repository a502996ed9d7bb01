# One stop of the lock-step protocol, sent by the plant on `hall`: the plant stopped at a Hall
# edge, at the commutator's wake time or at the end of the run, and waits for the GateCommand
# whose seq is this one's. Since the last such stop the plant may have applied, without waiting,
# predictions of the last reply (predicted_stops) or its copy of the commutator's current loop
# (current_ticks); they travel here, in time order, so the commutator runs them too.

int64 NO_STATE = -1        # state_version: no copy of the commutator held; the plant offers to run its current loop
int64 NOT_DELEGATING = -2  # state_version: the plant runs no current loop (a real-time plant)

std_msgs/Header header     # stamp: sim time of the stop (integer ns); frame_id: "hall"
uint64 seq                 # 0, 1, 2, ... in the order of the stops, predicted ones included
uint8 hall_code            # the sensors as one code, HA in the most significant bit (0..7 with 3 Halls, 0..63 with 6)
uint8 hall_count           # sensors fitted: 3 or 6
bool[6] hall_levels        # HA, HB, HC, HA', HB', HC' (the bits of hall_code; the last three false with 3 Halls)
float64 ia                 # [A] phase current of phase a, sampled at the stop
float64 ib                 # [A] phase b
float64 ic                 # [A] phase c
int64 state_version        # the commutator state the plant's copy holds (>= 0), or NO_STATE, NOT_DELEGATING
PredictedStop[<=64] predicted_stops   # stops answered by a prediction since the last stop waited for
CurrentTick[<=512] current_ticks      # current-loop ticks run on the plant's copy since the last stop waited for
