"""Rotor mechanics beyond viscous friction: Coulomb friction with stiction, and cogging.

Both act in the engine's speed equation
    J dw/dt = Te + Tcog(theta_m) - B w - Tc sgn(w) - TL          (sliding)
    dw/dt = 0, w = 0                                              (stuck)
and both are off with their torques at 0 (the defaults): the engine then takes the ideal
plant's code path, bit for bit.

Coulomb friction with stiction (coulomb_torque Tc, breakaway_torque Tb >= Tc):
- The rotor is in one of three mechanical modes (engine MECH_*): sliding forward, sliding
  backward, stuck. While sliding, the friction is -Tc in the direction of the mode, a smooth
  right-hand side; the mode does not follow sgn(w) inside a step, so nothing switches there.
- Sticking is a located event: sliding, the speed reaches zero (g = -direction * w). There the
  speed is set to exactly 0 and the net standstill torque Tnet = Te + Tcog - TL is compared
  with Tb: abs(Tnet) <= Tb sticks, otherwise the rotor slides on in the direction of Tnet
  (a reversal, e.g. an active load larger than Tb).
- Breakaway is a located event: stuck, abs(Tnet) reaches Tb (g = abs(Tnet) - Tb > 0); the
  rotor then slides in the direction of Tnet, accelerating at (abs(Tnet) - Tc) / J > 0.
- So at zero speed nothing chatters: stuck, the speed is a constant 0 and the angle holds;
  exactly at Tb the rotor still holds (the event needs g > 0).
- Assumptions: one static and one kinetic level (no Stribeck curve, no pre-sliding
  displacement, no dependence on load or temperature); viscous friction B stays as before.
  In fixed_speed load mode the speed is imposed and the friction plays no part.
- Energy: the friction integral ('friction' in Plant.energy()) includes Tc * abs(w).

Cogging (cogging_torque a1, cogging_harmonics a2..a4, slots, cogging_angle_deg theta0):
- Tcog(theta_m) = sum_h a_h sin(h n (theta_m - theta0)), h = 1..4, n = lcm(slots, 2p): the
  number of cogging periods per mechanical revolution, where a slot edge and a magnet edge
  line up again.
- It is the derivative of a potential, Tcog = -dU/dtheta_m with
  U(theta_m) = sum_h a_h / (h n) cos(h n (theta_m - theta0)), so it does no net work over any
  whole cogging period, and its mean over a revolution is 0. Plant.energy()['cogging'] is
  U(theta_m) - U(theta_m at t = 0): the mechanical balance reads
      mechanical = friction + load + kinetic - kinetic(t = 0) + cogging.
- With a1 > 0 alone the stable detents are at theta_m = theta0 + (2j + 1) pi / n.
- It is part of the 'torque' output column (and Measurement.torque): the air-gap torque on the
  rotor, electromagnetic plus cogging; 'mechanical' in Plant.energy() stays the
  electromagnetic part (the electrical-to-mechanical conversion).
- Assumptions: the cogging does not depend on the current (no load-dependent cogging, no
  saturation of the teeth), nor on the temperature.
"""

from __future__ import annotations

import math

MAX_COGGING_HARMONIC = 4


def cogging_order(slots: int, pole_pairs: int) -> int:
    """Cogging periods per mechanical revolution: lcm(slots, 2p)."""
    return math.lcm(int(slots), 2 * int(pole_pairs))


def cogging_amplitudes(params) -> tuple[float, float, float, float]:
    """a1..a4 [N*m]: the fundamental, then the harmonics."""
    a2, a3, a4 = params.cogging_harmonics
    return (float(params.cogging_torque), float(a2), float(a3), float(a4))


def cogging_torque_at(params, theta_m: float) -> float:
    """Cogging torque [N*m] at mechanical angle theta_m [rad] (the engine's formula)."""
    n = cogging_order(params.slots, params.pole_pairs)
    x = n * (theta_m - math.radians(params.cogging_angle_deg))
    return sum(a * math.sin(h * x) for h, a in enumerate(cogging_amplitudes(params), 1))


def cogging_potential(params, theta_m: float) -> float:
    """U(theta_m) [J] with cogging torque = -dU/dtheta_m."""
    n = cogging_order(params.slots, params.pole_pairs)
    x = n * (theta_m - math.radians(params.cogging_angle_deg))
    return sum(a / (h * n) * math.cos(h * x)
               for h, a in enumerate(cogging_amplitudes(params), 1))
