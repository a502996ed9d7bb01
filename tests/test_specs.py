"""The one parameter system: errors name the parameter, its range and where the value came from."""

import math

import pytest

from bldc_commutator_pkg import CommutatorParams
from bldc_commutator_pkg.control.params import SPECS
from bldc_commutator_pkg.interface.specs import ParameterError, Spec
from bldc_sim_pkg.plant import PARAM_SPECS, load_params
from bldc_sim_pkg.plant.params import default_motor_path


def test_an_override_is_blamed_on_its_source_not_on_the_file():
    # Regression: load_params(resistance=-1) blamed default_motor.yaml.
    with pytest.raises(ParameterError) as err:
        load_params(resistance=-1)
    assert str(err.value).startswith('keyword argument: ')
    assert 'default_motor.yaml' not in str(err.value)
    with pytest.raises(ParameterError, match=r"^--load: parameter 'load_torque' \[N\*m\] must be "
                                             r'finite, got nan$'):
        load_params(overrides_from='--load', load_torque=math.nan)


def test_a_bad_value_in_a_file_is_blamed_on_the_file(tmp_path):
    path = tmp_path / 'motor.yaml'
    path.write_text(default_motor_path().read_text().replace('ke: 0.1 ', 'ke: -0.1 '))
    with pytest.raises(ParameterError, match=rf"^{path}: parameter 'ke' .* must be > 0"):
        load_params(path)


def test_a_key_given_twice_in_a_file_is_refused_naming_the_key(tmp_path):
    # Regression: duplicate keys were accepted, the last value winning.
    path = tmp_path / 'motor.yaml'
    path.write_text(default_motor_path().read_text() + 'resistance: 0.3\n')
    with pytest.raises(ParameterError, match=rf"parameter file {path}: key 'resistance' is given "
                                             r'twice \(lines \d+ and \d+\)'):
        load_params(path)


def test_the_default_motor_file_names_every_parameter_once():
    assert set(load_params().as_dict()) == {spec.name for spec in PARAM_SPECS}


@pytest.mark.parametrize('spec, value, message', [
    (Spec('x', 'V', 'd', low=0.0), -1.0, r"parameter 'x' \[V\] must be >= 0, got -1.0"),
    (Spec('x', 'V', 'd', low=0.0, high=1.0, high_open=True), 1.0, r'must be in \[0, 1\)'),
    (Spec('n', '-', 'd', kind=int, low=1), 2.5, r"parameter 'n' must be a whole number"),
    (Spec('n', '-', 'd', kind=int, low=1), math.inf, 'must be a whole number'),
    (Spec('b', '-', 'd', kind=bool), 'yes', 'must be true or false'),
    (Spec('b', '-', 'd', kind=bool), 1, 'must be true or false'),
    (Spec('c', '-', 'd', kind=int, choices=(3, 6)), True, 'must be one of 3, 6'),
    (Spec('s', '-', 'd', kind=str), 3, 'must be a string'),
    (Spec('v', 'deg', 'd', low=-1, high=1, length=2), [0.0], 'must be a list of 2 numbers'),
    (Spec('v', 'deg', 'd', low=-1, high=1, length=2), [0.0, 2.0], r'must be in \[-1, 1\]'),
    (Spec('x', 'V', 'd'), None, 'must be a number, got None'),
])
def test_spec_errors_say_what_was_wrong(spec, value, message):
    with pytest.raises(ParameterError, match=message):
        spec.check(value, 'somewhere')


def test_specs_carry_what_a_ros_parameter_descriptor_needs():
    for spec in (*PARAM_SPECS, *SPECS.values()):
        assert spec.description and spec.kind in (float, int, str, bool)
        assert spec.range_text()
    physics = {s.name for s in PARAM_SPECS if s.read_only}
    assert {'resistance', 'ke', 'bus_voltage'} <= physics and 'load_torque' not in physics
    assert SPECS['hall_count'].read_only and not SPECS['kp'].read_only


def test_commutator_defaults_come_from_the_specs():
    params = CommutatorParams()
    for name in ('hall_count', 'dead_time', 'pwm_scheme'):
        assert getattr(params, name) == SPECS[name].default
    assert CommutatorParams(hall_count=3.0).hall_count == 3 and isinstance(
        CommutatorParams(hall_count=3.0).hall_count, int)
