"""Halving the internal step or the event tolerance must not move the results."""

import numpy as np
import pytest
from commutation_fixture import SIX_STATE, TWELVE_STATE, run_angle_driven

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params


def torque_figures(pwm, table, **options):
    params = load_params(initial_speed=180.0)
    plant = Plant(params, PlantOptions(pwm=pwm, hall_count=3 if table is SIX_STATE else 6,
                                       **options))
    run_angle_driven(plant, 0.15, table=table, high_duty=0.9)
    s = plant.samples()
    steady = s['torque'][s['t'] >= 0.1]
    return steady.mean(), np.ptp(steady)


# Halved steps: the default step is 200 us (0.08 L/R) in averaged PWM; in switching PWM the
# carrier edges (every 25 us or less at 20 kHz) already cut it, so there the halved step is
# 10 us, below the PWM intervals, or the comparison would run the same steps twice.
HALVED_STEP = {'averaged': 100e-6, 'switching': 10e-6}


@pytest.mark.parametrize('pwm', ['averaged', 'switching'])
@pytest.mark.parametrize('table', [SIX_STATE, TWELVE_STATE], ids=['6-state', '12-state'])
@pytest.mark.parametrize('halved', ['max_step', 'event_tolerance'])
def test_halving_a_tolerance_changes_mean_and_ripple_by_less_than_0_2_percent(pwm, table,
                                                                              halved):
    finer = ({'max_step': HALVED_STEP[pwm]} if halved == 'max_step'
             else {'event_tolerance': 0.5 * PlantOptions().event_tolerance})
    mean, ripple = torque_figures(pwm, table)
    mean_fine, ripple_fine = torque_figures(pwm, table, **finer)
    assert mean_fine == pytest.approx(mean, rel=2e-3)
    assert ripple_fine == pytest.approx(ripple, rel=2e-3)


def test_switching_pwm_averages_to_the_averaged_model():
    """At a 20 kHz carrier the switching model's mean torque is the averaged model's."""
    mean_avg, _ = torque_figures('averaged', SIX_STATE)
    mean_sw, _ = torque_figures('switching', SIX_STATE)
    assert mean_sw == pytest.approx(mean_avg, rel=0.01)
