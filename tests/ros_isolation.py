"""Isolation for tests that start ROS processes: a domain of their own, and every child stopped.

- `ros_domain()` reserves a ROS_DOMAIN_ID that no other test run (or bldc_demo) on this machine
  holds, with the package's reservation (bldc_sim_pkg.cli.ros_domain: a lock file per id), so
  two test runs, or a test run and a developer's nodes, never see each other's topics.
- `ros_env()` is os.environ with that id and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
- `Processes` starts children as the terminal commands do (bldc_sim_pkg.cli.processes: a
  session of their own, dying with this process) and stops each one by its PID (SIGINT, then
  SIGTERM, then SIGKILL), whatever happened in the test.

(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

import os
import subprocess

from bldc_sim_pkg.cli import processes
from bldc_sim_pkg.cli.ros_domain import domain_env, held_domains, reserve_domain


def ros_domain() -> int:
    """A ROS_DOMAIN_ID reserved for this process (the same one on every call)."""
    held = held_domains()
    return held[0] if held else reserve_domain()


def second_ros_domain() -> int:
    """Another ROS_DOMAIN_ID reserved for this process (two domains joined by a test link)."""
    ros_domain()
    held = held_domains()
    return held[1] if len(held) > 1 else reserve_domain()


def ros_env(**extra: str) -> dict[str, str]:
    env = domain_env(ros_domain())
    env['PYTHONUNBUFFERED'] = '1'
    env.update(extra)
    return env


def use_isolated_ros_domain() -> None:
    """Put this test process itself on the reserved domain (before rclpy.init)."""
    os.environ.update(domain_env(ros_domain(), base={}))


class Processes:
    """Children started by a test; `stop_all()` (or leaving the with-block) stops each by PID."""

    def __init__(self) -> None:
        self.children: list[subprocess.Popen] = []

    def __enter__(self) -> Processes:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()

    def start(self, argv: list[str], *, env: dict[str, str] | None = None,
              **popen) -> subprocess.Popen:
        popen.setdefault('stdout', subprocess.PIPE)
        popen.setdefault('stderr', subprocess.STDOUT)
        popen.setdefault('text', True)
        child = processes.start(argv, env=env if env is not None else ros_env(), **popen)
        self.children.append(child)
        return child

    @staticmethod
    def stop(child: subprocess.Popen, grace: float = 20.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each after `grace` seconds; the exit code.
        (Generous: a loaded machine can take seconds to shut a DDS participant down, and a
        clean exit on SIGINT is what many tests assert.)"""
        code = processes.stop(child, grace)
        for stream in (child.stdout, child.stderr):
            if stream is not None and not stream.closed:
                stream.close()
        return code

    def stop_all(self) -> None:
        for child in reversed(self.children):
            self.stop(child)
