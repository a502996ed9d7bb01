# The plant's output samples since the last batch (sample_rate_hz, 20 kHz by default), on
# `telemetry`: one column per quantity, all of the same length, one entry per sample.

std_msgs/Header header       # stamp: sim time of the first sample (integer ns); frame_id: "telemetry"
float64[] t                  # [s] sim time of each sample
float64[] ia                 # [A] phase currents
float64[] ib                 # [A]
float64[] ic                 # [A]
float64[] va                 # [V] phase terminal voltages, to the negative DC rail
float64[] vb                 # [V]
float64[] vc                 # [V]
float64[] vn                 # [V] star point, to the negative DC rail
float64[] torque             # [N m] electromagnetic torque
float64[] omega_m            # [rad/s] mechanical speed
float64[] theta_e            # [rad] electrical angle
uint8[] hall_code            # the Hall code (HA in the most significant bit)
