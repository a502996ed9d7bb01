# The Hall tracker's state: sector, faults and their recovery (part of CommutatorState).

int8 NONE = -1               # sector, last_code, raw_code, failed_sensor: none

int8 sector                  # the commutation sector, or NONE (gates off)
int64 turns                  # whole turns of the sector count (unwrapped sector = sector + turns * sectors)
int16 last_code              # the last Hall code taken as valid, or NONE
int16 raw_code               # the last code handed in, or NONE
HallFault[<=1] active_fault  # the gates-off fault in force
float64 recovery_at          # [s] when the gates come back after a fault (inf: not scheduled)
uint32 recoveries            # automatic recoveries from gates-off faults
int8 failed_sensor           # 0..5 = HA HB HC HA' HB' HC' in the 6-Hall degraded mode, or NONE
HallFault[<=64] faults       # the latest faults, oldest first
uint32[4] fault_counts       # every fault since power-on or reset: invalid_code, sector_jump, wiring, sensor_failed
float64 deadline             # [s] next synthesised edge or recovery, whichever first
int32 last_step              # the last sector step (signed)
float64 last_step_time       # [s] its time
int32 alternations           # boundary reversals in a row (chatter)
float64 rocking_demand       # [rad el.] the travel the command asked for while rocking
float64 rocking_effort       # the drive's effort when the rocking began (inf: not known)
float64 synth_at             # [s] a synthesised edge due then (inf: none)
int8 synth_step              # its step (+1, -1)
float64 last_edge_time       # [s] the last edge's time
int32 fault_run              # gates-off faults without a clean revolution between them
int32 clean_steps            # clean sector steps since the last fault
