"""The DC bus: a source EMF behind an internal resistance, feeding a bus capacitor.

    C dv/dt = i_s - i_bus,        i_s = (E - v) / R_s     (E: bus_voltage, v: the capacitor)
    diode_source:                 i_s = max(0, (E - v) / R_s)  (an ideal diode, no drop)

- bus_model 'ideal' (the default): the bus is stiff at bus_voltage, exactly today's plant (v is
  not a state; the engine takes the precomputed leg voltages). 'source': E behind R_s and the
  capacitor C, a source that can sink (a battery, a four-quadrant supply). 'diode_source': the
  same source behind an ideal diode (a bench supply that cannot sink): while regenerating,
  the diode blocks and the returned energy charges C, so the bus pumps up.
- The bridge draws i_bus from the capacitor node (the same current the 'input' energy is
  integrated with): through each high switch while it is on, through the high diode while its
  leg is off and the current flows out of the phase; duty-weighted in averaged PWM. The leg
  voltages use v, so the bus sag and ripple reach the motor.
- The diode's conduction is a located event (v reaching E, either way), so its current kink
  lands on a step boundary; there is no smoothing and no chatter.
- overvoltage_limit > 0: when v reaches it (a located event) the bridge trips off: every
  switch off and latched (the freewheeling diodes still conduct), whatever the caller or the
  gate table commands, until Plant.clear_fault(). Plant.fault and Measurement.fault read
  'overvoltage' while tripped ('' otherwise): the run goes on, so a ROS node reports it (on
  /diagnostics) instead of dying.
- v starts at E (the capacitor charged, no current). Sample columns 'bus_voltage' (v) and
  'source_current' (i_s; with the ideal bus the bridge's current, which the stiff source
  supplies).
- Energy (Plant.energy()): 'source' = integral of E i_s, 'source_resistance' = integral of
  R_s i_s^2, 'capacitor' = C/2 (v^2 - v(0)^2); source = source_resistance + capacitor + input.
  With the ideal bus: source = input, the other two 0.
- Step: the capacitor and R_s form a time constant R_s C (100-300 us for a battery and a few
  mF), stiff for RK4 beyond 2.8 R_s C; with a dynamic bus the longest step is at most
  BUS_STEP_PER_TIME_CONSTANT * R_s C (a local error ~1e-4 on the fast mode, which the steady
  bus hardly excites; tests/plant/test_bus.py checks the halved step agrees).
- Not modelled: the capacitor's ESR and ESL, the source's inductance (the leads), a diode
  drop, a source current limit (a bench supply's CC mode), a brake chopper.
"""

from __future__ import annotations

BUS_MODELS = ('ideal', 'source', 'diode_source')
BUS_STEP_PER_TIME_CONSTANT = 0.5

