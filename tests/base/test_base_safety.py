"""The base's stops: the cmd_vel timeout brings it to rest at its deceleration limits; ~/enable
false on one wheel stops the base and says why, refusing cmd_vel until both wheels' gates are
on; bad cmd_vel values and a plant fault."""

import math

import pytest

from bldc_sim_pkg.base import BaseParams, BaseRun, RunOptions, default_drive
from bldc_sim_pkg.plant import PlantError


class Said:
    def __init__(self):
        self.lines = []
        self.statuses = 0

    def joint_states(self, state):
        pass

    def odom(self, state):
        pass

    def status(self):
        self.statuses += 1

    def log(self, level, text):
        self.lines.append((level, text))


def new_run(**options):
    said = Said()
    run = BaseRun(default_drive(), default_drive(), BaseParams(), outputs=said,
                  options=RunOptions(rate=0.0, **options))
    return run, said


def test_the_cmd_vel_timeout_stops_the_base():
    run, said = new_run()
    assert run.command(0.5, 0.0) is None                # once, at t = 0
    run.run_until(0.5)
    assert run.state == 'running'
    run.run_until(0.502)
    assert run.state == 'idle' and run.timeouts == 1
    assert run.reason == 'cmd_vel timeout: none for 0.5 s: stopped'
    assert ('warn', 't = 0.501 s: cmd_vel timeout: none for 0.5 s: stopped') in said.lines
    run.run_until(1.2)
    # held 0.5 s behind a 1 m/s^2 ramp, then ramped down: a triangle of v T = 0.25 m
    assert run.limiter.v == 0.0
    assert run.odometry.x == pytest.approx(0.25, rel=0.03)
    # at rest the speed loop hunts about its zero set-point (the Hall estimate sees no speed
    # below an edge per standstill_timeout) but holds the position, within millimetres
    stopped_at = run.odometry.x
    for k in range(1, 9):
        run.run_until(1.2 + 0.05 * k)
        assert abs(run.odometry.x - stopped_at) < 3e-3
    assert run.command(0.2, 0.0) is None and run.state == 'running'   # a new one is taken


def test_enable_false_on_one_wheel_stops_the_base_and_says_so():
    run, said = new_run()
    for k in range(1, 11):
        run.command(0.5, 0.0)
        run.run_until(0.1 * k)
    left, right = run.wheels
    assert left.drive.enable(False) == 'gates disabled (all off)'
    run.run_until(1.01)
    reason = 'left_wheel gates off (~/enable false): base stopped'
    assert run.state == 'stopped' and run.reason == reason and run.stops == 1
    assert any(level == 'warn' and reason in text for level, text in said.lines)
    assert run.command(0.5, 0.0) == f'cmd_vel refused: {reason}'
    level, message, pairs = run.diagnostics()
    assert (level, message) == ('warn', reason)
    assert pairs['left_wheel gates'] == '~/enable false' and pairs['right_wheel gates'] == 'on'
    run.run_until(2.5)
    assert run.limiter.v == 0.0 and right.setpoint == 0.0
    # the right wheel stopped (it hunts about zero), the left one coasts: the base turned
    assert abs(right.omega) < 10.0 and left.omega > 20.0
    assert run.odometry.heading < -0.1
    assert left.drive.enable(True) == 'gates enabled'
    run.run_until(2.51)
    assert run.state == 'idle' and 'waiting for cmd_vel' in run.reason
    assert run.command(0.3, 0.0) is None and run.state == 'running'


@pytest.mark.parametrize('v, w', [(math.nan, 0.0), (0.0, math.inf), ('1', 0.0)])
def test_a_cmd_vel_that_is_not_a_number_is_refused(v, w):
    run, _ = new_run()
    assert 'must be finite' in run.command(v, w)
    assert run.state == 'idle' and run.refused_commands == 1


def test_a_cmd_vel_beyond_the_limits_is_limited():
    run, _ = new_run()
    for k in range(1, 13):
        run.command(50.0, 0.0)
        run.run_until(0.1 * k)
    assert run.limiter.v == pytest.approx(run.base.linear_x_max_velocity)
    assert run.wheels[0].setpoint == pytest.approx(1.0 / 0.1 * 16.0)


def test_a_plant_fault_turns_both_bridges_off_and_ends_the_run():
    run, said = new_run()
    run.run_until(0.01)
    def fails(t_max):
        raise PlantError('over-speed at t=0.011 s (injected)')
    run.wheels[1].plant.advance = fails                # the next chunk fails in the plant
    run.step()
    assert run.state == 'fault' and run.reason.startswith('right_wheel: ')
    assert all(not w.lockstep.bridge_on for w in run.wheels)
    assert run.diagnostics()[0] == 'error' and run.work() is None
    assert 'cmd_vel refused' in run.command(0.1, 0.0)


def test_the_run_finishes_at_its_duration():
    run, said = new_run(duration=0.05)
    assert run.work(budget=5.0) is None
    assert run.state == 'finished' and run.t == pytest.approx(0.05)
    assert said.lines[-1][1].startswith('finished: 0.05 s sim')


def test_a_stamped_cmd_vel_older_than_the_timeout_is_ignored_and_the_timeout_runs_from_it():
    # diff_drive_controller's TwistStamped rule: age = now - stamp; older than
    # cmd_vel_timeout (0.5 s) is not taken; a zero stamp is now; the timeout counts from it.
    run, said = new_run()
    run.run_until(1.0)
    refused = run.command(0.5, 0.0, stamp=0.4)
    assert refused.startswith('cmd_vel stamped 0.400 s ignored: older than cmd_vel_timeout')
    assert run.stale_commands == 1 and run.state == 'idle'
    assert run.command(0.5, 0.0, stamp=0.0) is None and run.command_at == 1.0   # zero: now
    assert run.command(0.5, 0.0, stamp=0.7) is None and run.command_at == 0.7
    run.run_until(1.2)
    assert run.state == 'running'
    run.run_until(1.25)                     # 0.5 s after the stamp, not after its arrival
    assert run.state == 'idle' and run.timeouts == 1
    assert run.command(0.5, 0.0, stamp=99.0) is None and run.command_at == run.t   # future
    assert run.diagnostics()[2]['cmd_vel_stale'] == '1'
