"""Each control part names its state: RUNNING (what its updates change; the containers among
them in RUNNING_CONTAINERS) and SETTINGS (what they never change) name every attribute it has,
in both control modes, so Commutator.predict's snapshot (control/snapshot.py) cannot miss
one; and a snapshot put back leaves the commutator's whole typed state as it was."""

from collections import deque

import pytest
from commutator_loops import motor, run

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.control.params import CurrentLoopParams

CONTAINERS = (list, dict, set, deque)


def commutator(mode: str) -> Commutator:
    current = None if mode == 'voltage' else CurrentLoopParams(control_mode=mode)
    made = Commutator(CommutatorParams(hall_count=6), SpeedLoopParams(), current_loop=current)
    if mode == 'torque':
        made.set_torque(1.0)
    else:
        made.set_speed(100.0)
    return made


def parts(c: Commutator) -> list:
    found = [c.loop, c.tracker, c.estimator, c.interlock, c.follow]
    return found + [c.current_loop] if c._regulated else found


def declared(part, regulated: bool) -> tuple[set, set, set]:
    extra = regulated and isinstance(part, Commutator)
    running = set(part.RUNNING) | (set(part.RUNNING_REGULATED) if extra else set())
    settings = set(part.SETTINGS) | (set(part.SETTINGS_REGULATED) if extra else set())
    containers = set(part.RUNNING_CONTAINERS) | (
        set(part.RUNNING_CONTAINERS_REGULATED) if extra else set())
    return running, settings, containers


@pytest.mark.parametrize('mode', ['voltage', 'current', 'torque'])
def test_running_and_settings_name_every_attribute_of_every_part(mode):
    c = commutator(mode)
    for part in [c, *parts(c)]:
        running, settings, containers = declared(part, c._regulated)
        name = type(part).__name__
        assert not running & settings, (name, running & settings)
        assert set(vars(part)) == running | settings, (
            name, 'not declared:', set(vars(part)) - running - settings,
            'declared but absent:', running | settings - set(vars(part)))
        held = {k for k in running if isinstance(getattr(part, k), CONTAINERS)}
        assert held == containers, (name, held, containers)


def test_a_snapshot_put_back_leaves_the_whole_state_as_it_was():
    loop = run(motor(), hall_count=6, speed=150.0, until=0.05, trace=False)
    c = loop.commutator
    before, follow = c.state(), (c.follow.limit, c.follow.since)
    saved = c.snapshot()
    for k in range(1, 40):           # updates at later ticks change the state...
        c.update(c._t + k * 1e-4, c.tracker.last_code)
    assert c.state() != before
    c.restore(saved)                 # ...and putting the snapshot back undoes all of it
    assert c.state() == before
    assert (c.follow.limit, c.follow.since) == follow
