"""bldc_live, the live view of a running drive in Foxglove (command.py says what it does).

One concept per module: the command line (command.py), the WebSocket server and its channels
(server.py), the ROS side (node.py), the decimation (decimation.py), telemetry samples
(samples.py), sim time and the server's clock (sim_time.py), the CPU share (cpu_share.py), the
server's log on stderr (server_log.py) and the throttle of repeated reports (throttle.py).
"""

from .command import main

__all__ = ['main']
