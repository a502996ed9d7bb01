"""The delegated current loop, ROS-free: the plant's shadow commutator runs the ticks between
Hall edges, the commutator replays them; the run is the round-trip-per-tick run, number for
number, and every disagreement is counted and healed by sending the state again."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bldc_commutator_pkg import Commutator, CommutatorParams, CurrentLoopParams, SpeedLoopParams
from bldc_commutator_pkg.interface.lockstep import CommutatorSide, PlantSide, ProtocolError
from bldc_commutator_pkg.interface.wire import (
    NO_STATE,
    NOT_DELEGATING,
    TELEMETRY_COLUMNS,
    Delegation,
    Reply,
    StopMessage,
    WireError,
    decode_gates,
    decode_stop,
    encode_reply,
    encode_stop,
)
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

DURATION = 0.02


def drive(halls: int, mode: str, feedback: str, delegation: bool):
    if mode == 'torque':
        params = load_params(load_mode='fixed_speed', fixed_speed=120.0)
    else:
        params = load_params(load_torque=0.5)
    commutator = Commutator(CommutatorParams(hall_count=halls, pole_pairs=params.pole_pairs),
                            SpeedLoopParams(), current_loop=CurrentLoopParams(
                                control_mode=mode, current_feedback=feedback, ke=params.ke))
    if mode == 'torque':
        commutator.set_torque(2.0)
    else:
        commutator.set_speed(params.rated_speed)
    plant = LockstepPlant(Plant(params, PlantOptions(hall_count=halls)), delegation=delegation)
    return commutator, plant


def delegating(commutator: Commutator) -> CommutatorSide:
    return CommutatorSide(commutator, delegate=True)


def table(lockstep: LockstepPlant) -> np.ndarray:
    samples = lockstep.plant.samples()
    return np.column_stack([samples[name] for name in TELEMETRY_COLUMNS])


@pytest.mark.parametrize('halls', [3, 6])
@pytest.mark.parametrize(('mode', 'feedback'), [('torque', 'dc_link'),
                                                ('torque', 'phase_peak'),
                                                ('current', 'torque_estimate')])
def test_delegated_run_is_the_round_trip_per_tick_run(halls, mode, feedback):
    c0, ls0 = drive(halls, mode, feedback, delegation=False)
    stops0 = run_in_process(ls0, delegating(c0), DURATION)    # the plant declines
    c1, ls1 = drive(halls, mode, feedback, delegation=True)
    stops1 = run_in_process(ls1, delegating(c1), DURATION)
    assert ls0.side.local_ticks == 0 and stops0 > c0.status.current_ticks
    assert ls1.side.local_ticks > 0.9 * c1.status.current_ticks and stops1 < stops0 / 10
    assert np.array_equal(table(ls0), table(ls1))
    assert c0.status == c1.status
    assert ls1.side.shadow_mismatches == 0 and ls1.side.states_received == 1


def test_voltage_mode_is_never_delegated():
    params = load_params()
    commutator = Commutator(CommutatorParams(pole_pairs=params.pole_pairs), SpeedLoopParams())
    commutator.set_speed(params.rated_speed)
    ls = LockstepPlant(Plant(params, PlantOptions(hall_count=6)), delegation=True)
    run_in_process(ls, delegating(commutator), DURATION)
    assert ls.side.local_ticks == 0 and ls.side.states_received == 0


class Bench:
    """A delegating commutator side and a plant driven by hand."""

    def __init__(self):
        self.commutator, self.ls = drive(6, 'torque', 'dc_link', delegation=True)
        self.answerer = delegating(self.commutator)

    def step(self, corrupt=None):
        """Run to the next real stop and reply to it; the reply."""
        stop = self.ls.stop_now() if self.ls.side.seq < 0 else self.ls.next_stop(1.0)
        while stop.local:
            stop = self.ls.next_stop(1.0)
        ticks = stop.ticks if corrupt is None else corrupt(stop.ticks)
        got = self.answerer.reply(stop.stamp, stop.code, stop.currents, ticks,
                                  stop.state_version)
        self.ls.take_reply(stop.seq, got)
        return stop, got


def test_the_state_goes_only_when_the_plant_lacks_it_and_commands_wait_for_a_stop():
    bench = Bench()
    _, first = bench.step()
    assert first.delegation is not None and first.delegation.state is not None
    _, second = bench.step()
    assert second.delegation is not None and second.delegation.state is None
    # A command while the plant runs the ticks waits for the next stop, then travels with it.
    assert not bench.answerer.defer(lambda: bench.commutator.set_torque(1.0))
    assert bench.commutator.status.current_reference == pytest.approx(2.0 / 0.2)
    _, third = bench.step()
    assert bench.commutator.status.current_reference == pytest.approx(1.0 / 0.2)
    assert third.delegation is not None and third.delegation.state is not None
    assert bench.ls.side.shadow.status.current_reference == pytest.approx(1.0 / 0.2)


def test_a_tick_unlike_the_commutators_is_counted_and_the_state_sent_again():
    bench = Bench()
    bench.step()
    bench.step()

    def corrupt(ticks):
        row = list(ticks[3])
        row[5] = 0.123                        # Q1 as the plant did not apply it
        return (*ticks[:3], tuple(row), *ticks[4:])
    _, got = bench.step(corrupt)
    assert bench.answerer.replay_mismatches == 1
    assert got.delegation is not None and got.delegation.state is not None
    _, again = bench.step()
    assert bench.answerer.replay_mismatches == 1 and again.delegation.state is None


def test_a_plant_that_does_not_take_the_loop_is_asked_at_every_tick():
    commutator, _ = drive(3, 'torque', 'dc_link', delegation=False)
    answerer = delegating(commutator)
    got = answerer.reply(0, 0b101, (0.0, 0.0, 0.0), (), NOT_DELEGATING)
    assert got.delegation is None and not answerer.delegated
    assert answerer.defer(lambda: commutator.set_torque(0.5))      # at once: nothing held
    got = answerer.reply(50_000, 0b101, (0.0, 0.0, 0.0), (), NO_STATE)
    assert got.delegation is not None and got.delegation.state is not None


def test_the_state_travels_in_the_reply_and_its_copy_answers_as_the_original():
    commutator, _ = drive(3, 'current', 'torque_estimate', delegation=False)
    commutator.update(0.0, 0b101, (1.0, -1.0, 0.0))
    raw = encode_reply(Reply((0.5, 0, 0, 0, 0, 1), 50_000, (), Delegation(3,
                             commutator.state())), 7, 0)
    got = decode_gates(raw)
    assert got.seq == 7 and got.delegation is not None and got.delegation.version == 3
    copy = Commutator.from_state(got.delegation.state)
    for k in range(1, 400):
        currents = (math.sin(k / 7.0), -0.5, 0.25)
        code = (0b101, 0b100, 0b110)[k // 150]
        assert copy.update(5e-5 * k, code, currents) == commutator.update(5e-5 * k, code,
                                                                          currents)
        assert copy.status == commutator.status


def test_a_stop_with_its_ticks_round_trips():
    rows = tuple((1000.0 * (k + 1), 5.0, 0.5 * k, -0.5, 0.25, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5 * k,
                  1000.0 * (k + 2)) for k in range(3))
    stop = decode_stop(encode_stop(5_000, 0b101, 11, 3, (1.0, -0.5, -0.5), 3, (), rows))
    assert stop == StopMessage(5_000, 0b101, 11, (1.0, -0.5, -0.5), 3, (), rows)
    predicted = ((9, 4_000, 0b101011, (0.5, -0.25, -0.25)),)
    stop = decode_stop(encode_stop(10**10 + 7, 0b101010, 10, 6, (1.0, -2.0, 1.0), NO_STATE,
                                   predicted))
    assert stop == StopMessage(10**10 + 7, 0b101010, 10, (1.0, -2.0, 1.0), NO_STATE, predicted)


def test_a_state_the_plant_cannot_build_a_shadow_from_is_refused_naming_why():
    commutator, _ = drive(6, 'torque', 'dc_link', delegation=False)
    state = commutator.state()
    nan = dataclasses.replace(state, speed_loop=dataclasses.replace(state.speed_loop,
                                                                    integral=math.nan))
    with pytest.raises(WireError, match='speed_loop.integral is NaN'):
        decode_gates(encode_reply(Reply((0.0,) * 6, -1, (), Delegation(1, nan)), 1, 0))
    bad = dataclasses.replace(state, parameters={**state.parameters, 'hall_count': 5})
    side = PlantSide(load_state=Commutator.from_state)
    side.stop(0, 0b101011, (0.0, 0.0, 0.0), hall_edge=True, at_wake=False, at_end=False)
    msg = decode_gates(encode_reply(Reply((0.0,) * 6, -1, (), Delegation(1, bad)), 0, 0))
    with pytest.raises(ProtocolError, match='commutator state refused: .*hall_count'):
        side.receive_gates(msg)
    assert side.shadow is None
    unknown = dataclasses.replace(state, parameters={**state.parameters, 'gain': 1.0})
    with pytest.raises(ValueError, match='unknown parameter.*gain'):
        Commutator.from_state(unknown)
