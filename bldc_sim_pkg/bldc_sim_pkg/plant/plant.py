"""The plant: motor, bridge and Hall sensors joined, for batch runs and controllers in the loop.

    plant = Plant(load_params(), PlantOptions(hall_count=6))
    plant.set_duties([1, 0, 0, 0, 0, 1])          # Q1..Q6
    m = plant.advance(t_max)                       # to the next Hall edge, control tick or t_max

Stopping at a Hall edge or a control tick costs no accuracy: the engine lands on the instant
exactly and restarts from the same state.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np

from . import engine as eng
from . import engine_call
from .bridge import checked_duties
from .loads import LOADS_BY_NAME
from .mechanics import cogging_potential
from .model import (
    build_segments,
    engine_model,
    engine_tables,
    initial_mechanical_mode,
    no_load_speed,
    segment_index_at,
)
from .options import PlantOptions
from .params import SPECS_BY_NAME, PlantParams
from .saturation import magnetic_energy

INITIAL_SAMPLE_ROWS = 4096      # buffers start here and double when full
INITIAL_EDGE_ROWS = 1024


class PlantError(RuntimeError):
    """The integration could not go on (reported with the state where it stopped)."""


class OverspeedError(PlantError):
    """The rotor exceeded PlantOptions.max_speed: the load drives the motor."""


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
    fault: str = ''          # while the bridge is tripped off, why (Plant.fault), else ''


SAMPLE_COLUMNS = eng.SAMPLE_COLUMNS
S_T, S_IA, S_W, S_TH, S_TE, S_CODE = eng.S_T, eng.S_IA, eng.S_W, eng.S_TH, eng.S_TE, eng.S_CODE
S_IB, S_IC = S_IA + 1, S_IA + 2
STATUS_T_STOP, STATUS_HALL_EDGE = eng.STATUS_T_STOP, eng.STATUS_HALL_EDGE
# A Measurement built without NamedTuple's Python-level __new__ (every stop makes one).
_new_measurement = tuple.__new__
EDGE_COLUMNS = eng.EDGE_COLUMNS
AngleSegments = eng.Segments


class Plant:
    """Motor + bridge + Hall sensors, integrated event by event."""

    def __init__(self, params: PlantParams, options: PlantOptions | None = None) -> None:
        self.params = params
        self.options = options or PlantOptions()
        self.segments = build_segments(params, self.options.hall_count)
        self._model = engine_model(params, self.options, self.segments)
        self._tables = engine_tables(params, self.options, self.segments)
        speed = params.fixed_speed if params.load_mode == 'fixed_speed' else params.initial_speed
        theta = math.radians(params.initial_angle_deg)
        y = np.zeros(eng.N_Y)
        y[eng.Y_W] = speed
        y[eng.Y_TH] = theta
        y[eng.Y_TEMP] = params.initial_temperature
        y[eng.Y_VBUS] = params.bus_voltage
        modes = np.full(eng.N_MODES, eng.MODE_FLOAT, dtype=np.int64)
        modes[eng.MECH] = initial_mechanical_mode(self._model, speed)
        modes[eng.BUS] = eng.BUS_CONDUCTING
        modes[eng.TRIP] = eng.TRIP_NONE
        self._cogging_start = cogging_potential(params, theta / params.pole_pairs)
        self._state = eng.State(
            clock=np.zeros(1), y=y, modes=modes,
            segment=np.array([segment_index_at(self.segments, theta)], dtype=np.int64),
            next_sample=np.zeros(1, dtype=np.int64),
            duty=np.zeros(6), load_torque=np.array([float(params.load_torque)]),
            counters=np.zeros(3, dtype=np.int64), trip=np.zeros(2))
        self.counters = self._state.counters     # RK4 steps, events, root-finding steps
        self._pole_pairs = params.pole_pairs
        # The last duties set, when they were a tuple (immutable, so the same object again
        # needs no second check); never with a gate table, which rewrites the duties itself.
        self._last_duties: object = None
        self._work = eng.new_work()
        self._out = eng.Buffers(np.zeros((INITIAL_SAMPLE_ROWS, eng.N_S)),
                                np.zeros((INITIAL_EDGE_ROWS, eng.N_H)),
                                np.zeros(2, dtype=np.int64), np.zeros(eng.N_S))
        self._bind_engine()
        self._tick = self.options.control_rate_hz and 1.0 / self.options.control_rate_hz
        self._next_tick_index = 1

    def _bind_engine(self) -> None:
        """The compiled entry points for this plant's structures (again after a buffer grew)."""
        self._held, self._advance, self._measure = engine_call.bind(
            self._model, self._tables, self.segments, self._state, self._work, self._out)
        # Memoryviews of the arrays read or written at every stop: an item is a Python float
        # or int, without numpy's scalar boxing (Any: typeshed's memoryview takes ints only).
        self._clock: Any = self._state.clock.data
        self._modes: Any = self._state.modes.data
        self._duty: Any = self._state.duty.data
        self._row: Any = self._out.measurement.data

    # -- control -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self._clock[0]

    @property
    def temperature(self) -> float:
        """Winding temperature now [degC] (thermal.py)."""
        return float(self._state.y[eng.Y_TEMP])

    @property
    def stuck(self) -> bool:
        """The rotor is held by stiction (mechanics.py)."""
        return bool(self._state.modes[eng.MECH] == eng.MECH_STUCK)

    @property
    def bus_voltage(self) -> float:
        """The bus (capacitor) voltage now [V] (bus.py; bus_voltage with the ideal bus)."""
        return float(self._state.y[eng.Y_VBUS])

    @property
    def fault(self) -> str:
        """Why the bridge is tripped off, '' while it is not: 'overvoltage' (the bus reached
        overvoltage_limit, bus.py) or 'overcurrent: |ia| reached 40 A at t=0.001013663 s'
        (a phase current's magnitude reached overcurrent_limit; the phase that did, the limit
        and the time of the crossing)."""
        code = self._modes[eng.TRIP]
        if code == eng.TRIP_NONE:
            return ''
        if code == eng.TRIP_OVERVOLTAGE:
            return 'overvoltage'
        phase = 'abc'[code - eng.TRIP_OVERCURRENT]
        return (f'overcurrent: |i{phase}| reached {self.params.overcurrent_limit:g} A at '
                f't={self._state.trip[0]:.9f} s')

    def clear_fault(self) -> None:
        """Re-enable a tripped bridge: the duties set from now on take effect again (at the
        limit or above it, it trips again at once)."""
        self._state.modes[eng.TRIP] = eng.TRIP_NONE
        self._state.trip[:] = 0.0
        self._last_duties = None        # the next duties are applied even if unchanged

    def set_duties(self, duties: Iterable[float]) -> None:
        """Command the six switches (Q1..Q6 duties in [0, 1]) from now on; while the bridge
        is tripped (Plant.fault) they are held off."""
        if duties is self._last_duties:
            return          # the same tuple as last time (immutable, so already checked)
        a_high, b_high, c_high, a_low, b_low, c_low = checked_duties(duties, self._clock[0])
        view = self._duty         # item by item: cheaper than a numpy slice from a list
        view[0], view[1], view[2] = a_high, b_high, c_high
        view[3], view[4], view[5] = a_low, b_low, c_low
        if type(duties) is tuple and self.options.gate_table is None:
            self._last_duties = duties
        else:
            self._last_duties = None

    def set_load_torque(self, torque: float) -> None:
        """Change the constant load torque [N*m, signed] from now on (load_mode 'constant')."""
        mode = self.params.load_mode
        if mode != 'constant':
            used = ', '.join(LOADS_BY_NAME[mode].parameters)
            raise ValueError(f'set_load_torque applies to load_mode constant; this plant\'s '
                             f'load_mode is {mode!r} (it reads {used})')
        self._state.load_torque[0] = SPECS_BY_NAME['load_torque'].check(
            torque, f'load torque at t={self.t:.9f} s')

    def advance(self, t_max: float) -> Measurement:
        """Integrate to the next Hall edge (if enabled), control tick or t_max.

        t_max may equal the present time (a zero-length advance), not precede it.
        """
        t_now = self._clock[0]
        if not t_now <= t_max < math.inf:          # NaN, +-inf and the past fail here
            if not math.isfinite(t_max):
                raise ValueError(f't_max must be finite, got {t_max!r}')
            raise ValueError(f't_max={t_max!r} s is before the plant time t={t_now!r} s: '
                             'time does not go back')
        t_stop = float(t_max)
        tick_time = None
        if self._tick:
            while self._next_tick_index * self._tick <= t_now:
                self._next_tick_index += 1
            tick_time = self._next_tick_index * self._tick
            t_stop = min(t_stop, tick_time)
        status = self._advance(self._held, t_stop)
        while status != STATUS_T_STOP and status != STATUS_HALL_EDGE:
            # A buffer to grow (then on from where it stopped), or the run cannot go on.
            if status == eng.STATUS_SAMPLES_FULL:
                self._out = self._out._replace(samples=_grown(self._out.samples))
                self._bind_engine()
            elif status == eng.STATUS_EDGES_FULL:
                self._out = self._out._replace(edges=_grown(self._out.edges))
                self._bind_engine()
            elif status == eng.STATUS_STUCK:
                raise PlantError(f'conduction modes did not settle at t={self.t:.9f} s '
                                 f'(currents {self._state.y[:3]}, modes {self._state.modes})')
            else:
                raise self._overspeed_error()
            status = self._advance(self._held, t_stop)
        if status == STATUS_HALL_EDGE:
            reason = 'hall_edge'
        elif tick_time is not None and self._clock[0] >= tick_time:
            reason = 'control_tick'
            self._next_tick_index += 1
        else:
            reason = 't_max'
        return self._measurement_from(self._row.tolist(), reason)

    def _overspeed_error(self) -> OverspeedError:
        p = self.params
        load = {'constant': f'constant {p.load_torque:g} N*m',
                'step': f'step {p.load_torque:g} -> {p.load_step_torque:g} N*m',
                'fan': f'fan k = {p.fan_coefficient:g} N*m*s^2/rad^2'}.get(p.load_mode,
                                                                          p.load_mode)
        if p.load_mode == 'constant':
            load = f'constant {self._state.load_torque[0]:g} N*m'
        return OverspeedError(
            f'over-speed at t={self.t:.9f} s: omega_m = {self._state.y[eng.Y_W]:.1f} rad/s, '
            f'beyond max_speed {self._model.max_speed:g} rad/s (no-load speed Ud/(2 ke) = '
            f'{no_load_speed(p):g} rad/s); the load ({load}) likely exceeds what the drive '
            'can hold and is driving the motor')

    def _measurement_from(self, row: list[float], reason: str) -> Measurement:
        theta = row[S_TH]
        return _new_measurement(Measurement, (
            row[S_T], reason, int(row[S_CODE]), row[S_IA], row[S_IB], row[S_IC], row[S_W],
            theta, theta / self._pole_pairs, row[S_TE], self.fault))

    def run_until(self, t_end: float) -> Measurement:
        """Advance through every Hall edge and control tick to t_end, duties unchanged."""
        m = self.advance(t_end)
        while self.t < t_end:
            m = self.advance(t_end)
        return m

    def measurement(self, reason: str = 't_max') -> Measurement:
        """The state now, as advance() reports it.

        The engine computes it with the code of every sample (neutral, terminal voltages,
        torque), after bringing the conduction modes in line with the duties, as a zero-length
        advance() would.
        """
        self._measure(self._held)
        return self._measurement_from(self._row.tolist(), reason)

    # -- outputs -------------------------------------------------------------------------
    def samples(self, clear: bool = False) -> dict[str, np.ndarray]:
        """Output samples so far, one array per column of SAMPLE_COLUMNS."""
        data = self._out.samples[:self._out.fill[eng.FILL_SAMPLES]]
        out = {name: data[:, j].copy() for j, name in enumerate(SAMPLE_COLUMNS)}
        out['hall_code'] = out['hall_code'].astype(np.int64)
        if clear:
            self._out.fill[eng.FILL_SAMPLES] = 0
        return out

    def drain_samples(self) -> np.ndarray:
        """The pending samples as one (n, len(SAMPLE_COLUMNS)) float64 array (a copy), and
        clear them: the cheap path for batching telemetry."""
        n = int(self._out.fill[eng.FILL_SAMPLES])
        data = self._out.samples[:n].copy()
        self._out.fill[eng.FILL_SAMPLES] = 0
        return data

    def clear_hall_edges(self) -> None:
        """Forget the Hall edges kept so far (a long run that does not read them: the node)."""
        self._out.fill[eng.FILL_EDGES] = 0

    def hall_edges(self, clear: bool = False) -> dict[str, np.ndarray]:
        """Every Hall edge so far with its exact time: t, sensor (0..5), level, code, theta_e."""
        data = self._out.edges[:self._out.fill[eng.FILL_EDGES]]
        out = {name: data[:, j].copy() for j, name in enumerate(EDGE_COLUMNS)}
        for name in ('sensor', 'level', 'code'):
            out[name] = out[name].astype(np.int64)
        if clear:
            self._out.fill[eng.FILL_EDGES] = 0
        return out

    def energy(self) -> dict[str, float]:
        """Energies [J], as Python floats.

        Integrals since t = 0: 'input' (from the DC bus, negative when regenerating),
        'copper' (phase resistances), 'switch' (on-resistances), 'diode' (forward drops),
        'mechanical' (electromagnetic torque times speed), 'friction' and 'load' (the load
        torque times speed). Stored now: 'magnetic' (L/2 sum i_k^2; with saturation
        saturation.py's W) and 'kinetic' (J/2 w^2).
        'cogging': the cogging potential's change since t = 0 (mechanics.py; 0 without).
        They balance as
            input = copper + switch + diode + mechanical + magnetic
            mechanical = friction + load + kinetic - kinetic(t = 0) + cogging
        (the currents start at zero, so the magnetic energy is its change since t = 0).
        'friction' includes the Coulomb friction.
        The DC bus (bus.py): 'source' (integral of the source EMF times its current),
        'source_resistance' (its loss) and, stored now, 'capacitor' (C/2 (v^2 - v(0)^2), the
        change since t = 0); 'input' is drawn from the capacitor node, so
            source = source_resistance + capacitor + input
        With the ideal bus: source = input, the other two 0.
        """
        y = self._state.y.tolist()
        currents = y[eng.Y_IA:eng.Y_IA + 3]
        return {
            'input': y[eng.Y_E_IN], 'copper': y[eng.Y_E_CU], 'switch': y[eng.Y_E_SW],
            'diode': y[eng.Y_E_DIODE], 'mechanical': y[eng.Y_E_MECH],
            'friction': y[eng.Y_E_FRIC], 'load': y[eng.Y_E_LOAD],
            'magnetic': magnetic_energy(self.params.inductance,
                                        self.params.saturation_current, currents),
            'kinetic': 0.5 * self.params.inertia * y[eng.Y_W] ** 2,
            'cogging': (cogging_potential(self.params, y[eng.Y_TH] / self.params.pole_pairs)
                        - self._cogging_start) if self._model.cogging else 0.0,
            **self._bus_energy(y),
        }

    def _bus_energy(self, y: list[float]) -> dict[str, float]:
        if not self._model.bus_dynamic:
            return {'source': y[eng.Y_E_IN], 'source_resistance': 0.0, 'capacitor': 0.0}
        v0 = self.params.bus_voltage
        return {'source': y[eng.Y_E_SOURCE], 'source_resistance': y[eng.Y_E_RSOURCE],
                'capacitor': 0.5 * self.params.bus_capacitance
                * (y[eng.Y_VBUS] - v0) * (y[eng.Y_VBUS] + v0)}


def _grown(buffer: np.ndarray) -> np.ndarray:
    bigger = np.zeros((2 * buffer.shape[0], buffer.shape[1]))
    bigger[:buffer.shape[0]] = buffer
    return bigger
