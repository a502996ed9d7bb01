"""The base's robot model: the URDF generated from its parameters, read back by ROS's own URDF
parser (urdf_parser_py): the two continuous wheel joints named as joint_states names them, the
wheel radius and separation, the chassis' mass and yaw inertia, the casters on the ground; and
bldc_base --urdf FILE writes the same document."""

import math
import subprocess
import sys

import pytest
from urdf_parser_py.urdf import URDF

from bldc_sim_pkg.base import BaseParams
from bldc_sim_pkg.base.urdf import chassis_length, robot_description

BLDC_BASE = [sys.executable, '-m', 'bldc_sim_pkg.cli.base']


def links_to_ground(robot):
    """Each link's lowest point below base_link's origin [m] (z of its origin less its
    sphere or cylinder radius), for the links with a sphere or a cylinder."""
    joints = {j.child: j for j in robot.joints}
    low = {}
    for link in robot.links:
        if link.visual is None:
            continue
        geometry = link.visual.geometry
        if hasattr(geometry, 'radius'):
            low[link.name] = joints[link.name].origin.xyz[2] - geometry.radius
    return low


@pytest.mark.parametrize('base', [BaseParams(), BaseParams(
    wheel_radius=0.075, wheel_separation=0.62, mass=25.0, yaw_inertia=0.5)],
    ids=['defaults', 'another'])
@pytest.mark.parametrize('names', [('left_wheel_joint', 'right_wheel_joint', 'base_link'),
                                   ('wheel_l', 'wheel_r', 'base_footprint')])
def test_the_urdf_has_the_base_s_joints_radius_and_separation(base, names):
    left, right, frame = names
    robot = URDF.from_xml_string(robot_description(base, left_joint=left, right_joint=right,
                                                   base_frame=frame))
    assert robot.get_root() == frame
    wheels = {j.name: j for j in robot.joints if j.type == 'continuous'}
    assert sorted(wheels) == sorted([left, right])
    for joint in wheels.values():
        assert joint.parent == frame and list(joint.axis) == [0.0, 1.0, 0.0]   # +: forward
        assert joint.origin.xyz[0] == 0.0 and joint.origin.xyz[2] == pytest.approx(
            base.wheel_radius)                           # the axle at wheel height
        geometry = robot.link_map[joint.child].visual.geometry
        assert geometry.radius == pytest.approx(base.wheel_radius)
    assert wheels[left].origin.xyz[1] - wheels[right].origin.xyz[1] == pytest.approx(
        base.wheel_separation)                           # left at +y (REP 103)
    assert wheels[left].origin.xyz[1] == pytest.approx(0.5 * base.wheel_separation)
    chassis = robot.link_map['chassis']
    assert chassis.inertial.mass == pytest.approx(base.mass)
    assert chassis.inertial.inertia.izz == pytest.approx(base.yaw_inertia)
    a, width, _ = chassis.visual.geometry.size
    # the box of this mass and width has the base's yaw inertia (where it can)
    if chassis_length(base) != base.wheel_separation:
        assert base.mass * (a ** 2 + base.wheel_separation ** 2) / 12 == pytest.approx(
            base.yaw_inertia)
    assert width < base.wheel_separation
    # every wheel and caster touches the ground plane of base_link, none goes below it
    low = links_to_ground(robot)
    assert sorted(low) == ['front_caster', 'left_wheel', 'rear_caster', 'right_wheel']
    assert all(v == pytest.approx(0.0, abs=1e-12) for v in low.values())
    casters = [j for j in robot.joints if j.child.endswith('caster')]
    assert all(j.type == 'fixed' and abs(j.origin.xyz[0]) < 0.5 * a for j in casters)


def test_the_default_chassis_is_the_box_the_yaw_inertia_was_taken_from():
    # docs/base.md: I_z 3.7 kg m^2 is a 0.7 m x 0.5 m box of 60 kg
    assert chassis_length(BaseParams()) == pytest.approx(math.sqrt(12 * 3.7 / 60 - 0.25))
    assert chassis_length(BaseParams()) == pytest.approx(0.7, abs=0.005)


@pytest.mark.ros
def test_bldc_base_writes_the_urdf(tmp_path):
    path = tmp_path / 'base.urdf'
    done = subprocess.run([*BLDC_BASE, '--urdf', str(path)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f'wrote {path}'
    assert path.read_text() == robot_description(BaseParams())
    bad = subprocess.run([*BLDC_BASE, '--urdf', str(tmp_path / 'no' / 'base.urdf')],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.count('\n') == 1
    assert 'argument --urdf' in bad.stderr
