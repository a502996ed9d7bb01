"""A differential-drive base on two simulated wheel drives, without ROS (docs/base.md):
kinematics and odometry (kinematics.py), the robot's load reflected to the wheels (load.py),
the parameters (params.py) and the run that drives both wheels chunk by chunk (run.py)."""

from .kinematics import (
    CommandLimiter,
    Odometry,
    body_twist,
    hall_covariances,
    wheel_speeds,
    yaw_quaternion,
)
from .load import GRAVITY, ReflectedLoad, reflect, wheel_plant_params, wheel_torques
from .params import BASE_NODE_SPECS, BASE_SPECS, RUN_SPECS, BaseParams, RunOptions
from .run import (
    WHEEL_DRIVE_DEFAULTS,
    WHEELS,
    BaseRun,
    BaseRunState,
    BaseState,
    NoOutputs,
    Outputs,
    WheelState,
    default_drive,
)

__all__ = ['BASE_NODE_SPECS', 'BASE_SPECS', 'GRAVITY', 'RUN_SPECS', 'WHEELS',
           'WHEEL_DRIVE_DEFAULTS',
           'BaseParams', 'BaseRun', 'BaseState', 'CommandLimiter', 'NoOutputs', 'Odometry',
           'Outputs', 'ReflectedLoad', 'RunOptions', 'BaseRunState', 'WheelState', 'body_twist',
           'default_drive', 'hall_covariances', 'reflect', 'wheel_plant_params', 'wheel_speeds',
           'wheel_torques', 'yaw_quaternion']
