# The three phase currents, on `phase_currents` (every state_period of sim time).

std_msgs/Header header       # stamp: sim time; frame_id: "phases_abc"
float64 ia                   # [A] into phase a
float64 ib                   # [A]
float64 ic                   # [A]
