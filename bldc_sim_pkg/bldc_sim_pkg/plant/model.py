"""The engine's model assembled from the parameters and the options: the angle segments
(Hall edges and back-EMF kinks), the Model's fields (fidelity options, saturation), the
tables, the starting mechanical mode. The Plant (plant.py) builds its engine from these."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import engine as eng
from .bridge import checked_duties
from .bus import BUS_STEP_PER_TIME_CONSTANT
from .emf import PHASE_SHIFT, TWO_PI, shape_values, trapezoid_breakpoints
from .hall_sensors import code_from_levels, levels, rising_angles
from .loads import LOADS, LOADS_BY_NAME
from .mechanics import cogging_amplitudes, cogging_order
from .options import PlantOptions
from .params import PlantParams

LOAD_CODES = {load.name: load.code for load in LOADS}
MERGE_RAD = 1e-9          # angle boundaries closer than this are one boundary
# Default RK4 step: at most 8% of the electrical time constant (local error ~1e-8 relative,
# see tests/plant/test_convergence.py) and 200 us; output samples are interpolated, not stepped.
AUTO_MAX_STEP = 200e-6
AUTO_STEP_PER_TIME_CONSTANT = 0.08
# Default over-speed limit, in multiples of the no-load speed Ud / (2 ke): beyond it the motor
# is being driven by its load, far outside what the drive controls.
OVERSPEED_PER_NO_LOAD_SPEED = 3.0


def segment_index_at(segments: eng.Segments, theta_e: float) -> int:
    """Unbounded segment index containing theta_e (segments repeat every 2pi)."""
    turns = math.floor(theta_e / TWO_PI)
    j = int(np.searchsorted(segments.angle, theta_e - TWO_PI * turns, side='right')) - 1
    return j + turns * len(segments.angle)


def build_segments(params: PlantParams, hall_count: int) -> eng.Segments:
    rising = rising_angles(params.hall_offsets_deg, hall_count)
    sensor = np.tile(np.arange(hall_count), 2)
    hall_angles = np.mod(np.concatenate([rising, rising + math.pi]), TWO_PI)
    flat = math.radians(params.flat_top_deg)
    kinks = np.empty(0)
    if params.emf_shape == 'trapezoidal':
        kinks = np.mod(trapezoid_breakpoints(flat)[None, :] + PHASE_SHIFT * np.arange(3)[:, None],
                       TWO_PI).ravel()
    angles = np.sort(np.concatenate([hall_angles, kinks]))
    boundaries = [angles[0]]
    for a in angles[1:]:
        if a - boundaries[-1] > MERGE_RAD:
            boundaries.append(a)
    if TWO_PI - boundaries[-1] + boundaries[0] <= MERGE_RAD:
        boundaries.pop()
    angle = np.array(boundaries)
    m = len(angle)
    mask = np.zeros(m, dtype=np.int64)
    for a, s in zip(hall_angles, sensor, strict=True):
        gap = np.abs((angle - a + math.pi) % TWO_PI - math.pi)
        mask[int(np.argmin(gap))] |= 1 << int(s)
    ends = np.append(angle[1:], angle[0] + TWO_PI)
    middle = 0.5 * (angle + ends)
    code = code_from_levels(levels(middle, rising))
    f0 = shape_values(angle, params.emf_shape, flat)
    f1 = shape_values(ends, params.emf_shape, flat)
    slope = (f1 - f0) / (ends - angle)[:, None]
    return eng.Segments(*(np.ascontiguousarray(a) for a in
                          (angle, code.astype(np.int64), f0, slope, mask)))


def no_load_speed(params: PlantParams) -> float:
    """Mechanical speed where the line back-EMF 2E equals the bus voltage [rad/s]."""
    return params.bus_voltage / (2.0 * params.ke)


def engine_model(params: PlantParams, options: PlantOptions,
                 segments: eng.Segments) -> eng.Model:
    load = LOADS_BY_NAME[params.load_mode]
    max_speed = options.max_speed or OVERSPEED_PER_NO_LOAD_SPEED * no_load_speed(params)
    electrical_step = float(options.max_step or min(
        AUTO_MAX_STEP, AUTO_STEP_PER_TIME_CONSTANT * params.inductance / params.resistance))
    max_step = electrical_step
    if params.bus_model != 'ideal':      # R_s C is stiff for RK4 beyond 2.8 of it (bus.py)
        max_step = min(max_step, BUS_STEP_PER_TIME_CONSTANT * params.source_resistance
                       * params.bus_capacitance)
    return eng.Model(
        resistance=float(params.resistance), ke=float(params.ke),
        pole_pairs=float(params.pole_pairs), friction=float(params.friction),
        bus_voltage=float(params.bus_voltage), diode_drop=float(params.diode_drop),
        switch_resistance=float(params.switch_resistance),
        inv_inductance=1.0 / params.inductance, inv_inertia=1.0 / params.inertia,
        sinusoidal=params.emf_shape == 'sinusoidal', load_code=int(load.code),
        speed_imposed=bool(load.speed_imposed),
        load_step_torque=float(params.load_step_torque),
        load_step_time=float(params.load_step_time),
        fan_coefficient=float(params.fan_coefficient),
        switching=options.pwm == 'switching', carrier_period=1.0 / options.carrier_hz,
        sample_interval=1.0 / options.sample_rate_hz,
        max_step=max_step,
        event_tolerance=float(options.event_tolerance),
        stop_at_hall_edges=bool(options.stop_at_hall_edges), hall_count=int(options.hall_count),
        gate_table=options.gate_table is not None, max_speed=float(max_speed),
        **fidelity_model(params, load.speed_imposed),
        **saturation_model(params, electrical_step))


def fidelity_model(params: PlantParams, speed_imposed: bool) -> dict[str, Any]:
    """The Model fields of the fidelity options (mechanics.py, thermal.py, bus.py)."""
    a1, a2, a3, a4 = cogging_amplitudes(params)
    return dict(
        coulomb=(params.coulomb_torque > 0.0 or params.breakaway_torque > 0.0)
        and not speed_imposed,
        coulomb_torque=float(params.coulomb_torque),
        breakaway_torque=float(params.breakaway_torque),
        cogging=any(a != 0.0 for a in (a1, a2, a3, a4)),
        cogging_order=float(cogging_order(params.slots, params.pole_pairs)),
        cogging_a1=a1, cogging_a2=a2, cogging_a3=a3, cogging_a4=a4,
        cogging_offset=math.radians(params.cogging_angle_deg),
        temperature_dependent=(params.temp_coeff_resistance != 0.0
                               or params.temp_coeff_ke != 0.0),
        thermal=params.thermal_resistance > 0.0,
        temp_coeff_resistance=float(params.temp_coeff_resistance),
        temp_coeff_ke=float(params.temp_coeff_ke),
        reference_temperature=float(params.reference_temperature),
        ambient_temperature=float(params.ambient_temperature),
        inv_thermal_resistance=(1.0 / params.thermal_resistance
                                if params.thermal_resistance > 0.0 else 0.0),
        inv_thermal_capacitance=1.0 / params.thermal_capacitance,
        bus_dynamic=params.bus_model != 'ideal', bus_diode=params.bus_model == 'diode_source',
        source_resistance=float(params.source_resistance),
        inv_source_resistance=1.0 / params.source_resistance,
        inv_bus_capacitance=1.0 / params.bus_capacitance,
        overvoltage=params.overvoltage_limit > 0.0 and params.bus_model != 'ideal',
        overvoltage_limit=float(params.overvoltage_limit),
        overcurrent=params.overcurrent_limit > 0.0,
        overcurrent_limit=float(params.overcurrent_limit))


def saturation_model(params: PlantParams, electrical_step: float) -> dict[str, Any]:
    """The Model fields of inductance saturation (saturation.py), zeros when it is off;
    electrical_step: the RK4 step for the linear circuit (max_step, or 0.08 L/R)."""
    isat = params.saturation_current
    if isat == 0.0:
        return dict(saturation_coefficient=0.0, saturation_step=0.0, saturation_time_scale=0.0)
    return dict(saturation_coefficient=isat ** -2, saturation_step=electrical_step,
                saturation_time_scale=params.inductance / (params.resistance * isat))


def initial_mechanical_mode(model: eng.Model, speed: float) -> int:
    """Coulomb friction: sliding in the direction of the initial speed, stuck at rest."""
    if not model.coulomb:
        return eng.MECH_FREE
    if speed == 0.0:
        return eng.MECH_STUCK
    return eng.MECH_FORWARD if speed > 0.0 else eng.MECH_BACKWARD


def engine_tables(params: PlantParams, options: PlantOptions,
                  segments: eng.Segments) -> eng.Tables:
    event_times = sorted(float(getattr(params, name))
                         for name in LOADS_BY_NAME[params.load_mode].time_events)
    return eng.Tables(load_event_times=np.array(event_times, dtype=np.float64),
                      gate_duties=_gate_duties_by_code(options.gate_table, segments.code))


def _gate_duties_by_code(gate_table: Mapping[int, Sequence[float]] | None,
                         codes: np.ndarray) -> np.ndarray:
    """Gate table -> (64, 6) duties in engine order, indexed by Hall code."""
    lut = np.zeros((64, 6))
    if gate_table is None:
        return lut
    missing = sorted(set(int(c) for c in codes) - set(int(c) for c in gate_table))
    if missing:
        raise ValueError(f'option gate_table has no entry for Hall code(s) {missing}, '
                         'which these sensors produce')
    for code, duties in gate_table.items():
        if not 0 <= int(code) < 64:
            raise ValueError(f'option gate_table: Hall code {code!r} out of range 0..63')
        try:
            lut[int(code)] = checked_duties(duties, 0.0)
        except ValueError as exc:
            raise ValueError(f'option gate_table, code {code}: {exc}') from None
    return lut
