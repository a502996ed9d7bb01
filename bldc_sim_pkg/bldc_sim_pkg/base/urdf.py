"""The base's robot model as URDF, generated from its parameters (no ROS): what base_node
publishes on `robot_description` and `bldc_base --urdf FILE` writes.

Frames (REP 103, 105): `base_frame` on the ground midway between the wheels' contact points,
x forward, z up (the odometry's pose is that point's, in the odom frame at z = 0). Links:

- the chassis, a box on the axle: as wide as the wheel separation less a wheel's width, as
  long as the box whose yaw inertia is the base's, m (a^2 + W^2) / 12 = I_z, so
  a = sqrt(12 I_z / m - W^2) (0.7 m with the defaults; W where I_z is too small for that);
  its inertial is the robot's, mass m and I_z about z (the model's whole mass and yaw inertia:
  docs/base.md), its centre on the axle;
- two wheels, cylinders of radius r, on continuous joints named as in joint_states, at
  y = +-W/2 and axle height r, axis +y: a positive angle rolls the robot forward, as the
  drive's wheel angles do (both wheels alike, docs/base.md "Kinematics");
- two casters, spheres touching the ground at the chassis' front and back, on fixed joints
  (the model gives them neither weight nor drag).
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from .params import BaseParams

__all__ = ['chassis_length', 'robot_description']


def chassis_length(base: BaseParams) -> float:
    """a [m]: the box of the base's mass and width whose yaw inertia is the base's."""
    square = 12.0 * base.yaw_inertia / base.mass - base.wheel_separation ** 2
    return math.sqrt(square) if square > 0.0 else base.wheel_separation


def _f(value: float) -> str:
    return f'{value:.9g}'


def _xyz(x: float, y: float, z: float) -> str:
    return f'{_f(x)} {_f(y)} {_f(z)}'


def robot_description(base: BaseParams, *, base_frame: str = 'base_link',
                      left_joint: str = 'left_wheel_joint',
                      right_joint: str = 'right_wheel_joint',
                      name: str = 'bldc_base') -> str:
    """The URDF (an XML document) of the base with these frame and joint names."""
    r, w, m = base.wheel_radius, base.wheel_separation, base.mass
    a = chassis_length(base)
    wheel_width = min(0.2 * w, r)               # drawn only: the contact points are at +-W/2
    width, height = w - wheel_width, r
    caster = 0.5 * r                            # radius: the caster's centre at half r
    ixx = m * (width ** 2 + height ** 2) / 12.0
    iyy = m * (a ** 2 + height ** 2) / 12.0
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>',
             f'  <link name={quoteattr(base_frame)}/>',
             '  <link name="chassis">',
             f'    <visual><geometry><box size="{_xyz(a, width, height)}"/></geometry>'
             '</visual>',
             f'    <collision><geometry><box size="{_xyz(a, width, height)}"/></geometry>'
             '</collision>',
             f'    <inertial><mass value="{_f(m)}"/><inertia ixx="{_f(ixx)}" ixy="0" '
             f'ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(base.yaw_inertia)}"/></inertial>',
             '  </link>',
             f'  <joint name="chassis_joint" type="fixed"><parent link={quoteattr(base_frame)}/>'
             f'<child link="chassis"/><origin xyz="{_xyz(0.0, 0.0, r)}"/></joint>']
    for side, joint, y in (('left', left_joint, 0.5 * w), ('right', right_joint, -0.5 * w)):
        link = f'{side}_wheel'
        cylinder = f'<cylinder radius="{_f(r)}" length="{_f(wheel_width)}"/>'
        # the cylinder's axis is its z: turned to the wheel's axle, y
        shape = f'<origin rpy="{_xyz(-0.5 * math.pi, 0.0, 0.0)}"/><geometry>{cylinder}</geometry>'
        parts += [f'  <link name="{link}">',
                  f'    <visual>{shape}</visual>',
                  f'    <collision>{shape}</collision>',
                  '  </link>',
                  f'  <joint name={quoteattr(joint)} type="continuous">'
                  f'<parent link={quoteattr(base_frame)}/><child link="{link}"/>'
                  f'<origin xyz="{_xyz(0.0, y, r)}"/><axis xyz="0 1 0"/></joint>']
    for end, x in (('front', 0.5 * a - caster), ('rear', -0.5 * a + caster)):
        link = f'{end}_caster'
        sphere = f'<geometry><sphere radius="{_f(caster)}"/></geometry>'
        parts += [f'  <link name="{link}"><visual>{sphere}</visual>'
                  f'<collision>{sphere}</collision></link>',
                  f'  <joint name="{link}_joint" type="fixed">'
                  f'<parent link={quoteattr(base_frame)}/><child link="{link}"/>'
                  f'<origin xyz="{_xyz(x, 0.0, caster)}"/></joint>']
    parts.append('</robot>\n')
    return '\n'.join(parts)
