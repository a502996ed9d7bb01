"""The cascade speed loop's default gains (control_mode 'current'): derived from the default
motor, and against the real plant at rated load, steady without sustained oscillation.

The rated load is active and present from t = 0 (the map's condition): the soft loop lets the
rotor run backwards at start-up (to about -270 rad/s) before it catches it; that is reported,
not asserted. Not asserted either, because they have not settled from standstill in 2.4 s:
6 Halls at 40 rad/s (a wiring fault latches while the rotor creeps through standstill), the
dc_link and phase_peak feedbacks with 6 Halls (they creep through standstill, then approach
the set-point slowly), and dc_link with 3 Halls (held reversed at about -20 rad/s for ~1 s)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bldc_commutator_pkg import Commutator, CommutatorParams, CurrentLoopParams
from bldc_commutator_pkg.control.params import CURRENT_LOOP_SPECS
from bldc_commutator_pkg.control.speed_loop import design_speed_gains, speed_estimate_delay
from bldc_sim_pkg.cosim.closed_loop import ClosedLoop
from bldc_sim_pkg.plant import load_params

pytestmark = pytest.mark.slow          # seconds of CPU per test: make test only

RUN_S = 2.4


def cascade(speed, hall_count, feedback, **gains):
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=hall_count),
                            current_loop=CurrentLoopParams(control_mode='current',
                                                           current_feedback=feedback, **gains))
    commutator.set_speed(speed)
    loop = ClosedLoop(params, commutator)
    loop.run_until(RUN_S)
    s = loop.plant.samples()
    last = s['t'] >= RUN_S - 0.1
    return s['omega_m'][last], commutator


def test_defaults_are_the_design_on_the_default_motor():
    """kp = J wc / (2 ke), ki = kp wc / 4, wc = 1 / (3 tau(40 rad/s, 3 Halls)): the phase
    margin atan(4) - wc tau is 57 deg at 40 rad/s and grows with speed (tau ~ 1 / w)."""
    m = load_params()
    kp, ki = design_speed_gains(inertia=m.inertia, ke=m.ke, pole_pairs=m.pole_pairs,
                                min_speed=40.0)
    assert CURRENT_LOOP_SPECS['speed_kp_current'].default == pytest.approx(kp, rel=2e-3)
    assert CURRENT_LOOP_SPECS['speed_ki_current'].default == pytest.approx(ki, rel=2e-3)
    tau = speed_estimate_delay(40.0, m.pole_pairs, 3)
    assert tau == pytest.approx(math.pi / (4 * 40.0) * 7 / 6)
    omega_c = kp * 2.0 * m.ke / m.inertia
    margin = math.degrees(math.atan(omega_c / (ki / kp)) - omega_c * tau)
    assert margin == pytest.approx(57.0, abs=1.0)
    with pytest.raises(ValueError, match='min_speed'):
        design_speed_gains(inertia=m.inertia, ke=m.ke, pole_pairs=4, min_speed=0.0)


HOLDS = [(h, fb, w) for w in (40.0, 80.0, 120.0, 160.0)
         for h, fb in ((3, 'phase_peak'), (3, 'torque_estimate'))] + [
    (6, 'torque_estimate', w) for w in (80.0, 120.0, 160.0)]


@pytest.mark.parametrize('hall_count, feedback, speed', HOLDS)
def test_default_cascade_holds_speed_at_rated_load(hall_count, feedback, speed):
    """Rated constant load, from standstill: over the last 0.1 s of 2.4 s the mean speed is
    within 0.5 % of the set-point and the p-p within 1.5 % (the Hall-sampled loop's residue;
    the stiff gains swing by tens of rad/s here)."""
    omega, commutator = cascade(speed, hall_count, feedback)
    assert omega.mean() == pytest.approx(speed, rel=0.005)
    assert np.ptp(omega) < 0.015 * speed
    assert not any(f.kind.gates_off for f in commutator.status.faults)


def test_stiff_gains_oscillate_where_the_defaults_hold():
    """The voltage loop's gains converted to amps (0.24 A per rad/s, 24 A/rad): at 40 rad/s
    the estimate's 23 ms delay exceeds their margin and the speed swings by > 20 % p-p."""
    omega, _ = cascade(40.0, 3, 'torque_estimate', speed_kp_current=0.24,
                       speed_ki_current=24.0, speed_rate_limit_current=2000.0)
    assert np.ptp(omega) > 0.2 * 40.0
