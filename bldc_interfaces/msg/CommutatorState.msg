# A commutator's whole state: what a copy needs to answer every later update as the original
# would, bit for bit (the plant's copy of a delegated current loop). Times are the
# commutator's, in seconds of sim time; -inf and inf stand for "never".

rcl_interfaces/Parameter[] parameters  # the commutator, speed-loop and current-loop parameters (docs/commutator.md#parameters); an optional one left out is NOT_SET
float64[6] hall_rising_deg   # [deg el.] where the commutator believes each sensor rises: HA, HB, HC, HA', HB', HC'

float64 last_update          # [s] time of the last update (-inf: none yet)
float64 tick_origin          # [s] time of tick 0 of the current control-tick grid
int64 tick_index             # index of the next tick on that grid
float64 next_tick            # [s] its time
float64 tick_due             # [s] from when it counts as reached
bool has_last_edge           # a real Hall edge was seen since the last fault or reset
float64 last_edge_time       # [s] that edge's time
float64 last_edge_boundary   # [rad el.] its boundary, unwrapped
float64 last_edge_speed      # [rad/s el.] the averaged speed estimate then

HallTrackerState hall_tracker
SpeedEstimatorState speed_estimator
SpeedLoopState speed_loop
InterlockState interlock
CurrentRegulationState current_regulation   # zeros in control_mode voltage
