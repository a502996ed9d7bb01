"""The over-speed guard: an overhauling load ends the run with a clear error."""

import pytest

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.model import no_load_speed
from bldc_sim_pkg.plant.plant import OverspeedError, PlantError


@pytest.mark.parametrize('direction', [1, -1])
def test_overhauling_load_raises_overspeed_in_both_directions(direction):
    # All gates off: the 1000 N*m load alone spins the rotor up (backwards for a positive
    # load, which opposes forward motion).
    params = load_params(load_torque=-1000.0 * direction)
    plant = Plant(params, PlantOptions(stop_at_hall_edges=False))
    with pytest.raises(OverspeedError) as info:
        plant.run_until(1.0)
    limit = 3.0 * no_load_speed(params)
    assert limit == pytest.approx(720.0)
    assert isinstance(info.value, PlantError)
    assert direction * plant.measurement().omega_m > limit
    # Stopped by the first step beyond the limit: 720 rad/s at 1000 N*m / J takes 0.2 ms.
    assert plant.t < 2 * limit * params.inertia / 1000.0
    text = str(info.value)
    for part in ('over-speed', f't={plant.t:.9f} s', 'max_speed 720 rad/s', 'load',
                 'exceeds what the drive'):
        assert part in text


def test_max_speed_option_sets_the_limit():
    plant = Plant(load_params(load_torque=-1000.0),
                  PlantOptions(stop_at_hall_edges=False, max_speed=300.0))
    with pytest.raises(OverspeedError, match='max_speed 300 rad/s'):
        plant.run_until(1.0)
    assert plant.measurement().omega_m > 300.0
    assert plant.t < 720.0 * 3e-4 / 1000.0


def test_normal_running_is_not_stopped():
    plant = Plant(load_params(initial_speed=700.0, load_torque=0.0),
                  PlantOptions(stop_at_hall_edges=False))
    plant.run_until(0.01)                 # coasting just below the 720 rad/s limit
    assert plant.t == 0.01


def test_fixed_speed_is_not_guarded():
    """An imposed speed cannot run away (a dynamometer may drive the motor fast)."""
    plant = Plant(load_params(load_mode='fixed_speed', fixed_speed=1000.0))
    plant.run_until(0.002)
    assert plant.measurement().omega_m == 1000.0
