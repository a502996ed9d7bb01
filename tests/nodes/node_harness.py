"""Helpers for the node tests: node command lines, child output readers, an in-process listener.

(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

import re
import sys
import threading
import time

import numpy as np
from ros_isolation import Processes, ros_env, use_isolated_ros_domain  # noqa: E402

__all__ = ['COMMUTATOR', 'COMPOSED', 'LAUNCH', 'PLANT', 'TOPIC', 'Listener', 'Output', 'Processes',
           'ros_env', 'telemetry_table', 'use_isolated_ros_domain']

PY = sys.executable
PLANT = [PY, '-m', 'bldc_sim_pkg.nodes.plant_node']
COMMUTATOR = [PY, '-m', 'bldc_commutator_pkg.node.commutator_node']
LAUNCH = [PY, '-m', 'bldc_sim_pkg.cli.launch']
COMPOSED = [PY, '-m', 'bldc_sim_pkg.nodes.composed']
TOPIC = [PY, '-m', 'bldc_sim_pkg.cli.topic']


class Output:
    """Collects a child's output lines in a thread; wait_for(pattern) blocks until one matches."""

    def __init__(self, child):
        self.child = child
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.child.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern: str, timeout: float = 30.0) -> str:
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        seen = 0
        while time.monotonic() < deadline:
            while seen < len(self.lines):
                if rx.search(self.lines[seen]):
                    return self.lines[seen]
                seen += 1
            if self.child.poll() is not None and seen >= len(self.lines):
                self._thread.join(1.0)
                if seen >= len(self.lines):
                    break
            time.sleep(0.02)
        raise AssertionError(f'no line matching {pattern!r} within {timeout} s; '
                             f'output:\n' + '\n'.join(self.lines))

    def text(self) -> str:
        self._thread.join(2.0)
        return '\n'.join(self.lines)


class Listener:
    """An rclpy node in the test process, spun in a thread, collecting what it subscribes."""

    def __init__(self, name: str = 'test_listener'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        self.node = Node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.messages: dict[str, list] = {}
        self._lock = threading.Lock()
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._run and self.rclpy.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, msg_type, topic: str, qos=100) -> list:
        box = self.messages.setdefault(topic, [])

        def keep(msg):
            with self._lock:
                box.append(msg)
        with self._lock:
            self.node.create_subscription(msg_type, topic, keep, qos)
        return box

    def wait(self, predicate, timeout: float = 30.0, what: str = 'condition') -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            time.sleep(0.02)
        raise AssertionError(f'timed out after {timeout} s waiting for {what}')

    def set_parameter(self, client, name: str, value):
        """Set one parameter through an AsyncParameterClient; its SetParametersResult."""
        from rclpy.parameter import Parameter
        future = client.set_parameters([Parameter(name, value=value)])
        self.wait(future.done, timeout=10, what=f'set {name}')
        return future.result().results[0]

    def close(self):
        self._run = False
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


def telemetry_table(messages) -> np.ndarray:
    """Telemetry messages (bldc_interfaces/Telemetry, as rclpy gives them) joined into one
    (rows, columns) array, the columns in TELEMETRY_COLUMNS order, checking they agree."""
    from bldc_commutator_pkg.interface.wire import TELEMETRY_COLUMNS
    parts = []
    for msg in messages:
        columns = [np.asarray(getattr(msg, name), dtype=float) for name in TELEMETRY_COLUMNS]
        assert len({c.size for c in columns}) == 1, 'telemetry columns of unequal length'
        parts.append(np.column_stack(columns))
    return np.vstack(parts) if parts else np.zeros((0, len(TELEMETRY_COLUMNS)))
