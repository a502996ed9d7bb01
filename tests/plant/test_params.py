"""Parameter loading and validation: a clear error naming the parameter."""

import pytest

from bldc_sim_pkg.plant import PARAM_SPECS, ParameterError, Plant, PlantOptions, load_params


def test_default_motor_loads_and_is_in_the_high_speed_region():
    p = load_params()
    assert p.rated_torque == 2.0
    assert p.bus_voltage < 4 * p.ke * p.rated_speed            # Ud < 4E at rated speed
    assert set(p.as_dict()) == {spec.name for spec in PARAM_SPECS}


@pytest.mark.parametrize('name, value', [
    ('resistance', 0.0), ('resistance', -0.1), ('inductance', 0.0), ('inductance', -1e-3),
    ('inertia', 0.0), ('inertia', -1.0), ('pole_pairs', 0), ('pole_pairs', -2),
    ('pole_pairs', 2.5), ('ke', 0.0), ('bus_voltage', 0.0), ('diode_drop', -0.1),
    ('flat_top_deg', 180.0), ('flat_top_deg', 0.0), ('emf_shape', 'square'),
    ('load_mode', 'spring'), ('hall_offsets_deg', [0, 0, 31.0, 0, 0, 0]),
    ('hall_offsets_deg', [0, 0, 0, 0, 0, -30.5]), ('hall_offsets_deg', [0, 0, 0]),
    ('friction', float('nan')), ('resistance', 'low'), ('resistance', True),
])
def test_bad_parameter_is_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=repr(name)):
        load_params(**{name: value})
    with pytest.raises(ParameterError, match=repr(name)):
        load_params().replace(**{name: value})


def test_unknown_and_missing_names_are_reported(tmp_path):
    with pytest.raises(ParameterError, match='unknown parameter.*resistanse'):
        load_params(resistanse=0.1)
    text = (load_params.__globals__['resources'].files('bldc_sim_pkg')
            .joinpath('config', 'default_motor.yaml').read_text())
    path = tmp_path / 'motor.yaml'
    path.write_text(text.replace('inertia: 0.0003', ''))
    with pytest.raises(ParameterError, match=f'{path}.*missing parameter.*inertia'):
        load_params(path)
    path.write_text('resistance: [1, 2')
    with pytest.raises(ParameterError, match=f'parameter file {path} is not YAML'):
        load_params(path)
    with pytest.raises(ParameterError, match='absent.yaml: no such file'):
        load_params(tmp_path / 'absent.yaml')


def test_mounting_error_at_the_limit_is_accepted():
    p = load_params(hall_offsets_deg=[30.0, -30.0, 0, 0, 0, 0])
    assert p.hall_offsets_deg[:2] == (30.0, -30.0)


@pytest.mark.parametrize('option, value', [
    ('hall_count', 4), ('pwm', 'svpwm'), ('carrier_hz', 0.0), ('sample_rate_hz', -1.0),
    ('control_rate_hz', 0.0), ('max_step', float('inf')),
])
def test_bad_option_is_refused_by_name(option, value):
    with pytest.raises(ValueError, match=option):
        Plant(load_params(), PlantOptions(**{option: value}))


def test_every_load_mode_has_an_engine_code():
    from bldc_sim_pkg.plant.model import LOAD_CODES
    from bldc_sim_pkg.plant.params import LOAD_MODES
    assert set(LOAD_CODES) == set(LOAD_MODES)
    assert len(set(LOAD_CODES.values())) == len(LOAD_CODES)


def test_a_motor_file_without_the_fidelity_parameters_loads_at_their_ideal_values(tmp_path):
    from bldc_sim_pkg.plant.params import FIDELITY_SPECS, default_motor_path
    names = {spec.name for spec in FIDELITY_SPECS}
    lines = [line for line in default_motor_path().read_text().splitlines()
             if line.split(':')[0] not in names]
    path = tmp_path / 'old_motor.yaml'
    path.write_text('\n'.join(lines))
    assert load_params(path) == load_params()
    for spec in FIDELITY_SPECS:
        assert getattr(load_params(), spec.name) == spec.default, spec.name


@pytest.mark.parametrize('name, value', [
    ('coulomb_torque', -0.1), ('breakaway_torque', -1.0), ('slots', 0), ('slots', 2.5),
    ('cogging_torque', -0.01), ('cogging_harmonics', [0.0, 0.0]), ('thermal_resistance', -1.0),
    ('thermal_capacitance', 0.0), ('initial_temperature', -300.0), ('temp_coeff_ke', 0.5),
])
def test_bad_fidelity_parameter_is_refused_by_name(name, value):
    with pytest.raises(ParameterError, match=repr(name)):
        load_params(**{name: value})
