"""Lock-step predictions (ROS-free): Commutator.predict is exactly the next update, leaves the
state alone, and a run that uses predictions is the run that does not, number for number."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.control.params import ParameterError
from bldc_commutator_pkg.interface.lockstep import CommutatorSide
from bldc_commutator_pkg.interface.wire import (
    NO_WAKE,
    TELEMETRY_COLUMNS,
    Reply,
    StopMessage,
    decode_gates,
    decode_stop,
    encode_reply,
    encode_stop,
    ns_to_s,
    wake_ns,
)
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

DURATION = 0.1


def _drive(halls: int):
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=halls, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(params.rated_speed)
    return commutator, LockstepPlant(Plant(params, PlantOptions(hall_count=halls)))


def _table(lockstep: LockstepPlant) -> np.ndarray:
    samples = lockstep.plant.samples()
    return np.column_stack([samples[name] for name in TELEMETRY_COLUMNS])


class Predicting:
    """A commutator that, before each update, predicts that very update and, after it, the
    next one at its wake time with the same code; it checks each against update()."""

    def __init__(self, commutator: Commutator):
        self.c = commutator
        self.next: tuple[float, int, object] | None = None
        self.checked = 0

    current_params = property(lambda self: self.c.current_params)

    def update(self, t: float, code: int):
        now = self.c.predict(t, code)
        expected = None
        if self.next is not None and self.next[:2] == (t, code):
            expected = self.next[2]
        out = self.c.update(t, code)
        assert now == out
        if expected is not None:
            assert expected == out
            self.checked += 1
        if math.isfinite(out.wake_time):
            t_next = ns_to_s(wake_ns(out.wake_time))
            self.next = (t_next, code, self.c.predict(t_next, code))
        return out


@pytest.mark.parametrize('halls', [6, 3])
def test_predict_is_the_update_and_leaves_the_state_alone(halls):
    plain, ls_plain = _drive(halls)
    run_in_process(ls_plain, CommutatorSide(plain), DURATION)
    commutator, ls = _drive(halls)
    predicting = Predicting(commutator)
    run_in_process(ls, CommutatorSide(predicting), DURATION)
    assert predicting.checked > 100                       # the wake-time stops, each checked
    assert np.array_equal(_table(ls), _table(ls_plain))    # predicting changed nothing
    assert commutator.status == plain.status


@pytest.mark.parametrize('halls', [6, 3])
def test_a_run_with_predictions_is_the_run_without(halls):
    c0, ls0 = _drive(halls)
    stops0 = run_in_process(ls0, CommutatorSide(c0), DURATION)
    c8, ls8 = _drive(halls)
    side = CommutatorSide(c8, depth=8)
    stops8 = run_in_process(ls8, side, DURATION)
    assert stops8 == stops0
    assert ls8.side.predicted_stops > stops0 / 3
    # Every stop predictions answered reached the commutator (with the next stop sent; the
    # last stop of the run is always sent, and a prediction may cover it too).
    assert ls8.side.predicted_stops <= side.covered <= ls8.side.predicted_stops + 1
    assert side.mispredicted == 0
    assert np.array_equal(_table(ls8), _table(ls0))


def test_predictions_travel_in_the_reply_and_stop_at_no_wake():
    c = Commutator(CommutatorParams(hall_count=3))
    c.set_duty(0.5)
    side = CommutatorSide(c, depth=3)
    reply = side.reply(0, 0b110)
    assert len(reply.predictions) == 3 and reply.wake != NO_WAKE
    got = decode_gates(encode_reply(reply, 7, 0))
    assert (got.duties, got.seq, got.wake, got.stamp_ns) == (tuple(reply.duties), 7,
                                                              reply.wake, 0)
    assert list(got.predictions) == reply.predictions
    # The stops the predictions cover get exactly them, no new ones.
    at = reply.wake
    for d, w in reply.predictions:
        assert side.reply(at, 0b110) == Reply(d, w)
        at = w
    assert side.covered == 3 and side.mispredicted == 0


def test_commands_wait_while_predictions_are_outstanding():
    c = Commutator(CommutatorParams(hall_count=3))
    c.set_duty(0.5)
    side = CommutatorSide(c, depth=2)
    first = side.reply(0, 0b110)
    assert not side.defer(lambda: c.set_duty(0.25))
    assert c.loop.open_loop_duty == 0.5                   # held back
    assert side.reply(first.wake, 0b110).duties == first.predictions[0][0]   # covered
    side.reply(2 * first.wake, 0b010)                     # a Hall edge: not covered
    assert c.loop.open_loop_duty == 0.25
    assert side.outstanding                               # the edge's reply predicts anew


def test_predict_returns_none_where_it_cannot_know():
    from bldc_commutator_pkg.control.params import CurrentLoopParams
    c = Commutator(CommutatorParams(hall_count=3),
                   current_loop=CurrentLoopParams(control_mode='current'))
    assert c.predict(0.0, 0b110) is None


def test_retune_changes_the_live_parameters_only():
    c = Commutator(CommutatorParams(hall_count=3))
    c.set_speed(100.0)
    c.update(0.0, 0b110)
    c.retune(speed_loop=SpeedLoopParams(kp=2e-3, duty_max=0.5))
    assert (c.loop.kp, c.loop.limit) == (2e-3, 0.5)
    c.retune(CommutatorParams(hall_count=3, dead_time=2e-6, retry_limit=7,
                              pwm_scheme='h_on_l_pwm'))
    assert c.interlock.dead_time == 2e-6 and c.tracker.retry_limit == 7
    before = c.params
    with pytest.raises(ParameterError, match='control_rate_hz'):
        c.retune(speed_loop=SpeedLoopParams(control_rate_hz=1000.0))
    with pytest.raises(ParameterError, match='hall_count'):
        c.retune(CommutatorParams(hall_count=6))
    assert c.params is before
    c.set_duty(0.4)
    out = c.update(1e-3, 0b110)
    assert max(out.duties) == 1.0 and 0.4 in out.duties    # h_on_l_pwm: high side fully on


@pytest.mark.parametrize('halls', [6, 3])
def test_the_stops_predictions_answered_travel_in_the_next_stop_and_are_run_there(halls):
    c = Commutator(CommutatorParams(hall_count=halls))
    c.set_duty(0.5)
    code = 0b110 if halls == 3 else 0b101001
    side = CommutatorSide(c, depth=3)
    first = side.on_stop(StopMessage(0, code, 0, (0.0, 0.0, 0.0)))
    assert first is not None and len(first.predictions) == 3
    at = first.wake
    answered = []
    for k, (_, w) in enumerate(first.predictions[:2]):
        answered.append((k + 1, at, code, (0.0, 0.0, 0.0)))
        at = w
    raw = encode_stop(at, code, 3, halls, (0.0, 0.0, 0.0), predicted=answered)
    stop = decode_stop(raw)
    assert stop.predicted == tuple(answered)
    reply = side.on_stop(stop)
    assert side.covered == 3 and side.mispredicted == 0 and side.updates == 4
    assert reply is not None and reply.duties == first.predictions[2][0]
