"""The lock-step protocol's two sides on their own: no plant, no commutator library, no DDS.

A scripted commutator (its duties a function of the code, its wake 100 us on) stands in for the
real one, so each rule of the protocol is seen in isolation: numbering, predictions and their
check, the stops predictions answered travelling with the next stop, repeats and re-sends,
the shadow of the delegated loop and its state, held commands and a restart when sim time
goes back."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from bldc_commutator_pkg.interface.lockstep import (
    EXACT_CLOCK,
    CommutatorSide,
    PlantSide,
    ProtocolError,
)
from bldc_commutator_pkg.interface.wire import (
    NO_STATE,
    NOT_DELEGATING,
    Delegation,
    GatesMessage,
    PredictedRow,
    Reply,
    StopMessage,
    ns_to_s,
    wake_ns,
)

STEP = 100e-6
ZERO = (0.0, 0.0, 0.0)


class Scripted:
    """A commutator whose reply is (code / 64, then zeros) and whose wake is 100 us later."""

    def __init__(self, regulated: bool = False) -> None:
        self.current_params = SimpleNamespace(regulated=regulated, control_mode='current'
                                              if regulated else 'voltage')
        self.calls: list[tuple[float, int]] = []
        self.offset = 0.0

    def update(self, t, code, currents=None):
        self.calls.append((t, code))
        return SimpleNamespace(duties=(code / 64 + self.offset,) + (0.0,) * 5,
                               wake_time=t + STEP)

    def snapshot(self):
        return (list(self.calls), self.offset)

    def restore(self, saved):
        self.calls, self.offset = saved

    def state(self):
        return 'state'


def stop(stamp, code=5, seq=0, **kw) -> StopMessage:
    return StopMessage(stamp, code, seq, kw.pop('currents', ZERO), **kw)


# -- the commutator's side ----------------------------------------------------------------
def test_a_stop_gets_its_update_and_a_repeat_the_same_reply_without_one():
    c = Scripted()
    side = CommutatorSide(c)
    first = side.on_stop(stop(1000))
    assert first == Reply((5 / 64,) + (0.0,) * 5, 1000 + 100_000, [])
    assert side.on_stop(stop(1000)) is first and side.repeats == 1
    assert len(c.calls) == 1 and side.updates == 1


def answered(*rows: tuple[int, int]) -> tuple[PredictedRow, ...]:
    """Stops (seq, stamp) the plant answered from predictions, code 5."""
    return tuple((seq, stamp, 5, ZERO) for seq, stamp in rows)


def test_predictions_cover_the_wake_times_and_the_stops_they_answered_come_with_the_next():
    c = Scripted()
    side = CommutatorSide(c, depth=3)
    reply = side.on_stop(stop(0))
    wakes = [w for _, w in reply.predictions]
    assert len(wakes) == 3 and wakes[0] == 200_000 and wakes == sorted(wakes)
    assert len(c.calls) == 1                           # predicted on a snapshot, restored
    # The plant applied prediction 1 at the first wake time; that stop travels with stop 2,
    # which prediction 2 covers: each is run here and checked, stop 2 gets prediction 2.
    got = side.on_stop(stop(200_000, seq=2, predicted=answered((1, 100_000))))
    assert got == Reply(*reply.predictions[1])
    assert side.covered == 2 and side.mispredicted == 0 and len(c.calls) == 3
    assert (side.last_seq, side.updates) == (2, 3)


def test_a_prediction_the_update_disagrees_with_is_counted():
    c = Scripted()
    side = CommutatorSide(c, depth=2)
    side.on_stop(stop(0))
    c.offset = 0.5                                     # the commutator changed behind our back
    side.on_stop(stop(150_000, code=4, seq=2, predicted=answered((1, 100_000))))
    assert side.mispredicted == 1


def test_predicted_stops_out_of_order_are_refused():
    side = CommutatorSide(Scripted(), depth=2)
    side.on_stop(stop(1000))
    with pytest.raises(ProtocolError, match='predicted stop 1 .* not in order'):
        side.on_stop(stop(200_000, seq=3, predicted=answered((1, 300_000))))
    with pytest.raises(ProtocolError, match='predicted stop 5 .* not in order'):
        side.on_stop(stop(200_000, seq=3, predicted=answered((5, 100_000))))
    with pytest.raises(ProtocolError, match='before the last one'):
        side.on_stop(stop(200_000, seq=3, predicted=answered((1, 500))))


def test_commands_wait_for_the_next_stop_no_prediction_covers():
    c = Scripted()
    side = CommutatorSide(c, depth=2)
    side.on_stop(stop(0))
    ran = []
    assert not side.defer(lambda: ran.append('speed'))
    side.on_stop(stop(150_000, code=4, seq=2, predicted=answered((1, 100_000))))
    assert ran == ['speed'] and side.version == 1
    assert CommutatorSide(Scripted()).defer(lambda: ran.append('now'))   # nothing outstanding


def test_sim_time_going_back_powers_the_commutator_on_again():
    fresh = []

    def power_on():
        fresh.append(Scripted())
        return fresh[-1]
    side = CommutatorSide(Scripted(), power_on=power_on)
    side.on_stop(stop(5_000_000, seq=7))
    side.on_stop(stop(0, seq=0))
    assert side.restarts == 1 and side.commutator is fresh[0] and fresh[0].calls == [(0.0, 5)]


def test_a_stop_without_the_currents_a_current_loop_needs_is_refused():
    side = CommutatorSide(Scripted(regulated=True))
    with pytest.raises(ProtocolError, match='needs the phase currents'):
        side.on_stop(StopMessage(0, 5, 0, None))
    assert side.refused == 1 and side.updates == 0


def test_a_regulated_commutator_delegates_to_a_plant_that_offers_and_sends_its_state_once():
    c = Scripted(regulated=True)
    side = CommutatorSide(c, delegate=True)
    declined = side.on_stop(stop(0, state_version=NOT_DELEGATING))
    assert declined.delegation is None
    first = side.on_stop(stop(1000, seq=1, state_version=NO_STATE))
    assert first.delegation == Delegation(side.version, 'state')
    held = side.on_stop(stop(2000, seq=2, state_version=side.version))
    assert held.delegation == Delegation(side.version, None) and side.states_sent == 1
    # The ticks the plant ran come back with the next stop and are replayed here.
    rows = [(3000.0, 5.0, 0.0, 0.0, 0.0, 5 / 64, 0.0, 0.0, 0.0, 0.0, 0.0,
             float(wake_ns(3e-6 + STEP)))]
    side.on_stop(stop(4000, seq=3, state_version=side.version, ticks=tuple(rows)))
    assert side.replayed == 1 and side.replay_mismatches == 0
    bad = [(4500.0, *rows[0][1:5], 0.9, *rows[0][6:])]
    again = side.on_stop(stop(5000, seq=4, state_version=side.version, ticks=tuple(bad)))
    assert side.replay_mismatches == 1 and again.delegation.state == 'state'    # sent again


def test_a_shared_shadow_is_the_commutator_itself_and_each_tick_runs_once():
    """In one process the plant's shadow is the commutator object: no state copied, the
    ticks it ran are counted and not run again, and the plant does not run the stop again."""
    c = Scripted(regulated=True)
    side = CommutatorSide(c, delegate=True, shared=True, clock=EXACT_CLOCK)
    plant = PlantSide(delegation=True, load_state=lambda data: None, clock=EXACT_CLOCK)
    first = plant.stop(0.0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    reply = side.on_stop(first.message())
    assert reply.delegation == Delegation(side.version, c, True)
    plant.take_reply(first.seq, reply)
    assert plant.shadow is c and plant.states_received == 1
    ticks = [plant.stop(k * STEP, 5, ZERO, hall_edge=False, at_wake=True, at_end=False)
             for k in (1, 2)]
    assert all(t.local for t in ticks)
    edge = plant.stop(2.5 * STEP, 4, ZERO, hall_edge=True, at_wake=False, at_end=False)
    reply = side.on_stop(edge.message())
    assert reply.delegation == Delegation(side.version, None, True)
    plant.take_reply(edge.seq, reply)
    # Each update ran once on the one commutator: the stop, two ticks, the edge.
    assert c.calls == [(0.0, 5), (STEP, 5), (2 * STEP, 5), (2.5 * STEP, 4)]
    assert side.replayed == 2 and side.replay_mismatches == 0
    assert plant.shadow is c and plant.shadow_mismatches == 0


# -- the plant's side ----------------------------------------------------------------------
def test_stops_are_numbered_and_only_the_awaited_reply_applies():
    plant = PlantSide(delegation=False)
    s = plant.stop(0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    assert (s.seq, s.predicted, s.local, plant.awaiting) == (0, False, False, 0)
    assert plant.take_reply(3, Reply((0.1,) * 6, 100)) is None          # not awaited
    assert plant.take_reply(0, Reply((0.1,) * 6, 100)) == ((0.1,) * 6, 100)
    assert plant.awaiting is None and plant.wake == 100


def test_a_predicted_stop_is_applied_at_once_and_travels_with_the_next_awaited_stop():
    plant = PlantSide(delegation=False)
    plant.stop(0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    plant.take_reply(0, Reply((0.1,) * 6, 100, [((0.2,) * 6, 200), ((0.3,) * 6, 300)]))
    s = plant.stop(100, 5, (1.0, 0.0, -1.0), hall_edge=False, at_wake=True, at_end=False)
    assert s.predicted and not s.awaited and s.apply == ((0.2,) * 6, 200)
    assert plant.awaiting is None
    s = plant.stop(200, 5, ZERO, hall_edge=False, at_wake=True, at_end=False)
    assert s.predicted and plant.predicted_stops == 2
    # A Hall edge ends the predictions: the stop waits for its reply and carries the two.
    s = plant.stop(250, 4, ZERO, hall_edge=True, at_wake=False, at_end=False)
    assert s.awaited and plant.awaiting == 3
    assert s.predicted_stops == ((1, 100, 5, (1.0, 0.0, -1.0)), (2, 200, 5, ZERO))
    assert s.message().predicted == s.predicted_stops
    plant.take_reply(3, Reply((0.1,) * 6, 300))
    s = plant.stop(300, 4, ZERO, hall_edge=False, at_wake=True, at_end=False)
    assert s.predicted_stops == ()                        # sent once


def test_a_delegated_reply_carries_the_state_the_plant_builds_its_shadow_from():
    shadows = []

    def load_state(state):
        if state == 'foreign':
            raise ValueError('not a commutator state')
        shadows.append(SimpleNamespace(state=state))
        return shadows[-1]
    plant = PlantSide(load_state=load_state)
    s = plant.stop(0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    assert s.state_version == NO_STATE
    reply = GatesMessage((0.1,) * 6, 0, 1000, 0, (), Delegation(4, 'state'))
    assert plant.receive_gates(reply) == ((0.1,) * 6, 1000)
    assert plant.shadow is shadows[0] and plant.shadow_version == 4
    # A state the plant cannot build a shadow from is refused, naming why; no shadow.
    plant2 = PlantSide(load_state=load_state)
    plant2.stop(0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    with pytest.raises(ProtocolError, match='commutator state refused: not a commutator'):
        plant2.receive_gates(reply._replace(delegation=Delegation(4, 'foreign')))
    assert plant2.shadow is None and plant2.shadow_version == NO_STATE


def test_the_shadow_runs_the_ticks_between_hall_edges_and_they_travel_with_the_next_stop():
    plant = PlantSide(load_state=lambda data: Scripted(regulated=True), clock=EXACT_CLOCK)
    plant.stop(0.0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    plant.take_reply(0, Reply((5 / 64,) + (0.0,) * 5, STEP, (), Delegation(1, 'x')))
    ticks = [plant.stop(k * STEP, 5, ZERO, hall_edge=False, at_wake=True, at_end=False)
             for k in (1, 2, 3)]
    assert all(t.local for t in ticks) and plant.local_ticks == 3
    edge = plant.stop(3.5 * STEP, 4, ZERO, hall_edge=True, at_wake=False, at_end=False)
    assert not edge.local and len(edge.ticks) == 3 and edge.state_version == 1
    assert [row[0] for row in edge.ticks] == [STEP, 2 * STEP, 3 * STEP]


def test_an_unanswered_stop_is_sent_again_at_growing_intervals():
    plant = PlantSide(delegation=False)
    plant.stop(0, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
    plant.sent_at = 10.0
    due = [t for t in (10.2, 10.3, 10.4, 10.55, 10.6, 10.8) if plant.resend_due(t, 0.25)]
    assert due == [10.3, 10.55, 10.8] and plant.resends == 3    # after 0.25, 0.5, 0.75 s
    plant.take_reply(0, Reply((0.0,) * 6, 100))
    assert not plant.resend_due(20.0, 0.25)


def test_both_sides_together_make_the_same_stops_with_and_without_predictions():
    def run(depth):
        c, side, plant = Scripted(), None, PlantSide(delegation=False)
        side = CommutatorSide(c, depth=depth)
        applied, stamp = [], 0
        s = plant.stop(stamp, 5, ZERO, hall_edge=False, at_wake=False, at_end=False)
        for k in range(30):
            got = s.apply if s.predicted else plant.take_reply(s.seq, side.on_stop(s.message()))
            applied.append(got)
            stamp = got[1]
            code = 4 if k == 20 else 5              # one Hall edge on the way
            s = plant.stop(stamp, code, ZERO, hall_edge=code == 4, at_wake=True,
                           at_end=False)
        return applied, plant.predicted_stops
    plain, _ = run(0)
    predicted, used = run(4)
    assert predicted == plain and used > 15
    assert ns_to_s(plain[-1][1]) > 0


def test_stops_lost_from_a_recording_are_run_where_predictions_cover_them_else_counted():
    # A replayed recording that lost messages has gaps in seq. Stops the outstanding
    # predictions cover are known exactly (their time and code are the prediction's) and run;
    # the others are counted as missed.
    c = Scripted()
    side = CommutatorSide(c, depth=4)
    first = side.on_stop(stop(0, seq=0))
    at = first.predictions[1][1]                 # stops 1 and 2 never came
    side.on_stop(stop(at, seq=3))
    assert side.recovered == 2 and side.missed == 0 and side.covered == 3
    assert len(c.calls) == 4 and c.calls[-1][0] == ns_to_s(at)
    side = CommutatorSide(Scripted())
    side.on_stop(stop(0, seq=0))
    side.on_stop(stop(1000, seq=4))
    assert side.missed == 3 and side.recovered == 0
