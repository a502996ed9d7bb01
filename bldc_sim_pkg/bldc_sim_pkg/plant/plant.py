"""The plant: motor, bridge and Hall sensors joined, for batch runs and controllers in the loop.

    plant = Plant(load_params(), PlantOptions(hall_count=6))
    plant.set_duties([1, 0, 0, 0, 0, 1])          # Q1..Q6
    m = plant.advance(t_max)                       # to the next Hall edge, control tick or t_max

Stopping at a Hall edge or a control tick costs no accuracy: the engine lands on the instant
exactly and restarts from the same state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from . import engine as eng
from .bridge import checked_duties
from .emf import PHASE_SHIFT, TWO_PI, shape_values, trapezoid_breakpoints
from .hall_sensors import HALL_COUNTS, code_from_levels, levels, rising_angles
from .params import PlantParams

PWM_MODES = ('averaged', 'switching')
LOAD_CODES = {'constant': eng.LOAD_CONSTANT, 'step': eng.LOAD_STEP, 'fan': eng.LOAD_FAN,
              'fixed_speed': eng.LOAD_FIXED_SPEED}
MERGE_RAD = 1e-9          # angle boundaries closer than this are one boundary
# Default RK4 step: at most 8% of the electrical time constant (local error ~1e-8 relative,
# see tests/plant/test_convergence.py) and 200 us; output samples are interpolated, not stepped.
AUTO_MAX_STEP = 200e-6
AUTO_STEP_PER_TIME_CONSTANT = 0.08


class PlantError(RuntimeError):
    """The integration could not go on (reported with the state where it stopped)."""


@dataclass(frozen=True)
class PlantOptions:
    """How the plant is simulated (the physics is in PlantParams)."""

    hall_count: int = 3                  # 3 or 6 sensors
    pwm: str = 'averaged'                # 'averaged' or 'switching'
    carrier_hz: float = 20e3             # PWM carrier (switching mode)
    sample_rate_hz: float = 20e3         # output sample rate
    control_rate_hz: float | None = None  # advance() also stops at ticks of this rate
    stop_at_hall_edges: bool = True      # advance() stops at every Hall edge
    max_step: float | None = None        # s, longest RK4 step; None: min(200 us, 0.08 L/R)
    event_tolerance: float = 1e-12       # s, event location accuracy
    # Hall code -> six duties (Q1..Q6), applied inside the engine at every Hall edge, as a
    # gate driver with a commutation table does; for batch runs without a controller in the loop.
    gate_table: Mapping[int, Sequence[float]] | None = None

    def __post_init__(self):
        if self.hall_count not in HALL_COUNTS:
            raise ValueError(f'option hall_count must be 3 or 6, got {self.hall_count!r}')
        if self.pwm not in PWM_MODES:
            raise ValueError(f'option pwm must be one of {", ".join(PWM_MODES)}, '
                             f'got {self.pwm!r}')
        for name in ('carrier_hz', 'sample_rate_hz', 'max_step', 'event_tolerance'):
            value = getattr(self, name)
            if name == 'max_step' and value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'option {name} must be a positive number, got {value!r}')
        rate = self.control_rate_hz
        if rate is not None and not (math.isfinite(rate) and rate > 0):
            raise ValueError(f'option control_rate_hz must be positive or None, got {rate!r}')


class Measurement(NamedTuple):
    """What a controller sees when advance() returns."""

    t: float
    reason: str              # 'hall_edge', 'control_tick' or 't_max'
    hall_code: int
    ia: float
    ib: float
    ic: float
    omega_m: float           # rad/s, mechanical
    theta_e: float           # rad, electrical, unwrapped
    theta_m: float           # rad, mechanical, unwrapped
    torque: float            # N*m, electromagnetic


SAMPLE_COLUMNS = ('t', 'ia', 'ib', 'ic', 'va', 'vb', 'vc', 'vn', 'torque', 'omega_m',
                  'theta_e', 'hall_code')
EDGE_COLUMNS = ('t', 'sensor', 'level', 'code', 'theta_e')


@dataclass(frozen=True)
class AngleSegments:
    """The electrical cycle cut at every back-EMF breakpoint and Hall edge."""

    angle: np.ndarray        # (m,) boundary angles in [0, 2pi), ascending
    code: np.ndarray         # (m,) Hall code on [angle[j], angle[j+1])
    f0: np.ndarray           # (m, 3) back-EMF shape at angle[j]
    slope: np.ndarray        # (m, 3) its slope [1/rad] on the segment
    hall_mask: np.ndarray    # (m,) bit s set: sensor s has an edge at angle[j]

    def index_at(self, theta_e: float) -> int:
        """Unbounded segment index containing theta_e (segments repeat every 2pi)."""
        turns = math.floor(theta_e / TWO_PI)
        j = int(np.searchsorted(self.angle, theta_e - TWO_PI * turns, side='right')) - 1
        return j + turns * len(self.angle)


def build_segments(params: PlantParams, hall_count: int) -> AngleSegments:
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
    return AngleSegments(angle, code.astype(np.int64), f0, slope, mask)


def _packed_params(params: PlantParams, options: PlantOptions) -> np.ndarray:
    prm = np.zeros(eng.N_P)
    prm[eng.P_R] = params.resistance
    prm[eng.P_L] = params.inductance
    prm[eng.P_KE] = params.ke
    prm[eng.P_POLES] = params.pole_pairs
    prm[eng.P_J] = params.inertia
    prm[eng.P_B] = params.friction
    prm[eng.P_UD] = params.bus_voltage
    prm[eng.P_VF] = params.diode_drop
    prm[eng.P_RON] = params.switch_resistance
    prm[eng.P_SINUS] = 1.0 if params.emf_shape == 'sinusoidal' else 0.0
    prm[eng.P_LOAD_MODE] = LOAD_CODES[params.load_mode]
    prm[eng.P_TL] = params.load_torque
    prm[eng.P_TL2] = params.load_step_torque
    prm[eng.P_T_STEP] = params.load_step_time
    prm[eng.P_KFAN] = params.fan_coefficient
    prm[eng.P_SWITCHING] = 1.0 if options.pwm == 'switching' else 0.0
    prm[eng.P_CARRIER_T] = 1.0 / options.carrier_hz
    prm[eng.P_SAMPLE_DT] = 1.0 / options.sample_rate_hz
    prm[eng.P_MAX_STEP] = options.max_step or min(
        AUTO_MAX_STEP, AUTO_STEP_PER_TIME_CONSTANT * params.inductance / params.resistance)
    prm[eng.P_EVENT_TOL] = options.event_tolerance
    prm[eng.P_STOP_ON_HALL] = 1.0 if options.stop_at_hall_edges else 0.0
    prm[eng.P_N_HALLS] = options.hall_count
    prm[eng.P_INV_L] = 1.0 / params.inductance
    prm[eng.P_INV_J] = 1.0 / params.inertia
    return prm


class Plant:
    """Motor + bridge + Hall sensors, integrated event by event."""

    def __init__(self, params: PlantParams, options: PlantOptions | None = None):
        self.params = params
        self.options = options or PlantOptions()
        self.segments = build_segments(params, self.options.hall_count)
        self._P = _packed_params(params, self.options)
        self._clock = np.zeros(1)
        self._y = np.zeros(eng.N_Y)
        speed = params.fixed_speed if params.load_mode == 'fixed_speed' else params.initial_speed
        self._y[eng.Y_W] = speed
        self._y[eng.Y_TH] = math.radians(params.initial_angle_deg)
        self._iv = np.zeros(eng.N_I, dtype=np.int64)
        self._iv[eng.I_SEG] = self.segments.index_at(self._y[eng.Y_TH])
        self._iv[eng.I_MODE:eng.I_MODE + 3] = eng.MODE_FLOAT
        self._duty = np.zeros(6)          # engine order: A+ B+ C+ A- B- C-
        self._tables = (self.segments.angle, self.segments.f0, self.segments.slope,
                        self.segments.code, self.segments.hall_mask)
        self._meas = np.zeros((1, eng.N_S))
        self._gate_lut = _gate_lut(self.options.gate_table, self.segments.code)
        self._P[eng.P_GATE_TABLE] = 0.0 if self.options.gate_table is None else 1.0
        self._samples = np.zeros((int(self.options.sample_rate_hz) + 16, eng.N_S))  # 1 s
        self._n_samples = 0
        self._edges = np.zeros((1024, eng.N_H))
        self._n_edges = 0
        self.counters = np.zeros(3, dtype=np.int64)   # RK4 steps, events, root-finding steps
        self._tick = self.options.control_rate_hz and 1.0 / self.options.control_rate_hz
        self._next_tick_index = 1

    # -- control -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self._clock[0])

    def set_duties(self, duties) -> None:
        """Command the six switches (Q1..Q6 duties in [0, 1]) from now on."""
        self._duty[:] = checked_duties(duties, self.t)

    def advance(self, t_max: float) -> Measurement:
        """Integrate to the next Hall edge (if enabled), control tick or t_max."""
        if not math.isfinite(t_max):
            raise ValueError(f't_max must be finite, got {t_max!r}')
        t_stop = max(t_max, self.t)
        tick_time = None
        if self._tick:
            while self._next_tick_index * self._tick <= self.t:
                self._next_tick_index += 1
            tick_time = self._next_tick_index * self._tick
            t_stop = min(t_stop, tick_time)
        while True:
            status, self._n_samples, self._n_edges = eng.advance(
                self._clock, self._y, self._iv, self._P, self._duty, t_stop, *self._tables,
                self._samples, self._n_samples, self._edges, self._n_edges, self.counters,
                self._meas, self._gate_lut)
            if status == eng.ST_SAMPLES_FULL:
                self._samples = _grown(self._samples)
            elif status == eng.ST_EDGES_FULL:
                self._edges = _grown(self._edges)
            elif status == eng.ST_STUCK:
                raise PlantError(f'conduction modes did not settle at t={self.t:.9f} s '
                                 f'(currents {self._y[:3]}, modes {self._iv[1:4]})')
            else:
                break
        if status == eng.ST_HALL:
            reason = 'hall_edge'
        elif tick_time is not None and self.t >= tick_time:
            reason = 'control_tick'
            self._next_tick_index += 1
        else:
            reason = 't_max'
        return self._measurement_from(self._meas[0].tolist(), reason)

    def _measurement_from(self, row, reason: str) -> Measurement:
        t, ia, ib, ic, _, _, _, _, torque, omega, theta, code = row
        return Measurement(t, reason, int(code), ia, ib, ic, omega, theta,
                           theta / self.params.pole_pairs, torque)

    def run_until(self, t_end: float) -> Measurement:
        """Advance through every Hall edge and control tick to t_end, duties unchanged."""
        m = self.advance(t_end)
        while self.t < t_end:
            m = self.advance(t_end)
        return m

    def measurement(self, reason: str = 't_max') -> Measurement:
        """The state now, as advance() reports it.

        A zero-length advance() computes it, so that the neutral, the terminal voltages and the
        torque come from the same code as every sample; a one-row sample buffer that is
        already full keeps that call from writing a sample.
        """
        row = np.zeros((1, eng.N_S))
        eng.advance(self._clock, self._y, self._iv, self._P, self._duty, self.t, *self._tables,
                    np.zeros((1, eng.N_S)), 1, self._edges, self._n_edges, self.counters, row,
                    self._gate_lut)
        return self._measurement_from(row[0].tolist(), reason)

    # -- outputs -------------------------------------------------------------------------
    def samples(self, clear: bool = False) -> dict[str, np.ndarray]:
        """Output samples so far, one array per column of SAMPLE_COLUMNS."""
        data = self._samples[:self._n_samples]
        out = {name: data[:, j].copy() for j, name in enumerate(SAMPLE_COLUMNS)}
        out['hall_code'] = out['hall_code'].astype(np.int64)
        if clear:
            self._n_samples = 0
        return out

    def hall_edges(self, clear: bool = False) -> dict[str, np.ndarray]:
        """Every Hall edge so far with its exact time: t, sensor (0..5), level, code, theta_e."""
        data = self._edges[:self._n_edges]
        out = {name: data[:, j].copy() for j, name in enumerate(EDGE_COLUMNS)}
        for name in ('sensor', 'level', 'code'):
            out[name] = out[name].astype(np.int64)
        if clear:
            self._n_edges = 0
        return out

    def energy(self) -> dict[str, float]:
        """Energy integrals since t = 0 [J] and the stored energies now."""
        y = self._y
        return {
            'input': y[eng.Y_E_IN], 'copper': y[eng.Y_E_CU], 'switch': y[eng.Y_E_SW],
            'diode': y[eng.Y_E_DIODE], 'mechanical': y[eng.Y_E_MECH], 'friction': y[eng.Y_E_FRIC],
            'load': y[eng.Y_E_LOAD],
            'magnetic': 0.5 * self.params.inductance * float(np.dot(y[:3], y[:3])),
            'kinetic': 0.5 * self.params.inertia * y[eng.Y_W] ** 2,
        }


def _gate_lut(gate_table, codes) -> np.ndarray:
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


def _grown(buffer: np.ndarray) -> np.ndarray:
    bigger = np.zeros((2 * buffer.shape[0], buffer.shape[1]))
    bigger[:buffer.shape[0]] = buffer
    return bigger
