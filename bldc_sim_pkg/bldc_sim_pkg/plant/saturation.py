"""Inductance saturation: each phase's inductance L - M falls with its own current.

Formulation: incremental inductance, the phase currents stay the states.
    L_d(i) = dpsi/di = L0 / (1 + (i/Isat)^2)         (L0: inductance, Isat: saturation_current)
    psi(i) = L0 Isat atan(i/Isat)                    (flux linkage of the winding's own current)
    W(i)   = integral of i dpsi = (L0 Isat^2 / 2) ln(1 + (i/Isat)^2)      (magnetic energy)
    v_k - v_n = R i_k + L_d(i_k) di_k/dt + e_k
so di_k/dt = (v_k - e_k - R_k i_k - v_n) / L_d(i_k), R_k including the switch in series.
Kirchhoff (the conducting currents' derivatives sum to zero) then weights the neutral voltage:
    v_n = sum_k w_k (v_k - e_k - R_k i_k) / sum_k w_k,    w_k = L0 / L_d(i_k) = 1 + (i_k/Isat)^2
over the conducting legs; with equal weights (saturation off, or equal |i_k|) it is the mean.
A floating leg's terminal voltage e_k + v_n takes the same v_n.

- Energy: sum_k (v_k - v_n) i_k = copper + sum_k e_k i_k + dW/dt with W = sum_k W(i_k), so the
  balance input = copper + switch + diode + mechanical + magnetic closes with W in place of
  L0/2 sum i_k^2 (its limit for Isat -> inf).
- Torque stays Te = ke sum(f_k i_k): the permanent magnets' flux linkage and the back-EMF
  shape do not depend on the current (no armature reaction on the magnet flux, no
  cross-saturation between the d and q paths, no reluctance torque).
- Each phase saturates on its own current: the mutual part is folded into L - M and does not
  depend on the other phases' currents. Symmetric in i, no hysteresis, no iron loss, no eddy
  currents (the flux follows the current at once).
- The RK4 step follows the time constant: at most max_step L_d(i_peak) / L0, i_peak the
  largest phase current at the step's start.
- saturation_current = 0 (the default) means no saturation: the engine's saturation branches
  are not taken and the linear plant runs as before, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


def magnetic_energy(inductance: float, saturation_current: float,
                    currents: Iterable[float]) -> float:
    """W = sum_k W(i_k) [J]: L0/2 sum i_k^2 with saturation_current = 0."""
    if saturation_current == 0.0:
        return 0.5 * inductance * sum(i * i for i in currents)
    scale = 0.5 * inductance * saturation_current ** 2
    return scale * sum(math.log1p((i / saturation_current) ** 2) for i in currents)
