"""The integration kernel: RK4 between topology events, each event located in time.

State between events is smooth (the circuit topology, the PWM switch states and the back-EMF
segment are fixed), so a fixed-step RK4 is accurate there; every topology change is an event:
- time events, landed on exactly: PWM edges, the load step, the caller's stop;
- state events, located by root finding on the step length: a diode current reaching zero, a
  floating phase's terminal voltage reaching a rail, the rotor angle reaching a back-EMF
  breakpoint or a Hall edge.
After each event the leg conduction modes are resolved afresh, so a floating phase carries
exactly zero current and nothing chatters at current zero. Output samples fall inside steps
and are interpolated (cubic Hermite), so the step is not tied to the sample rate.

Plain loops compiled with numba: the plant takes ~6k steps and ~20k samples per simulated
second averaged, ~50k steps with a 20 kHz carrier, which an interpreted loop could not afford
(see tests/benchmarks/bench_plant.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Scalar parameters, packed into one float64 array prm.
P_R, P_L, P_KE, P_POLES, P_J, P_B, P_UD, P_VF, P_RON = 0, 1, 2, 3, 4, 5, 6, 7, 8
P_SINUS, P_LOAD_MODE, P_TL, P_TL2, P_T_STEP, P_KFAN = 9, 10, 11, 12, 13, 14
P_SWITCHING, P_CARRIER_T, P_SAMPLE_DT, P_MAX_STEP, P_EVENT_TOL, P_STOP_ON_HALL = (
    15, 16, 17, 18, 19, 20)
P_N_HALLS = 21
P_GATE_TABLE = 22   # 1: at every Hall edge the duties come from the gate table
P_INV_L, P_INV_J = 23, 24
# Kept by the engine itself: the load torque in force, the present segment's angle bounds.
P_TL_NOW, P_TH_LO, P_TH_HI = 25, 26, 27
N_P = 28

LOAD_CONSTANT, LOAD_STEP, LOAD_FAN, LOAD_FIXED_SPEED = 0, 1, 2, 3

# Continuous state y: phase currents, speed, electrical angle (unwrapped), energy integrals.
Y_IA, Y_W, Y_TH = 0, 3, 4
Y_E_IN, Y_E_CU, Y_E_SW, Y_E_DIODE, Y_E_MECH, Y_E_FRIC, Y_E_LOAD = 5, 6, 7, 8, 9, 10, 11
N_Y = 12

# Discrete state iv: back-EMF/Hall segment index (unbounded), conduction mode of each leg,
# index of the next output sample.
I_SEG, I_MODE, I_NEXT_SAMPLE, I_SEG_J = 0, 1, 4, 5   # I_SEG_J: I_SEG mod segment count
N_I = 6
MODE_FLOAT, MODE_LOW, MODE_HIGH = 0, 1, -1   # LOW: v = v_low (i >= 0); HIGH: v = v_high (i <= 0)

# Output sample columns.
S_T, S_IA, S_VA, S_VN, S_TE, S_W, S_TH, S_CODE = 0, 1, 4, 7, 8, 9, 10, 11
N_S = 12
# Hall edge columns.
H_T, H_SENSOR, H_LEVEL, H_CODE, H_TH = 0, 1, 2, 3, 4
N_H = 5

# Return status of advance().
ST_TIME, ST_HALL, ST_SAMPLES_FULL, ST_EDGES_FULL, ST_STUCK = 0, 1, 2, 3, 4
MAX_ZERO_LENGTH_EVENTS = 64

# Leg electrical description for the current interval (rows of the array `leg`).
L_VLO, L_VHI, L_RADD, L_OFF, L_DHIGH, L_PINNED = 0, 1, 2, 3, 4, 5
N_LEG = 6

EV_ZERO, EV_FLOAT_LO, EV_FLOAT_HI, EV_TH_UP, EV_TH_DOWN = 0, 3, 6, 9, 10
N_EV = 11
TWO_PI = 2.0 * math.pi

# error_model='numpy': no per-division zero checks (they doubled the step cost); parameter
# validation already excludes every zero divisor.
jit = njit(cache=True, error_model='numpy')


@jit
def seg_base(seg, seg_angle):
    m = seg_angle.shape[0]
    turns = seg // m
    return seg_angle[seg - turns * m] + TWO_PI * turns


@jit
def enter_segment(iv, prm, seg_angle):
    """Cache the present segment's table row and angle bounds (saves divisions per step)."""
    seg = iv[I_SEG]
    iv[I_SEG_J] = seg % seg_angle.shape[0]
    prm[P_TH_LO] = seg_base(seg, seg_angle)
    prm[P_TH_HI] = seg_base(seg + 1, seg_angle)


@jit
def shape_f(y, iv, prm, seg_angle, seg_f0, seg_slope, f):
    """Back-EMF shape of the three phases at the state's angle."""
    th = y[Y_TH]
    if prm[P_SINUS] > 0.5:
        for k in range(3):
            f[k] = math.sin(th - k * TWO_PI / 3.0)
    else:
        j = iv[I_SEG_J]
        d = th - prm[P_TH_LO]
        for k in range(3):
            f[k] = seg_f0[j, k] + seg_slope[j, k] * d


@jit
def neutral(y, iv, prm, leg, e):
    """Neutral-point voltage for the present conduction modes (see the module docs)."""
    n = 0
    acc = 0.0
    for k in range(3):
        mode = iv[I_MODE + k]
        if mode != MODE_FLOAT:
            v = leg[L_VLO, k] if mode == MODE_LOW else leg[L_VHI, k]
            acc += v - e[k] - (prm[P_R] + leg[L_RADD, k]) * y[Y_IA + k]
            n += 1
    if n > 0:
        return acc / n
    # No conducting leg: any neutral voltage that keeps every floating terminal between its
    # rails is consistent; take the middle of that interval (it is empty only at an event).
    lo = -1e300
    hi = 1e300
    for k in range(3):
        lo = max(lo, leg[L_VLO, k] - e[k])
        hi = min(hi, leg[L_VHI, k] - e[k])
    return 0.5 * (lo + hi)


@jit
def load_torque(t, w, prm):
    mode = int(prm[P_LOAD_MODE])
    if mode == LOAD_FAN:
        return prm[P_KFAN] * w * abs(w)
    if mode == LOAD_FIXED_SPEED:
        return 0.0
    return prm[P_TL_NOW]


@jit
def deriv(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, dy, f, e):
    shape_f(y, iv, prm, seg_angle, seg_f0, seg_slope, f)
    w = y[Y_W]
    for k in range(3):
        e[k] = prm[P_KE] * w * f[k]
    n_conducting = 0
    for k in range(3):
        if iv[I_MODE + k] != MODE_FLOAT:
            n_conducting += 1
    vn = neutral(y, iv, prm, leg, e)
    torque = 0.0
    p_in = 0.0
    p_cu = 0.0
    p_sw = 0.0
    p_diode = 0.0
    for k in range(3):
        i = y[Y_IA + k]
        mode = iv[I_MODE + k]
        torque += prm[P_KE] * f[k] * i
        if mode == MODE_FLOAT or n_conducting < 2:
            dy[Y_IA + k] = 0.0
            continue
        v = leg[L_VLO, k] if mode == MODE_LOW else leg[L_VHI, k]
        dy[Y_IA + k] = (v - e[k] - (prm[P_R] + leg[L_RADD, k]) * i - vn) * prm[P_INV_L]
        # Bus current: through the high switch while it is on, through the high diode while
        # the leg is off and the current flows out of the phase.
        upper = leg[L_DHIGH, k] + (leg[L_OFF, k] if mode == MODE_HIGH else 0.0)
        p_in += prm[P_UD] * upper * i
        p_cu += prm[P_R] * i * i
        p_sw += leg[L_RADD, k] * i * i
        p_diode += prm[P_VF] * leg[L_OFF, k] * abs(i)
    tl = load_torque(t, w, prm)
    if int(prm[P_LOAD_MODE]) == LOAD_FIXED_SPEED:
        dy[Y_W] = 0.0
    else:
        dy[Y_W] = (torque - prm[P_B] * w - tl) * prm[P_INV_J]
    dy[Y_TH] = prm[P_POLES] * w
    dy[Y_E_IN] = p_in
    dy[Y_E_CU] = p_cu
    dy[Y_E_SW] = p_sw
    dy[Y_E_DIODE] = p_diode
    dy[Y_E_MECH] = torque * w
    dy[Y_E_FRIC] = prm[P_B] * w * w
    dy[Y_E_LOAD] = tl * w
    return torque


@jit
def rk4(t, y, h, iv, prm, leg, seg_angle, seg_f0, seg_slope, out, stages, yt, dy, f, e):
    """One classical Runge-Kutta step of length h. Scratch: stages (4, N_Y), yt and dy (N_Y,).

    One call site for deriv, so that LLVM inlines it.
    """
    for n in range(N_Y):
        yt[n] = y[n]
    for stage in range(4):
        ts = t + (0.0 if stage == 0 else (h if stage == 3 else 0.5 * h))
        deriv(ts, yt, iv, prm, leg, seg_angle, seg_f0, seg_slope, dy, f, e)
        c = h if stage == 2 else 0.5 * h
        for n in range(N_Y):
            stages[stage, n] = dy[n]
            yt[n] = y[n] + c * dy[n]
    for n in range(N_Y):
        out[n] = y[n] + h / 6.0 * (stages[0, n] + 2.0 * stages[1, n] + 2.0 * stages[2, n]
                               + stages[3, n])
    enforce_kirchhoff(out, iv)


@jit
def enforce_kirchhoff(y, iv):
    """The conducting currents sum to zero and floating ones are zero: remove any residue
    (rounding, or a current pinned to zero at the located instant)."""
    n_c = 0
    s = 0.0
    for k in range(3):
        if iv[I_MODE + k] != MODE_FLOAT:
            n_c += 1
            s += y[Y_IA + k]
    for k in range(3):
        if iv[I_MODE + k] != MODE_FLOAT:
            y[Y_IA + k] -= s / n_c
        else:
            y[Y_IA + k] = 0.0


@jit
def events(y, iv, prm, leg, seg_angle, seg_f0, seg_slope, g, f, e):
    """Event functions: an event has happened where g > 0."""
    shape_f(y, iv, prm, seg_angle, seg_f0, seg_slope, f)
    for k in range(3):
        e[k] = prm[P_KE] * y[Y_W] * f[k]
    vn = neutral(y, iv, prm, leg, e)
    for k in range(3):
        g[EV_ZERO + k] = -1.0
        g[EV_FLOAT_LO + k] = -1.0
        g[EV_FLOAT_HI + k] = -1.0
        mode = iv[I_MODE + k]
        if mode == MODE_FLOAT:
            v_float = e[k] + vn
            g[EV_FLOAT_LO + k] = leg[L_VLO, k] - v_float
            g[EV_FLOAT_HI + k] = v_float - leg[L_VHI, k]
        elif leg[L_PINNED, k] < 0.5:
            g[EV_ZERO + k] = -mode * y[Y_IA + k]
    g[EV_TH_UP] = y[Y_TH] - prm[P_TH_HI]
    g[EV_TH_DOWN] = prm[P_TH_LO] - y[Y_TH]


@jit
def resolve_modes(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, f, e, dy):
    """Choose each leg's conduction mode consistently with its current and terminal voltage."""
    for k in range(3):
        if leg[L_PINNED, k] > 0.5:
            iv[I_MODE + k] = MODE_LOW if y[Y_IA + k] >= 0.0 else MODE_HIGH
        elif iv[I_MODE + k] == MODE_FLOAT:
            y[Y_IA + k] = 0.0
        elif y[Y_IA + k] * iv[I_MODE + k] < 0.0:
            iv[I_MODE + k] = -iv[I_MODE + k]
    for _ in range(8):
        shape_f(y, iv, prm, seg_angle, seg_f0, seg_slope, f)
        for k in range(3):
            e[k] = prm[P_KE] * y[Y_W] * f[k]
        vn = neutral(y, iv, prm, leg, e)
        n_c = 0
        for k in range(3):
            if iv[I_MODE + k] != MODE_FLOAT:
                n_c += 1
        # The worst floating leg outside its rails starts to conduct.
        worst = -1
        worst_mode = MODE_FLOAT
        worst_v = 0.0
        for k in range(3):
            if iv[I_MODE + k] == MODE_FLOAT:
                v_float = e[k] + vn
                if leg[L_VLO, k] - v_float > worst_v:
                    worst, worst_mode, worst_v = k, MODE_LOW, leg[L_VLO, k] - v_float
                if v_float - leg[L_VHI, k] > worst_v:
                    worst, worst_mode, worst_v = k, MODE_HIGH, v_float - leg[L_VHI, k]
        if worst >= 0:
            iv[I_MODE + worst] = worst_mode
            if n_c == 0:
                # Nothing conducted: the rail-to-rail gap closed; the opposite extreme leg
                # conducts too (the other end of the same current path).
                other = -1
                other_v = -1e300
                for k in range(3):
                    if k != worst and iv[I_MODE + k] == MODE_FLOAT:
                        v_float = e[k] + vn
                        gap = (v_float - leg[L_VHI, k] if worst_mode == MODE_LOW
                               else leg[L_VLO, k] - v_float)
                        if gap > other_v:
                            other, other_v = k, gap
                if other >= 0:
                    iv[I_MODE + other] = -worst_mode
            continue
        # A leg held at zero current by a rail it does not push current through floats.
        changed = False
        if n_c >= 2:
            deriv(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, dy, f, e)
        for k in range(3):
            mode = iv[I_MODE + k]
            if mode == MODE_FLOAT or leg[L_PINNED, k] > 0.5 or y[Y_IA + k] != 0.0:
                continue
            if n_c < 2 or dy[Y_IA + k] * mode < 0.0:
                iv[I_MODE + k] = MODE_FLOAT
                changed = True
                break
        if not changed:
            return


@jit
def set_legs(prm, duty_high, duty_low, leg):
    """Averaged (or instantaneous 0/1) switch duties -> each leg's voltage description."""
    ud = prm[P_UD]
    vf = prm[P_VF]
    for k in range(3):
        dh = duty_high[k]
        dl = duty_low[k]
        off = max(0.0, 1.0 - dh - dl)
        leg[L_DHIGH, k] = dh
        leg[L_OFF, k] = off
        leg[L_RADD, k] = (dh + dl) * prm[P_RON]
        leg[L_VLO, k] = dh * ud - off * vf
        leg[L_VHI, k] = dh * ud + off * (ud + vf)
        leg[L_PINNED, k] = 1.0 if off <= 0.0 else 0.0


@jit
def apply_duties(t, y, iv, prm, duty, leg, win, dh, dl, switching, seg_angle, seg_f0, seg_slope,
                 f, e, dy):
    """New switch duties take effect now (switching PWM: from the next PWM edge search)."""
    if switching:
        pwm_windows(duty, win)
    else:
        for k in range(3):
            dh[k] = duty[k]
            dl[k] = duty[3 + k]
        set_legs(prm, dh, dl, leg)
        resolve_modes(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, f, e, dy)


@jit
def pwm_windows(duty, win):
    """On-window [start, end) of each switch within a carrier period, as period fractions.

    High switches (and low switches of a leg whose high switch is idle) are centred on the
    period middle, so switches that chop together do so in phase; a low switch that shares its
    leg with a chopping high switch is centred on the period boundary instead, so the two never
    overlap while their duties sum to at most 1. Leg k: high switch duty[k], low duty[3 + k].
    """
    for s in range(6):
        d = duty[s]
        leg_partner = duty[s - 3] if s >= 3 else 0.0
        if s >= 3 and leg_partner > 0.0 and d < 1.0:
            # Complement placement: on during [1 - d/2, 1) and [0, d/2).
            win[s, 0] = 1.0 - 0.5 * d
            win[s, 1] = 0.5 * d
        else:
            win[s, 0] = 0.5 * (1.0 - d)
            win[s, 1] = 0.5 * (1.0 + d)


@jit
def switch_on(win, s, d, x):
    """Is switch s on at period fraction x in [0, 1)?"""
    if d <= 0.0:
        return False
    if d >= 1.0:
        return True
    a = win[s, 0]
    b = win[s, 1]
    if a <= b:
        return a <= x < b
    return x >= a or x < b


@jit
def next_pwm_edge(t, prm, duty, win):
    period = prm[P_CARRIER_T]
    n = math.floor(t / period)
    x = t / period - n
    eps = 1e-9
    best = 2.0
    first = 2.0
    for s in range(6):
        d = duty[s]
        if d <= 0.0 or d >= 1.0:
            continue
        for c in range(2):
            edge = win[s, c]
            if edge >= 1.0:
                edge -= 1.0
            first = min(first, edge)
            if edge > x + eps:
                best = min(best, edge)
    if best < 2.0:
        return (n + best) * period
    if first < 2.0:
        return (n + 1.0 + first) * period
    return 1e300


@jit
def switch_states(t_mid, prm, duty, win, dh_out, dl_out):
    period = prm[P_CARRIER_T]
    x = t_mid / period - math.floor(t_mid / period)
    for k in range(3):
        dh_out[k] = 1.0 if switch_on(win, k, duty[k], x) else 0.0
        dl_out[k] = 1.0 if switch_on(win, 3 + k, duty[3 + k], x) else 0.0


@jit
def terminal_voltages(y, iv, prm, leg, e, vn, out):
    for k in range(3):
        mode = iv[I_MODE + k]
        if mode == MODE_FLOAT:
            out[k] = e[k] + vn
        else:
            v = leg[L_VLO, k] if mode == MODE_LOW else leg[L_VHI, k]
            out[k] = v - leg[L_RADD, k] * y[Y_IA + k]


@jit
def write_sample(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, seg_code, samples, n, f, e,
                 vt):
    shape_f(y, iv, prm, seg_angle, seg_f0, seg_slope, f)
    torque = 0.0
    for k in range(3):
        e[k] = prm[P_KE] * y[Y_W] * f[k]
        torque += prm[P_KE] * f[k] * y[Y_IA + k]
    vn = neutral(y, iv, prm, leg, e)
    terminal_voltages(y, iv, prm, leg, e, vn, vt)
    row = samples[n]
    row[S_T] = t
    for k in range(3):
        row[S_IA + k] = y[Y_IA + k]
        row[S_VA + k] = vt[k]
    row[S_VN] = vn
    row[S_TE] = torque
    row[S_W] = y[Y_W]
    row[S_TH] = y[Y_TH]
    row[S_CODE] = seg_code[iv[I_SEG_J]]


@jit
def emit_samples(t0, t1, y0, y1, k0, iv, prm, leg, seg_angle, seg_f0, seg_slope, seg_code,
                 samples, n_samples, f, e, vt, yi, dy):
    """Write the samples due in (t0, t1) by cubic Hermite interpolation of the step.

    The step holds no event, so one smooth solution spans it; with the derivatives at both
    ends the interpolant is as accurate as the RK4 step itself, and steps need not land on
    every output sample.
    """
    dt = prm[P_SAMPLE_DT]
    idx = iv[I_NEXT_SAMPLE]
    ts = idx * dt
    if ts >= t1:
        return n_samples
    deriv(t1, y1, iv, prm, leg, seg_angle, seg_f0, seg_slope, dy, f, e)
    h = t1 - t0
    while ts < t1:
        s = (ts - t0) / h
        s2 = s * s
        s3 = s2 * s
        h01 = 3.0 * s2 - 2.0 * s3             # h00 = 1 - h01: constants stay exact
        h10 = (s3 - 2.0 * s2 + s) * h
        h11 = (s3 - s2) * h
        for n in range(Y_TH + 1):
            yi[n] = y0[n] + h01 * (y1[n] - y0[n]) + h10 * k0[n] + h11 * dy[n]
        write_sample(ts, yi, iv, prm, leg, seg_angle, seg_f0, seg_slope, seg_code, samples,
                     n_samples, f, e, vt)
        n_samples += 1
        idx += 1
        ts = idx * dt
    iv[I_NEXT_SAMPLE] = idx
    return n_samples


@jit
def locate(t, y, h, g0, g1, q, iv, prm, leg, seg_angle, seg_f0, seg_slope, yr, stages, yt, dy,
           gs, f, e, counters):
    """Step length in (0, h] at which event q happens (Illinois), returned on the g >= 0 side."""
    a = 0.0
    b = h
    ga = min(g0[q], 0.0)
    gb = g1[q]
    side = 0
    for _ in range(100):
        # Done when the bracket is narrow, or when b (on the crossed side) is predicted to be
        # within the tolerance of the root.
        if b - a <= prm[P_EVENT_TOL] or gb * (b - a) <= prm[P_EVENT_TOL] * (gb - ga):
            break
        c = (a * gb - b * ga) / (gb - ga)
        if not (a < c < b):
            c = 0.5 * (a + b)
        counters[2] += 1
        rk4(t, y, c, iv, prm, leg, seg_angle, seg_f0, seg_slope, yr, stages, yt, dy, f, e)
        events(yr, iv, prm, leg, seg_angle, seg_f0, seg_slope, gs, f, e)
        gc = gs[q]
        if gc >= 0.0:                 # the root itself counts as crossed
            b, gb = c, gc
            if side == 1:
                ga *= 0.5
            side = 1
        else:
            a, ga = c, gc
            if side == -1:
                gb *= 0.5
            side = -1
    return b


@jit
def cross_boundary(t, y, iv, prm, up, seg_angle, seg_code, bound_mask, edges, n_edges):
    """Move to the neighbouring angle segment; record the Hall edges at the boundary."""
    m = seg_angle.shape[0]
    seg = iv[I_SEG]
    boundary = seg + 1 if up else seg
    y[Y_TH] = prm[P_TH_HI] if up else prm[P_TH_LO]
    iv[I_SEG] = seg + 1 if up else seg - 1
    enter_segment(iv, prm, seg_angle)
    mask = bound_mask[boundary % m]
    if mask == 0:
        return n_edges, False
    code = seg_code[iv[I_SEG_J]]
    n_sensors = int(prm[P_N_HALLS])
    for s in range(n_sensors):
        if mask & (1 << s):
            row = edges[n_edges]
            row[H_T] = t
            row[H_SENSOR] = s
            row[H_LEVEL] = (code >> (n_sensors - 1 - s)) & 1
            row[H_CODE] = code
            row[H_TH] = y[Y_TH]
            n_edges += 1
    return n_edges, True


@jit
def advance(clock, y, iv, prm, duty, t_stop, seg_angle, seg_f0, seg_slope, seg_code, bound_mask,
            samples, n_samples, edges, n_edges, counters, meas, gate_lut):
    """Integrate from clock[0] to t_stop, or to the first Hall edge if P_STOP_ON_HALL is set.

    Returns (status, n_samples, n_edges); meas receives the final state as one output sample
    row. counters: RK4 steps, events, root-finding steps. With prm[P_GATE_TABLE] set, duty is
    rewritten from gate_lut[Hall code] (engine order) at the start and at every Hall edge.
    """
    t = clock[0]
    leg = np.zeros((N_LEG, 3))
    win = np.zeros((6, 2))
    dh = np.zeros(3)
    dl = np.zeros(3)
    stages = np.zeros((4, N_Y))
    yt = np.zeros(N_Y)
    y1 = np.zeros(N_Y)
    yr = np.zeros(N_Y)
    g0 = np.zeros(N_EV)
    g1 = np.zeros(N_EV)
    gs = np.zeros(N_EV)
    f = np.zeros(3)
    e = np.zeros(3)
    vt = np.zeros(3)
    dy = np.zeros(N_Y)
    yi = np.zeros(N_Y)
    enter_segment(iv, prm, seg_angle)
    switching = prm[P_SWITCHING] > 0.5
    load_step = int(prm[P_LOAD_MODE]) == LOAD_STEP
    period = prm[P_CARRIER_T]
    gate_table = prm[P_GATE_TABLE] > 0.5
    if gate_table:
        duty[:] = gate_lut[seg_code[iv[I_SEG_J]]]
    apply_duties(t, y, iv, prm, duty, leg, win, dh, dl, switching, seg_angle, seg_f0,
                 seg_slope, f, e, dy)
    t_pwm = -1.0
    zero_length_events = 0
    status = ST_TIME
    while True:
        prm[P_TL_NOW] = prm[P_TL2] if load_step and t >= prm[P_T_STEP] else prm[P_TL]
        if switching and t_pwm <= t:
            t_pwm = next_pwm_edge(t, prm, duty, win)
            switch_states(t + 0.5 * min(t_pwm - t, period), prm, duty, win, dh, dl)
            set_legs(prm, dh, dl, leg)
            resolve_modes(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, f, e, dy)
        t_sample = iv[I_NEXT_SAMPLE] * prm[P_SAMPLE_DT]
        if t_sample <= t:
            if n_samples >= samples.shape[0]:
                status = ST_SAMPLES_FULL
                break
            write_sample(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, seg_code, samples,
                         n_samples, f, e, vt)
            n_samples += 1
            iv[I_NEXT_SAMPLE] += 1
            continue
        if t >= t_stop:
            break
        if n_edges + 6 > edges.shape[0]:
            status = ST_EDGES_FULL
            break
        t_next = t_stop
        if switching:
            t_next = min(t_next, t_pwm)
        if load_step and t < prm[P_T_STEP]:
            t_next = min(t_next, prm[P_T_STEP])
        h = min(prm[P_MAX_STEP], t_next - t)
        # Keep a step below ~10 deg electrical so it crosses at most one angle boundary.
        w_e = abs(y[Y_W]) * prm[P_POLES]
        if w_e * h > 0.17:
            h = 0.17 / w_e
        landed = t + h >= t_next
        if n_samples + int(h / prm[P_SAMPLE_DT]) + 2 > samples.shape[0]:
            status = ST_SAMPLES_FULL
            break
        events(y, iv, prm, leg, seg_angle, seg_f0, seg_slope, g0, f, e)
        ev = -1
        for q in range(N_EV):
            if g0[q] > 0.0:
                ev = q                 # already due (several events at one instant)
                break
        if ev >= 0:
            zero_length_events += 1
            if zero_length_events > MAX_ZERO_LENGTH_EVENTS:
                status = ST_STUCK
                break
        else:
            zero_length_events = 0
            rk4(t, y, h, iv, prm, leg, seg_angle, seg_f0, seg_slope, y1, stages, yt, dy, f, e)
            counters[0] += 1
            events(y1, iv, prm, leg, seg_angle, seg_f0, seg_slope, g1, f, e)
            h_ev = h
            for q in range(N_EV):
                if g1[q] > 0.0:
                    hq = locate(t, y, h, g0, g1, q, iv, prm, leg, seg_angle, seg_f0, seg_slope,
                                yr, stages, yt, dy, gs, f, e, counters)
                    if ev < 0 or hq < h_ev:
                        ev = q
                        h_ev = hq
            t_new = t_next if landed else t + h
            if ev >= 0:
                rk4(t, y, h_ev, iv, prm, leg, seg_angle, seg_f0, seg_slope, y1, stages, yt, dy,
                    f, e)
                t_new = t + h_ev
            n_samples = emit_samples(t, t_new, y, y1, stages[0], iv, prm, leg, seg_angle,
                                     seg_f0, seg_slope, seg_code, samples, n_samples, f, e, vt,
                                     yi, dy)
            y[:] = y1
            t = t_new
            if ev < 0:
                continue
        counters[1] += 1
        if ev < EV_FLOAT_LO:
            # A diode current reached zero: pin it there; the leg floats unless its terminal
            # voltage says otherwise (resolve_modes).
            iv[I_MODE + ev - EV_ZERO] = MODE_FLOAT
            enforce_kirchhoff(y, iv)
        elif ev >= EV_TH_UP:
            n_edges, is_hall = cross_boundary(t, y, iv, prm, ev == EV_TH_UP, seg_angle, seg_code,
                                              bound_mask, edges, n_edges)
            if is_hall and gate_table:
                duty[:] = gate_lut[seg_code[iv[I_SEG_J]]]
                apply_duties(t, y, iv, prm, duty, leg, win, dh, dl, switching, seg_angle, seg_f0,
                             seg_slope, f, e, dy)
                t_pwm = -1.0
            if is_hall and prm[P_STOP_ON_HALL] > 0.5:
                status = ST_HALL
        # A floating leg that reached a rail starts conducting here.
        resolve_modes(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, f, e, dy)
        if status != ST_TIME:
            break
    clock[0] = t
    write_sample(t, y, iv, prm, leg, seg_angle, seg_f0, seg_slope, seg_code, meas, 0, f, e, vt)
    return status, n_samples, n_edges
