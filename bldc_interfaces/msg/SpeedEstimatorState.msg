# The speed estimate's state: the latest real Hall edges (part of CommutatorState).

float64[] edge_times         # [s] the edges kept, oldest first
float64[] edge_boundaries    # [deg el.] their boundaries, unwrapped
float64[] steps              # [deg el.] the |boundary steps| between them
float64 average              # [rad/s el.] the average over them
