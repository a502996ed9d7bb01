"""The equivalence check: the base driven at a constant cmd_vel for 10 s of sim time, straight
and turning in place, ends where the base's kinematics put it (within 1 %), with the drive's
own torque ripple in joint_states' effort; and loaded to the motor's rated point (uphill), the
ripple is the size the drive's docs give (docs/README: 0.867 N*m p-p, 6 Halls)."""

import math

import numpy as np
import pytest

from bldc_sim_pkg.analysis.metrics import per_period_peak_to_peak
from bldc_sim_pkg.base import GRAVITY, BaseParams, BaseRun, RunOptions, default_drive
from bldc_sim_pkg.plant import SAMPLE_COLUMNS

pytestmark = pytest.mark.slow          # seconds of CPU per test: make test only

SECONDS = 10.0
CMD_PERIOD = 0.1
COLUMNS = [SAMPLE_COLUMNS.index(n) for n in ('t', 'torque', 'theta_e')]
DOCS_RATED_PP = 0.867            # N*m, 6-Hall per-period p-p at the rated point (README)


class JointStates:
    def __init__(self):
        self.rows = []

    def joint_states(self, state):
        self.rows.append((state.t, *(w.effort for w in state.wheels)))

    def odom(self, state):
        pass

    def status(self):
        pass

    def log(self, level, text):
        pass


def constant_run(base, v, w, seconds, keep_from):
    """The base at cmd_vel (v, w) sent every 0.1 s for `seconds`; joint_states at 1 kHz
    (every chunk) and the 20 kHz torque samples from `keep_from` on."""
    kept = [[], []]

    def keep(wheel, rows):
        if rows[-1, 0] >= keep_from:
            kept[wheel].append(rows[:, COLUMNS])
    out = JointStates()
    run = BaseRun(default_drive(), default_drive(), base, outputs=out, sample_sink=keep,
                  options=RunOptions(rate=0.0, joint_states_rate=1000.0))
    k = 0
    while run.t < seconds - 1e-9:
        assert run.command(v, w) is None
        k += 1
        run.run_until(min(seconds, CMD_PERIOD * k))
    joints = np.asarray(out.rows)
    return run, joints[joints[:, 0] >= keep_from], [np.vstack(s) for s in kept]


def ripple(joints, samples, gear):
    """Per wheel: joint_states' effort p-p at the motor, and the drive's per-period p-p
    (median, worst) from the 20 kHz samples."""
    figures = []
    for wheel, s in enumerate(samples):
        pp = per_period_peak_to_peak(s[:, 0], s[:, 1], s[:, 2])
        effort = joints[:, 1 + wheel] / gear
        figures.append({'effort_pp': effort.max() - effort.min(), 'median': np.median(pp),
                        'worst': pp.max(), 'mean': s[:, 1].mean()})
    return figures


@pytest.fixture(scope='module')
def straight():
    return constant_run(BaseParams(), 0.5, 0.0, SECONDS, SECONDS / 2)


@pytest.fixture(scope='module')
def turn():
    return constant_run(BaseParams(), 0.0, 1.0, SECONDS, SECONDS / 2)


def test_a_straight_run_ends_where_the_kinematics_put_it(straight):
    run, joints, samples = straight
    base = run.base
    # v held from t = 0 behind a ramp of linear_x_max_acceleration: v T - v^2 / (2 a)
    distance = 0.5 * SECONDS - 0.5 ** 2 / (2 * base.linear_x_max_acceleration)
    odo = run.odometry
    assert odo.x == pytest.approx(distance, rel=0.01)
    assert odo.y == 0.0 and odo.heading == 0.0          # two identical wheels
    assert run.timeouts == 0 and run.state == 'running'


def test_a_turn_in_place_ends_where_the_kinematics_put_it(turn):
    run, joints, samples = turn
    base = run.base
    heading = 1.0 * SECONDS - 1.0 ** 2 / (2 * base.angular_z_max_acceleration)
    odo = run.odometry
    assert odo.heading == pytest.approx(heading, rel=0.01)
    # the centre stays put: within 1 % of the distance each wheel rolled
    rolled = 0.5 * base.wheel_separation * heading
    assert math.hypot(odo.x, odo.y) < 0.01 * rolled


@pytest.mark.parametrize('case', ['straight', 'turn'])
def test_the_drives_torque_ripple_shows_in_joint_states(case, request):
    run, joints, samples = request.getfixturevalue(case)
    for fig in ripple(joints, samples, run.gear):
        # light load (rolling resistance, friction): the 12-state table's ripple, of the size
        # docs/analysis.md's map gives 6 Halls at light load (0.613 N*m at 43 rad/s, no load)
        assert 0.4 < fig['median'] < 1.0
        # joint_states sample the torque at 1 kHz; over 5 s they see its whole swing
        assert fig['effort_pp'] == pytest.approx(fig['worst'], rel=0.1)
        assert fig['effort_pp'] > 0.5 * fig['median']


def rated_base():
    """A 300 kg base on the slope where each motor carries its rated 2 N*m at the rated
    167.55 rad/s (1.047 m/s)."""
    mass, r, gear, c_rr = 300.0, 0.1, 16.0, 0.01
    need = 2.0 - 1e-4 * 167.55                         # less the motor's viscous friction
    k = need * 2 * gear / (r * mass * GRAVITY)         # sin(slope) + c_rr cos(slope)
    slope = math.asin(k / math.hypot(1.0, c_rr)) - math.atan(c_rr)
    return BaseParams(mass=mass, yaw_inertia=mass * (0.7 ** 2 + 0.5 ** 2) / 12, slope=slope,
                      rolling_resistance=c_rr, linear_x_max_velocity=1.1)


def test_at_the_rated_point_the_ripple_is_the_drives_documented_one():
    base = rated_base()
    v = 167.55 * base.wheel_radius / base.gear_ratio
    run, joints, samples = constant_run(base, v, 0.0, 2.6, 2.0)
    for fig in ripple(joints, samples, run.gear):
        assert fig['mean'] == pytest.approx(2.0, rel=0.01)
        assert fig['median'] == pytest.approx(DOCS_RATED_PP, rel=0.05)
        assert fig['effort_pp'] == pytest.approx(DOCS_RATED_PP, rel=0.1)
    assert run.wheels[0].omega == pytest.approx(167.55, rel=0.005)
