"""The base's parameters: one Spec each (name, unit, range, default, meaning), written once.

- BASE_SPECS: the robot and its kinematics, the load the wheels see, the command limits
  (BaseParams), read-only in base_node (set at start-up). The names and units of
  ros2_controllers' diff_drive_controller where it has them (`wheel_separation`,
  `wheel_radius`, `cmd_vel_timeout`); its dotted limits (`linear.x.max_velocity`, ...) as
  flat names (`linear_x_max_velocity`, ...).
- RUN_SPECS: how BaseRun runs (the chunk between load updates, pacing, output rates).
- BASE_NODE_SPECS: what only base_node needs (frames, joint names, covariances, the motor file).

docs/base.md renders its tables from these (markdown_table).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from bldc_commutator_pkg.interface.specs import (
    ParameterError,
    Spec,
    by_name,
    default_field,
    validate_dataclass,
)

HALF_PI = math.pi / 2.0

BASE_SPECS: dict[str, Spec] = by_name(dataclasses.replace(spec, read_only=True) for spec in (
    Spec('wheel_separation', 'm', 'distance between the two wheels\' contact points W '
         '(diff_drive_controller\'s wheel_separation)', default=0.5, low=0.0, low_open=True,
         high=100.0),
    Spec('wheel_radius', 'm', 'wheel radius r (diff_drive_controller\'s wheel_radius)',
         default=0.1, low=0.0, low_open=True, high=10.0),
    Spec('gear_ratio', '-', 'G: motor rad per wheel rad (an ideal gear: wheel torque = G x '
         'motor torque); with the defaults the motor\'s rated 167.55 rad/s is 1.05 m/s',
         default=16.0, low=0.0, low_open=True, high=1000.0),
    Spec('mass', 'kg', 'robot mass m, its centre of mass on the wheel axle, midway between '
         'the wheels', default=60.0, low=0.0, low_open=True, high=1e5),
    Spec('yaw_inertia', 'kg*m^2', 'robot moment of inertia I_z about the vertical axis '
         'through its centre of mass (the wheels included); default: a 0.7 m x 0.5 m box of '
         '60 kg, m (a^2 + b^2) / 12', default=3.7, low=0.0, high=1e6),
    Spec('rolling_resistance', '-', 'rolling-resistance coefficient C_rr: a force C_rr m g '
         'cos(slope) against the rolling, shared equally by the two wheels (hard wheels on '
         'concrete: 0.005-0.015)', default=0.01, low=0.0, high=1.0),
    Spec('slope', 'rad', 'grade of the ground plane, rising along the odom frame\'s x axis '
         '(the odometry is in that plane); 0: level', default=0.0, low=-HALF_PI,
         high=HALF_PI, low_open=True, high_open=True),
    Spec('cmd_vel_timeout', 's', 'sim time without a cmd_vel after which the base stops (at '
         'its deceleration limits); diff_drive_controller\'s cmd_vel_timeout',
         default=0.5, low=0.0, low_open=True, high=3600.0),
    Spec('linear_x_max_velocity', 'm/s', 'largest forward or backward speed v '
         '(diff_drive_controller\'s linear.x.max_velocity, and -min_velocity)',
         default=1.0, low=0.0, low_open=True, high=100.0),
    Spec('linear_x_max_acceleration', 'm/s^2', 'largest change of v per second, speeding up '
         'or slowing down (linear.x.max_acceleration)', default=1.0, low=0.0, low_open=True,
         high=1000.0),
    Spec('angular_z_max_velocity', 'rad/s', 'largest yaw rate w either way '
         '(angular.z.max_velocity)', default=2.0, low=0.0, low_open=True, high=1000.0),
    Spec('angular_z_max_acceleration', 'rad/s^2', 'largest change of w per second '
         '(angular.z.max_acceleration)', default=2.0, low=0.0, low_open=True, high=1e4),
))

RUN_SPECS: dict[str, Spec] = by_name((
    Spec('chunk', 's', 'sim time the two wheels advance between load updates (the '
         'cross-coupling and gravity terms of each wheel\'s load, the odometry step, the '
         'commands)', default=1e-3, low=1e-5, high=0.01, read_only=True),
    Spec('rate', '-', 'sim seconds per wall second (paced to the wall clock, as composed '
         'real time is); 0: as fast as the machine runs it', default=1.0, low=0.0,
         high=100.0),
    Spec('duration', 's', 'sim time to run, then stop and exit; 0: run until stopped',
         default=0.0, low=0.0),
    Spec('publish_rate', 'Hz', 'odom messages per sim second (diff_drive_controller\'s '
         'publish_rate); at most 1 / chunk', default=50.0, low=0.0, low_open=True,
         high=1e5, read_only=True),
    Spec('joint_states_rate', 'Hz', 'joint_states messages per sim second (and /clock); at '
         'most 1 / chunk', default=100.0, low=0.0, low_open=True, high=1e5, read_only=True),
))

BASE_NODE_SPECS: dict[str, Spec] = by_name((
    Spec('motor_file', '-', 'motor parameter file of both wheels (a flat YAML mapping such as '
         'config/default_motor.yaml); empty: the packaged default motor. Its inertia and '
         'friction get the base\'s reflected share added; its load parameters are replaced '
         'by the base\'s', kind=str, default='', read_only=True),
    Spec('odom_frame_id', '-', 'frame of the odometry (odom header.frame_id)', kind=str,
         default='odom', read_only=True),
    Spec('base_frame_id', '-', 'frame of the base (odom child_frame_id)', kind=str,
         default='base_link', read_only=True),
    Spec('left_wheel_name', '-', 'joint name of the left wheel in joint_states', kind=str,
         default='left_wheel_joint', read_only=True),
    Spec('right_wheel_name', '-', 'joint name of the right wheel in joint_states', kind=str,
         default='right_wheel_joint', read_only=True),
    Spec('use_stamped_vel', '-', 'cmd_vel as geometry_msgs/TwistStamped (Jazzy\'s '
         'diff_drive_controller; a stamp older than cmd_vel_timeout is ignored, a zero stamp '
         'is now); false: geometry_msgs/Twist', kind=bool, default=True, read_only=True),
    Spec('enable_odom_tf', '-', 'publish the odometry also as the transform odom_frame_id -> '
         'base_frame_id on /tf (tf2_msgs/TFMessage), as diff_drive_controller does',
         kind=bool, default=True, read_only=True),
    Spec('pose_covariance_diagonal', '-', 'odom pose covariance diagonal (x, y, z, roll, '
         'pitch, yaw) [m^2, rad^2]; all 0: derived from the Hall resolution '
         '(docs/base.md)', length=6, default=(0.0,) * 6, low=0.0, read_only=True),
    Spec('twist_covariance_diagonal', '-', 'odom twist covariance diagonal (vx, vy, vz, wx, '
         'wy, wz) [m^2/s^2, rad^2/s^2]; all 0: derived from the Hall resolution '
         '(docs/base.md)', length=6, default=(0.0,) * 6, low=0.0, read_only=True),
))


@dataclass(frozen=True)
class BaseParams:
    """The robot, its kinematics, its load and its command limits (BASE_SPECS), checked."""

    wheel_separation: float = default_field(BASE_SPECS['wheel_separation'])
    wheel_radius: float = default_field(BASE_SPECS['wheel_radius'])
    gear_ratio: float = default_field(BASE_SPECS['gear_ratio'])
    mass: float = default_field(BASE_SPECS['mass'])
    yaw_inertia: float = default_field(BASE_SPECS['yaw_inertia'])
    rolling_resistance: float = default_field(BASE_SPECS['rolling_resistance'])
    slope: float = default_field(BASE_SPECS['slope'])
    cmd_vel_timeout: float = default_field(BASE_SPECS['cmd_vel_timeout'])
    linear_x_max_velocity: float = default_field(BASE_SPECS['linear_x_max_velocity'])
    linear_x_max_acceleration: float = default_field(BASE_SPECS['linear_x_max_acceleration'])
    angular_z_max_velocity: float = default_field(BASE_SPECS['angular_z_max_velocity'])
    angular_z_max_acceleration: float = default_field(
        BASE_SPECS['angular_z_max_acceleration'])

    def __post_init__(self) -> None:
        validate_dataclass(self, BASE_SPECS, 'BaseParams')


@dataclass(frozen=True)
class RunOptions:
    """How BaseRun runs (RUN_SPECS), checked; the output rates at most one per chunk."""

    chunk: float = default_field(RUN_SPECS['chunk'])
    rate: float = default_field(RUN_SPECS['rate'])
    duration: float = default_field(RUN_SPECS['duration'])
    publish_rate: float = default_field(RUN_SPECS['publish_rate'])
    joint_states_rate: float = default_field(RUN_SPECS['joint_states_rate'])

    def __post_init__(self) -> None:
        validate_dataclass(self, RUN_SPECS, 'RunOptions')
        for name in ('publish_rate', 'joint_states_rate'):
            value = getattr(self, name)
            if value * self.chunk > 1.0 + 1e-9:
                raise ParameterError(f'RunOptions: parameter {name!r} [Hz] must be at most '
                                     f'1 / chunk = {1.0 / self.chunk:g} (one message per chunk '
                                     f'of {self.chunk:g} s), got {value!r}')


def markdown_tables() -> dict[str, str]:
    """docs/base.md's generated tables by marker name: the base's parameters (`base_params`)
    and base_node's own (`base_node_params`: RUN_SPECS, then BASE_NODE_SPECS)."""
    from bldc_commutator_pkg.interface.specs import markdown_table
    return {'base_params': markdown_table(BASE_SPECS.values()),
            'base_node_params': markdown_table([*RUN_SPECS.values(), *BASE_NODE_SPECS.values()])}
