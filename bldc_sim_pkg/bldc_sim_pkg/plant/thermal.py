"""Winding temperature: a lumped thermal model, and the resistance and back-EMF constant with it.

    C_th dT/dt = P_cu - (T - T_amb) / R_th,      P_cu = R(T) * sum_k i_k^2
    R(T)  = R  * (1 + alpha * (T - T_ref))       (copper: alpha = 0.00393 /K)
    ke(T) = ke * (1 + beta  * (T - T_ref))       (magnet remanence: NdFeB beta ~ -0.0012 /K)

- One thermal node: winding and magnets share the temperature T (a lumped motor; a real
  rotor lags the winding by its own time constant). Heated by the copper loss only (no iron
  loss, no friction heat). To ambient through R_th, the heat capacity C_th of the whole node.
- thermal_resistance = 0 (the default) means no thermal dynamics: T stays at
  initial_temperature. With the coefficients at 0 (the defaults) R and ke are exactly the
  parameters, bit for bit, at any temperature.
- T is the sample column 'temperature' [degC] and Plant.temperature.
- Time constant R_th * C_th: minutes for a motor of this size (R_th ~ 1 K/W, C_th ~ 500 J/K:
  ~8 min), far longer than a run; to study a hot motor set initial_temperature (e.g. 100 degC)
  with R_th = 0, or shrink C_th to compress the time scale.
"""

from __future__ import annotations


def resistance_at(params, temperature: float) -> float:
    return params.resistance * (1.0 + params.temp_coeff_resistance
                                * (temperature - params.reference_temperature))


def ke_at(params, temperature: float) -> float:
    return params.ke * (1.0 + params.temp_coeff_ke * (temperature - params.reference_temperature))
