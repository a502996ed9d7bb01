"""BLDC drive simulator for ROS 2.

Sub-packages, each importing only the layers below it:
- plant: the physics library (motor, bridge, Hall sensors, the numba engine); no ROS;
- closed_loop: the plant and the commutator library in one process, Hall-driven;
- cli: terminal commands.

This module imports nothing, so `import bldc_sim_pkg.<layer>` loads only what that layer needs.
"""
