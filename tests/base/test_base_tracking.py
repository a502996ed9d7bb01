"""The base follows cmd_vel within 1 % at the slow end and on an arc entered from another
motion, and holds still at rest (docs/base.md, "Tracking": the benchmark runs the whole grid).
These rows missed before the speed loop's integral took the Hall angle: 7 % fast at 0.05 m/s,
6.7 % at 0.2 rad/s in place, the arc's yaw rate 0.8 % slow and swinging, the wheels hunting at
rest."""

import pytest
from base_tracking import TOLERANCE, track

pytestmark = pytest.mark.slow          # seconds of CPU per test: make test only


@pytest.mark.parametrize('v, w, entry', [
    (0.05, 0.0, (0.0, 0.0)),           # 5 % of the motors' rated speed
    (-0.05, 0.0, (0.0, 0.0)),
    (0.0, 0.2, (0.0, 0.0)),            # turning in place, 5 % at the motors
    (0.3, 0.6, (0.5, 0.0)),            # an arc entered from a straight line
    (0.05, 0.2, (0.0, 0.0)),           # one wheel at rest, the other at 5 %
], ids=['0.05 m/s', 'backward 0.05 m/s', '0.2 rad/s in place', 'arc from straight',
        'arc about a wheel'])
def test_the_mean_twist_is_the_command_s_within_1_percent(v, w, entry):
    r = track(v, w, entry, window=4.0)
    assert abs(r.v_error) <= TOLERANCE and abs(r.w_error) <= TOLERANCE, r


def test_the_arc_s_yaw_rate_holds_steady():
    # the loop before swung it between 0.429 and 0.820 rad/s (odom, 50 Hz), over about 8 s
    r = track(0.3, 0.6, (0.5, 0.0), window=8.0)
    assert r.w_range[0] > 0.59 and r.w_range[1] < 0.61, r.w_range


def test_at_rest_after_a_turn_the_base_holds_still():
    r = track(0.0, 0.0, (0.0, 1.0), window=4.0)
    assert r.drift < 1e-3                               # m over 4 s
    assert max(abs(x) for x in r.v_range) < 0.01        # m/s: no hunting
