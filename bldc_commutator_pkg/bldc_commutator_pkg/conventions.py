"""What the plant and a controller agree on, written once: switch numbering and Hall sensors.

It lives in the commutator package because that package is the light one (numpy only, no
numba, no ROS): bldc_sim_pkg depends on it, never the reverse, so a commutator starts fast on
any host. Nothing else crosses between bldc_sim_pkg and bldc_commutator_pkg but a duty vector
(six floats in [0, 1] in the SWITCHES order) and a Hall code (an integer, HALL_NAMES[0] in the
most significant bit: HA HB HC, then HA' HB' HC' with six sensors).
"""

# Duty-vector order Q1..Q6, the paper's numbering: (name, phase leg, side).
SWITCHES = (
    ('Q1', 'A', 'high'),
    ('Q2', 'C', 'low'),
    ('Q3', 'B', 'high'),
    ('Q4', 'A', 'low'),
    ('Q5', 'C', 'high'),
    ('Q6', 'B', 'low'),
)
PHASES = ('A', 'B', 'C')

HALL_NAMES = ('HA', 'HB', 'HC', "HA'", "HB'", "HC'")
# Nominal rising edges [deg electrical]: HA where phase A's 120-degree flat top begins (so the
# edges of HA HB HC fall on the 6-state commutation instants), HB and HC 120 and 240 deg later,
# HA' HB' HC' 30 deg after HA HB HC. Each output is 1 for the 180 deg after its rising edge.
NOMINAL_RISING_DEG = (30.0, 150.0, 270.0, 60.0, 180.0, 300.0)

HALL_COUNTS = (3, 6)        # sensors fitted / commutation modes: 6-state or 12-state


def hall_bit(sensor: int, hall_count: int) -> int:
    """The bit of `sensor` (0 = HA) in a code of `hall_count` sensors (HA most significant)."""
    return 1 << (hall_count - 1 - sensor)


def switch_label(index: int) -> str:
    """'Q1 (A+)' for duty-vector index 0: the switch and its phase and side."""
    name, phase, side = SWITCHES[index]
    return f'{name} ({phase}{"+" if side == "high" else "-"})'


# PWM schemes: which switch of a conducting pair chops.
PWM_SCHEMES = ('h_pwm_l_on', 'h_on_l_pwm', 'both_pwm')
