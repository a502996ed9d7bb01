# The current-regulated modes' state (part of CommutatorState; zeros in voltage mode).

uint8 NO_LEGS = 255          # legs_before: none yet

float64 torque_command       # [N m] the torque command (control_mode torque)
float64 reference            # [A] the current reference, signed
float64 feedback             # [A] the last feedback sample
float64[6] applied           # [1] the duties applied at the last update, Q1..Q6
uint64 tick_count            # current-loop ticks (the cascade's speed loop runs every n-th)
uint64 current_ticks         # ticks run with the gates on
uint64 saturated_ticks       # of them, ticks where the PI asked for the full duty
uint64 commutations          # commutations seen
uint64 saturated_commutations  # of them, those with a saturated tick
uint8 legs_before            # bit k: leg k (0 A, 1 B, 2 C) conducted at the last commutation; NO_LEGS
bool has_last_commutation
uint8 last_commutation_sector
int8 last_commutation_direction
bool window_open             # a commutation is in progress
bool window_saturated        # it saw a saturated tick
uint8 window_released        # bit k: leg k released in it
float64 loop_integral        # [1] the current PI's integral
float64 loop_duty            # [1] its last duty
bool loop_saturated          # its last output reached duty_max
bool loop_has_last_tick
float64 loop_last_tick       # [s] time of its last tick
