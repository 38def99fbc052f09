"""ament_python package collab_uav_control: builds with colcon and installs with pip."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'collab_uav_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'numpy', 'scipy', 'pyyaml'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'LQR design that reproduces the paper gain tables, the front UAV LQR position autopilot and the rear UAV relative-position LQR controller.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'front_autopilot = collab_uav_control.front_autopilot_node:main',
            'rear_controller = collab_uav_control.rear_controller_node:main',
            'safety_supervisor = collab_uav_control.safety_supervisor_node:main',
        ],
    },
)
