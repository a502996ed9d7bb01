# The speed loop's state (part of CommutatorState). Duty in voltage mode, amperes of current
# reference in the cascade (control_mode current).

float64 target               # [rad/s] the set-point asked for
float64 reference            # [rad/s] the rate-limited set-point the PI follows
float64 integral             # [1 or A] the integral term
bool open_loop               # a fixed duty (set_duty) instead of the speed loop
float64 open_loop_duty       # [1] that duty, signed
float64 output               # [1 or A] the last output, signed
bool has_last_tick
float64 last_tick            # [s] time of the last tick
bool has_last_angle
float64 last_angle           # [rad] the rotor angle (mechanical, unwrapped) at the last tick
