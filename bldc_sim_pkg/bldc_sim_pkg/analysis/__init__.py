"""Ripple analysis on arrays: steady-state windows, torque-ripple metrics, the electrical cost
and the seed's closed forms (no ROS: a bag is one source of the arrays, an in-process run
another)."""
