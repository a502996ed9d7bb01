from setuptools import find_packages, setup

package_name = 'bldc_commutator_pkg'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'PyYAML'],
    zip_safe=True,
    maintainer='BLDC simulator maintainers',
    maintainer_email='maintainers@bldc-sim.invalid',
    description=(
        'BLDC commutator: 6-state and 12-state Hall commutation, Hall faults, speed loop and PWM'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'commutator_node = bldc_commutator_pkg.node.commutator_node:main',
        ],
    },
)
