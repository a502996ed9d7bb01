"""Commands that are never starved: each drive (base_node, commutator_node with plant_node,
composed in real time and in lock-step) in real processes on an isolated domain, every command
topic it subscribes flooded by a process of its own as fast as it can (up to 10 kHz a topic);
then a parameter get and `enable false` to every commutator (both wheels of a base) are
answered, the gates (a base: both wheels' torque) go off and stay off, and the drive ends
cleanly on SIGINT. The flood must reach 3 kHz for the test to mean anything. The time each
answer took is printed, not asserted (the goal, 1 s, and 50 ms of sim time until the gates
are off, are bench_flood.py's); the deadline is ANSWER_S, which a starved node missed."""

from __future__ import annotations

import math

import pytest
from flood_probe import ANSWER_S, TARGETS, probe
from node_harness import Listener, use_isolated_ros_domain

MIN_FLOOD_HZ = 3000.0        # messages per second over the flooded topics, at least


@pytest.fixture(scope='module')
def listener():
    use_isolated_ros_domain()
    import rclpy
    rclpy.init()
    got = Listener('flood_listener')
    yield got
    got.close()
    rclpy.try_shutdown()


@pytest.mark.parametrize('target', sorted(TARGETS))
def test_a_command_flood_never_starves_enable_or_the_parameters(listener, target):
    got = probe(listener, TARGETS[target])
    print(got.line())
    assert got.flood_total_hz >= MIN_FLOOD_HZ, f'the flood too slow to mean anything: {got.line()}'
    assert got.parameter_s <= ANSWER_S, f'parameter get unanswered: {got.line()}'
    for service, seconds in got.enable_s.items():
        assert seconds <= ANSWER_S and got.enable_ok[service], \
            f'{service}: enable false unanswered or refused: {got.line()}'
    for output, ms in got.off_after_ms.items():
        assert math.isfinite(ms), f'{output} not off for good: {got.line()}'
    assert got.exit_codes == [0] * len(got.exit_codes), (
        got.exit_codes, '\n'.join(log[-3000:] for log in got.logs))
