from glob import glob

from setuptools import find_packages, setup

package_name = 'bldc_sim_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['config/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('bldc_sim_pkg/config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools', 'numpy', 'numba', 'PyYAML', 'bldc_commutator_pkg'],
    extras_require={'dask': ['dask[distributed]']},   # bldc_map --scheduler
    zip_safe=True,
    maintainer='BLDC simulator maintainers',
    maintainer_email='maintainers@bldc-sim.invalid',
    description=(
        'BLDC drive plant: motor, six-switch bridge with diodes, Hall sensors'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bldc_demo = bldc_sim_pkg.cli.demo:main',
            # the nodes alone (ros2 run), the launcher, and the graph tools (ros2 topic, param,
            # service and node for installs without ros2cli)
            'plant_node = bldc_sim_pkg.nodes.plant_node:main',
            'bldc_launch = bldc_sim_pkg.cli.launch:main',
            'bldc_topic = bldc_sim_pkg.cli.topic:main',
            'bldc_param = bldc_sim_pkg.cli.param:main',
            'bldc_service = bldc_sim_pkg.cli.service:main',
            'bldc_node = bldc_sim_pkg.cli.node:main',
            'bldc_map = bldc_sim_pkg.cli.map:main',
            'bldc_compare = bldc_sim_pkg.cli.compare:main',
            # the live view in Foxglove (a WebSocket server beside a running drive)
            'bldc_live = bldc_sim_pkg.cli.live:main',
            # recording and replay (bldc_bag; record and play alone for ros2 run)
            'bldc_bag = bldc_sim_pkg.cli.bag:main',
            'recorder_node = bldc_sim_pkg.cli.record:main',
            'player_node = bldc_sim_pkg.cli.play:main',
            # the differential-drive base on two wheel drives (one process) and its demo
            'base_node = bldc_sim_pkg.nodes.base_node:main',
            'bldc_base = bldc_sim_pkg.cli.base:main',
            # a keyboard teleop in the shape of teleop_twist_keyboard (stamped by default)
            'bldc_teleop = bldc_sim_pkg.cli.teleop:main',
        ],
    },
)
