"""Plant parameters: one table of names, units, ranges and meanings, and their loading.

Every consumer (the engine, the ROS nodes, the CLI and the docs) reads PARAM_SPECS, so a
parameter's name, unit and range are written here and nowhere else. The Spec type is the one
both packages share (bldc_commutator_pkg.interface.specs). The motor's physics is read-only:
the plant node takes it at start-up only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from bldc_commutator_pkg import yaml_input
from bldc_commutator_pkg.interface.specs import (
    ParameterError,
    Spec,
    by_name,
    check_mapping,
    markdown_table,
    validate_dataclass,
)

from .bus import BUS_MODELS
from .loads import LOAD_MODES

EMF_SHAPES = ('trapezoidal', 'sinusoidal')
MAX_HALL_OFFSET_DEG = 30.0
MAX_LOAD_TORQUE = 1e3      # N*m: a finite but absurd load would drive the state to NaN


def _physics(name: str, unit: str, description: str, **rule: Any) -> Spec:
    """A parameter of the simulated hardware: fixed for a run (read-only in the nodes)."""
    return Spec(name, unit, description, read_only=True, **rule)


ABSOLUTE_ZERO_C = -273.15
# Below this a saturation current leaves no inductance at any current a drive carries (and
# 1/Isat^2 overflows near 1e-154 A): refused rather than integrated with vanishing steps.
MIN_SATURATION_CURRENT = 1e-3
# Fidelity options (mechanics.py, thermal.py, bus.py, the over-current trip, saturation.py):
# each has a default, its ideal value, so a parameter file written before them still loads and
# means what it meant.
FIDELITY_SPECS: tuple[Spec, ...] = (
    # Coulomb friction with stiction (mechanics.py)
    _physics('coulomb_torque', 'N*m', 'Coulomb (kinetic) friction Tc, opposing the motion; '
             '0: none', default=0.0, low=0.0),
    _physics('breakaway_torque', 'N*m', 'stiction: at rest the rotor holds while abs(net '
             'torque) <= this; at least coulomb_torque; 0: none', default=0.0, low=0.0),
    # Cogging (mechanics.py)
    _physics('slots', '-', 'stator slots: lcm(slots, 2p) cogging periods per revolution',
             kind=int, default=12, low=1),
    _physics('cogging_torque', 'N*m', 'cogging amplitude a1: Tcog = sum_h a_h sin(h n '
             '(theta_m - theta0)), n = lcm(slots, 2p); 0: none', default=0.0, low=0.0),
    _physics('cogging_harmonics', 'N*m', 'cogging harmonic amplitudes a2, a3, a4 (signed)',
             default=(0.0, 0.0, 0.0), length=3),
    _physics('cogging_angle_deg', 'deg (mech.)', 'cogging phase theta0 against theta_m',
             default=0.0),
    # Winding temperature (thermal.py)
    _physics('temp_coeff_resistance', '1/K', 'R(T) = R (1 + alpha (T - T_ref)); copper 0.00393',
             default=0.0, low=-0.01, high=0.01),
    _physics('temp_coeff_ke', '1/K', 'ke(T) = ke (1 + beta (T - T_ref)); NdFeB ~ -0.0012',
             default=0.0, low=-0.01, high=0.01),
    _physics('reference_temperature', 'degC', 'T_ref: where resistance and ke hold',
             default=25.0, low=ABSOLUTE_ZERO_C, low_open=True),
    _physics('ambient_temperature', 'degC', 'T_amb', default=25.0, low=ABSOLUTE_ZERO_C,
             low_open=True),
    _physics('initial_temperature', 'degC', 'winding temperature at t = 0', default=25.0,
             low=ABSOLUTE_ZERO_C, low_open=True),
    _physics('thermal_resistance', 'K/W', 'winding to ambient R_th; 0: no thermal dynamics '
             '(T stays at initial_temperature)', default=0.0, low=0.0),
    _physics('thermal_capacitance', 'J/K', 'heat capacity C_th of the winding node',
             default=500.0, low=0.0, low_open=True),
    # DC bus (bus.py)
    _physics('bus_model', '-', 'DC bus: ideal (stiff at bus_voltage), source (EMF bus_voltage '
             'behind source_resistance, a bus capacitor; it sinks current) or diode_source '
             '(the same behind a diode: it cannot sink, regeneration pumps the bus up)',
             kind=str, default='ideal', choices=BUS_MODELS),
    _physics('source_resistance', 'ohm', 'source internal resistance R_s (source modes)',
             default=0.1, low=0.0, low_open=True),
    _physics('bus_capacitance', 'F', 'bus capacitor C (source modes)', default=2e-3, low=0.0,
             low_open=True),
    _physics('overvoltage_limit', 'V', 'bus over-voltage trip (source modes): at it every '
             'switch turns off, latched (Plant.fault, Plant.clear_fault); 0: none',
             default=0.0, low=0.0),
    # Over-current trip (engine.py; docs/plant-model.md)
    _physics('overcurrent_limit', 'A', 'phase over-current trip: when any abs(i_k) reaches it '
             'every switch turns off, latched (Plant.fault, Plant.clear_fault); 0: none',
             default=0.0, low=0.0),
    # Inductance saturation (saturation.py)
    _physics('saturation_current', 'A', 'Isat: the incremental inductance falls as '
             'L_d(i) = L0 / (1 + (i/Isat)^2), L0 = inductance; 0: none (L constant)',
             default=0.0, low=0.0),
)


PARAM_SPECS: tuple[Spec, ...] = (
    # Motor
    _physics('resistance', 'ohm', 'phase resistance R', low=0.0, low_open=True),
    _physics('inductance', 'H', 'phase inductance L - M (self minus mutual)',
             low=0.0, low_open=True),
    _physics('ke', 'V*s/rad', 'back-EMF constant: phase EMF peak per mechanical rad/s; '
             'Te = ke * sum(f_k * i_k)', low=0.0, low_open=True),
    _physics('pole_pairs', '-', 'pole pairs p (theta_e = p * theta_m)', kind=int, low=1),
    _physics('emf_shape', '-', 'back-EMF shape f(theta_e)', kind=str, choices=EMF_SHAPES),
    _physics('flat_top_deg', 'deg (el.)', 'flat top of the trapezoidal back-EMF',
             low=0.0, high=180.0, low_open=True, high_open=True),
    _physics('inertia', 'kg*m^2', 'rotor plus load inertia J', low=0.0, low_open=True),
    _physics('friction', 'N*m*s/rad', 'viscous friction B', low=0.0),
    # Bridge
    _physics('bus_voltage', 'V', 'DC bus voltage Ud', low=0.0, low_open=True),
    _physics('diode_drop', 'V', 'freewheeling diode forward voltage', low=0.0),
    _physics('switch_resistance', 'ohm', 'switch on-resistance', low=0.0),
    # Load (load_torque alone may change during a run: Plant.set_load_torque)
    _physics('load_mode', '-', 'load torque model', kind=str, choices=LOAD_MODES),
    Spec('load_torque', 'N*m', 'constant load torque, signed: an active load like gravity '
         '(before the step in step mode); the load_torque topic changes it within the same '
         'range', low=-MAX_LOAD_TORQUE, high=MAX_LOAD_TORQUE),
    _physics('load_step_torque', 'N*m', 'load torque after the step (step mode)'),
    _physics('load_step_time', 's', 'time of the load step (step mode)', low=0.0),
    _physics('fan_coefficient', 'N*m*s^2/rad^2',
             'fan load k: T = k * w * abs(w), opposing the motion (fan mode)', low=0.0),
    _physics('fixed_speed', 'rad/s', 'imposed mechanical speed (fixed_speed mode)'),
    # Sensors
    _physics('hall_offsets_deg', 'deg (el.)', "mounting error of HA HB HC HA' HB' HC' "
             '(positive: edges later in forward rotation)',
             low=-MAX_HALL_OFFSET_DEG, high=MAX_HALL_OFFSET_DEG, length=6),
    # Initial state
    _physics('initial_speed', 'rad/s', 'mechanical speed at t = 0'),
    _physics('initial_angle_deg', 'deg (el.)', 'electrical angle at t = 0'),
    # Rating (used by demos and reports, not by the physics)
    _physics('rated_torque', 'N*m', 'rated load torque', low=0.0, low_open=True),
    _physics('rated_speed', 'rad/s', 'rated mechanical speed', low=0.0, low_open=True),
    *FIDELITY_SPECS,
)
SPECS_BY_NAME = by_name(PARAM_SPECS)


@dataclass(frozen=True)
class PlantParams:
    """Validated plant parameters, SI units (angles in electrical degrees where named _deg)."""

    resistance: float
    inductance: float
    ke: float
    pole_pairs: int
    emf_shape: str
    flat_top_deg: float
    inertia: float
    friction: float
    bus_voltage: float
    diode_drop: float
    switch_resistance: float
    load_mode: str
    load_torque: float
    load_step_torque: float
    load_step_time: float
    fan_coefficient: float
    fixed_speed: float
    hall_offsets_deg: tuple[float, ...]
    initial_speed: float
    initial_angle_deg: float
    rated_torque: float
    rated_speed: float
    coulomb_torque: float = 0.0
    breakaway_torque: float = 0.0
    slots: int = 12
    cogging_torque: float = 0.0
    cogging_harmonics: tuple[float, ...] = (0.0, 0.0, 0.0)
    cogging_angle_deg: float = 0.0
    temp_coeff_resistance: float = 0.0
    temp_coeff_ke: float = 0.0
    reference_temperature: float = 25.0
    ambient_temperature: float = 25.0
    initial_temperature: float = 25.0
    thermal_resistance: float = 0.0
    thermal_capacitance: float = 500.0
    bus_model: str = 'ideal'
    source_resistance: float = 0.1
    bus_capacitance: float = 2e-3
    overvoltage_limit: float = 0.0
    overcurrent_limit: float = 0.0
    saturation_current: float = 0.0

    def __post_init__(self) -> None:
        validate_dataclass(self, SPECS_BY_NAME, 'PlantParams')
        if self.breakaway_torque < self.coulomb_torque:
            raise ParameterError(
                f'PlantParams: parameter \'breakaway_torque\' [N*m] must be at least '
                f'\'coulomb_torque\' ({self.coulomb_torque!r}: static friction is not below '
                f'kinetic), got {self.breakaway_torque!r}')
        for name, coeff in (('temp_coeff_resistance', self.temp_coeff_resistance),
                            ('temp_coeff_ke', self.temp_coeff_ke)):
            for temperature in (self.initial_temperature, self.ambient_temperature):
                if 1.0 + coeff * (temperature - self.reference_temperature) <= 0.0:
                    raise ParameterError(
                        f'PlantParams: parameter {name!r} [1/K] = {coeff!r} makes the scale '
                        f'factor non-positive at {temperature:g} degC')
        if self.overvoltage_limit != 0.0 and self.overvoltage_limit <= self.bus_voltage:
            raise ParameterError(
                f'PlantParams: parameter \'overvoltage_limit\' [V] must be 0 (none) or above '
                f'\'bus_voltage\' ({self.bus_voltage!r}: the bus starts there), got '
                f'{self.overvoltage_limit!r}')
        if 0.0 < self.saturation_current < MIN_SATURATION_CURRENT:
            raise ParameterError(
                f'PlantParams: parameter \'saturation_current\' [A] must be 0 (none) or at '
                f'least {MIN_SATURATION_CURRENT:g}, got {self.saturation_current!r}')

    def replace(self, *, source: str = 'PlantParams.replace', **overrides: Any) -> PlantParams:
        """A copy with some parameters changed; errors name `source`."""
        checked = check_mapping(SPECS_BY_NAME, overrides, source=source, require_all=False)
        return dataclasses.replace(self, **checked)

    def as_dict(self) -> dict[str, Any]:
        return {spec.name: _plain(getattr(self, spec.name)) for spec in PARAM_SPECS}


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def read_yaml_mapping(path: str | Path, source: str) -> dict[str, Any]:
    """A YAML file's mapping of names to values, each name once, read by the one loader
    (a regular file within its limits); errors name `source`."""
    try:
        values = yaml_input.load_file(path, f'parameter file {source}')
    except yaml_input.InputError as exc:
        raise ParameterError(str(exc)) from None
    if not isinstance(values, dict):
        raise ParameterError(f'{source}: expected a mapping of parameter names to values')
    return values


DEFAULT_MOTOR_FILE = 'default_motor.yaml'


def default_motor_path() -> Path:
    return Path(str(resources.files('bldc_sim_pkg').joinpath('config', DEFAULT_MOTOR_FILE)))


def load_params(path: str | Path | None = None, *, overrides_from: str = 'keyword argument',
                **overrides: Any) -> PlantParams:
    """Load a parameter file (default: the packaged default motor), then apply overrides.

    A file must name every parameter, once; unknown names are refused, so a typo is not
    silently replaced by a default. An error names where the bad value came from: the file,
    or `overrides_from` for the overrides (a terminal command passes its flag's name).
    """
    if path is None:
        path = default_motor_path()
        source = f'<package>/config/{DEFAULT_MOTOR_FILE}'
    else:
        source = str(path)
    values = check_mapping(SPECS_BY_NAME, read_yaml_mapping(path, source), source=source,
                           require_all=False)
    values.update(check_mapping(SPECS_BY_NAME, overrides, source=overrides_from,
                                require_all=False))
    for spec in FIDELITY_SPECS:            # optional in a file: the ideal value
        values.setdefault(spec.name, spec.default)
    check_mapping(SPECS_BY_NAME, values, source=source, require_all=True)
    return PlantParams(**values)


def parameter_table_markdown(defaults: PlantParams | None = None) -> str:
    """docs/plant-model.md's parameter table, rendered from PARAM_SPECS and the default motor."""
    defaults = defaults or load_params()
    return markdown_table(PARAM_SPECS, defaults.as_dict(), value_header='default motor')
