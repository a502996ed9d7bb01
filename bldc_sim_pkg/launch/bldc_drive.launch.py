"""One BLDC drive: plant_node and commutator_node, lock-step on sim time (full ROS 2 install).

    ros2 launch bldc_sim_pkg bldc_drive.launch.py namespace:=left_wheel hall_count:=6 \
        speed_setpoint:=167.55 mode:=lockstep duration:=0.0

Without launch_ros (the PyPI install) use `bldc_launch`, which reads a YAML config instead.
As there, a node that exits ends the launch (on_exit=Shutdown), and the plant ends its process
at a fault (exit_on_fault), so a faulted run ends instead of idling.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

ARGUMENTS = (
    ('namespace', '', 'namespace of the drive (topics, nodes)'),
    ('hall_count', '6', '3 (6-state table) or 6 (12-state table)'),
    ('mode', 'lockstep', 'lockstep or realtime'),
    ('duration', '0.0', 'sim time to run [s]; 0: until stopped'),
    ('speed_setpoint', '167.55', 'speed set-point [rad/s mechanical]'),
    ('motor_file', '', "motor parameter file; '': the packaged default motor"),
)


def generate_launch_description() -> LaunchDescription:
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in ARGUMENTS]
    cfg = {name: LaunchConfiguration(name) for name, _, _ in ARGUMENTS}
    hall_count = ParameterValue(cfg['hall_count'], value_type=int)
    plant = Node(package='bldc_sim_pkg', executable='plant_node', name='bldc_plant',
                 namespace=cfg['namespace'], output='screen', on_exit=Shutdown(),
                 parameters=[{'hall_count': hall_count, 'mode': cfg['mode'],
                              'duration': ParameterValue(cfg['duration'], value_type=float),
                              'motor_file': ParameterValue(cfg['motor_file'], value_type=str),
                              'exit_on_fault': True}])
    commutator = Node(package='bldc_commutator_pkg', executable='commutator_node',
                      name='bldc_commutator', namespace=cfg['namespace'], output='screen',
                      on_exit=Shutdown(),
                      parameters=[{'hall_count': hall_count,
                                   'speed_setpoint': ParameterValue(cfg['speed_setpoint'],
                                                                    value_type=float)}])
    return LaunchDescription([*args, commutator, plant])
