# One plant output sample as bldc_live serves it to Foxglove: the columns of a Telemetry batch
# at one sample, and the commutation sector of its Hall code. One message per sample, because
# Foxglove's Plot and State Transitions panels take one value per message against its time.
# Only the live view sends it; the plant publishes Telemetry batches.

int8 NO_SECTOR = -1          # sector: a Hall code of no sector (000 or 111 with 3 Halls, ...)

std_msgs/Header header       # stamp: sim time of the sample (integer ns, t rounded); frame_id: "telemetry"
float64 t                    # [s] sim time of the sample
float64 ia                   # [A] phase currents
float64 ib                   # [A]
float64 ic                   # [A]
float64 va                   # [V] phase terminal voltages, to the negative DC rail
float64 vb                   # [V]
float64 vc                   # [V]
float64 vn                   # [V] star point, to the negative DC rail
float64 torque               # [N m] electromagnetic torque
float64 omega_m              # [rad/s] mechanical speed
float64 theta_e              # [rad] electrical angle
uint8 hall_code              # the Hall code (HA in the most significant bit)
int8 sector                  # commutation sector of hall_code, nominal sensor layout: 0..5 with 3 Halls, 0..11 with 6; NO_SECTOR
