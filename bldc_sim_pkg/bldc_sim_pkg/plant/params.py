"""Plant parameters: one table of names, units, ranges and meanings, and their loading.

Every consumer (the engine, later the ROS nodes, the CLI and the docs) reads PARAM_SPECS, so a
parameter's name, unit and range are written here and nowhere else.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

EMF_SHAPES = ('trapezoidal', 'sinusoidal')
from .loads import LOAD_MODES  # noqa: E402, I001 (in place of the tuple, to keep the diff minimal)
MAX_HALL_OFFSET_DEG = 30.0


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or out of range."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    unit: str
    description: str
    kind: type = float
    low: float | None = None          # bound, see low_open
    high: float | None = None
    low_open: bool = False            # True: value must be > low, not >= low
    high_open: bool = False
    choices: tuple[str, ...] = ()
    length: int = 0                   # > 0: a list of that many floats


PARAM_SPECS: tuple[ParamSpec, ...] = (
    # Motor
    ParamSpec('resistance', 'ohm', 'phase resistance R', low=0.0, low_open=True),
    ParamSpec('inductance', 'H', 'phase inductance L - M (self minus mutual)',
              low=0.0, low_open=True),
    ParamSpec('ke', 'V*s/rad', 'back-EMF constant: phase EMF peak per mechanical rad/s; '
              'Te = ke * sum(f_k * i_k)', low=0.0, low_open=True),
    ParamSpec('pole_pairs', '-', 'pole pairs p (theta_e = p * theta_m)', kind=int, low=1),
    ParamSpec('emf_shape', '-', 'back-EMF shape f(theta_e)', kind=str, choices=EMF_SHAPES),
    ParamSpec('flat_top_deg', 'deg (el.)', 'flat top of the trapezoidal back-EMF',
              low=0.0, high=180.0, low_open=True, high_open=True),
    ParamSpec('inertia', 'kg*m^2', 'rotor plus load inertia J', low=0.0, low_open=True),
    ParamSpec('friction', 'N*m*s/rad', 'viscous friction B', low=0.0),
    # Bridge
    ParamSpec('bus_voltage', 'V', 'DC bus voltage Ud', low=0.0, low_open=True),
    ParamSpec('diode_drop', 'V', 'freewheeling diode forward voltage', low=0.0),
    ParamSpec('switch_resistance', 'ohm', 'switch on-resistance', low=0.0),
    # Load
    ParamSpec('load_mode', '-', 'load torque model', kind=str, choices=LOAD_MODES),
    ParamSpec('load_torque', 'N*m', 'constant load torque, signed: an active load like gravity '
              '(before the step in step mode)'),
    ParamSpec('load_step_torque', 'N*m', 'load torque after the step (step mode)'),
    ParamSpec('load_step_time', 's', 'time of the load step (step mode)', low=0.0),
    ParamSpec('fan_coefficient', 'N*m*s^2/rad^2',
              'fan load k: T = k * w * abs(w), opposing the motion (fan mode)', low=0.0),
    ParamSpec('fixed_speed', 'rad/s', 'imposed mechanical speed (fixed_speed mode)'),
    # Sensors
    ParamSpec('hall_offsets_deg', 'deg (el.)', "mounting error of HA HB HC HA' HB' HC' "
              '(positive: edges later in forward rotation)',
              low=-MAX_HALL_OFFSET_DEG, high=MAX_HALL_OFFSET_DEG, length=6),
    # Initial state
    ParamSpec('initial_speed', 'rad/s', 'mechanical speed at t = 0'),
    ParamSpec('initial_angle_deg', 'deg (el.)', 'electrical angle at t = 0'),
    # Rating (used by demos and reports, not by the physics)
    ParamSpec('rated_torque', 'N*m', 'rated load torque', low=0.0, low_open=True),
    ParamSpec('rated_speed', 'rad/s', 'rated mechanical speed', low=0.0, low_open=True),
)
SPECS_BY_NAME = {spec.name: spec for spec in PARAM_SPECS}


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

    def __post_init__(self):
        for spec in PARAM_SPECS:
            object.__setattr__(self, spec.name, _checked(spec, getattr(self, spec.name)))

    def replace(self, **overrides) -> PlantParams:
        unknown = sorted(set(overrides) - set(SPECS_BY_NAME))
        if unknown:
            raise ParameterError(f'unknown parameter(s): {", ".join(unknown)}')
        return dataclasses.replace(self, **overrides)

    def as_dict(self) -> dict:
        return {spec.name: _plain(getattr(self, spec.name)) for spec in PARAM_SPECS}


def _plain(value):
    return list(value) if isinstance(value, tuple) else value


def _checked(spec: ParamSpec, value):
    where = f'parameter {spec.name!r} [{spec.unit}]'
    if spec.length:
        if isinstance(value, str) or not hasattr(value, '__len__') or len(value) != spec.length:
            raise ParameterError(f'{where} must be a list of {spec.length} numbers, got {value!r}')
        return tuple(_checked_number(spec, v, where) for v in value)
    if spec.kind is str:
        if value not in spec.choices:
            raise ParameterError(
                f'{where} must be one of {", ".join(spec.choices)}; got {value!r}')
        return value
    return _checked_number(spec, value, where)


def _checked_number(spec: ParamSpec, value, where: str):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{where} must be a number, got {value!r}')
    if spec.kind is int:
        if int(value) != value:
            raise ParameterError(f'{where} must be a whole number, got {value!r}')
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{where} must be finite, got {value!r}')
    if spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low):
        raise ParameterError(f'{where} must be {">" if spec.low_open else ">="} {spec.low:g}, '
                             f'got {value!r}')
    if spec.high is not None and (value >= spec.high if spec.high_open else value > spec.high):
        raise ParameterError(f'{where} must be {"<" if spec.high_open else "<="} '
                             f'{spec.high:g}, got {value!r}')
    return value


DEFAULT_MOTOR_FILE = 'default_motor.yaml'


def load_params(path: str | Path | None = None, **overrides) -> PlantParams:
    """Load a parameter file (default: the packaged default motor), then apply overrides.

    A file must name every parameter, once; unknown names are refused, so a typo is not
    silently replaced by a default.
    """
    if path is None:
        text = resources.files('bldc_sim_pkg').joinpath('config', DEFAULT_MOTOR_FILE).read_text()
        source = f'<package>/config/{DEFAULT_MOTOR_FILE}'
    else:
        source = str(path)
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ParameterError(f'cannot read parameter file {source}: {exc}') from exc
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(f'{source}: not valid YAML: {exc}') from exc
    if not isinstance(values, dict):
        raise ParameterError(f'{source}: expected a mapping of parameter names to values')
    values = {**values, **overrides}
    unknown = sorted(set(values) - set(SPECS_BY_NAME))
    missing = [spec.name for spec in PARAM_SPECS if spec.name not in values]
    if unknown:
        raise ParameterError(f'{source}: unknown parameter(s): {", ".join(unknown)}')
    if missing:
        raise ParameterError(f'{source}: missing parameter(s): {", ".join(missing)}')
    try:
        return PlantParams(**values)
    except ParameterError as exc:
        raise ParameterError(f'{source}: {exc}') from None


def _range_text(spec: ParamSpec) -> str:
    if spec.choices:
        return ', '.join(spec.choices)
    low = '' if spec.low is None else f'{"(" if spec.low_open else "["}{spec.low:g}'
    high = '' if spec.high is None else f'{spec.high:g}{")" if spec.high_open else "]"}'
    if not low and not high:
        return 'finite'
    if not high:
        return f'{"> " if spec.low_open else ">= "}{spec.low:g}'
    text = f'{low or "(-inf"}, {high}'
    return f'each in {text}' if spec.length else text


def parameter_table_markdown(defaults: PlantParams | None = None) -> str:
    """The parameter table of the README, rendered from PARAM_SPECS and the default motor."""
    defaults = defaults or load_params()
    rows = ['| parameter | unit | default motor | range | meaning |',
            '| --- | --- | --- | --- | --- |']
    for spec in PARAM_SPECS:
        value = getattr(defaults, spec.name)
        shown = ', '.join(f'{v:g}' for v in value) if spec.length else (
            value if isinstance(value, str) else f'{value:g}')
        rows.append(f'| `{spec.name}` | {spec.unit} | {shown} | {_range_text(spec)} | '
                    f'{spec.description} |')
    return '\n'.join(rows)
