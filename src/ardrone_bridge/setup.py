"""ament_python package ardrone_bridge: builds with colcon and installs with pip."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'ardrone_bridge'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'numpy', 'av'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'Parrot AR.Drone 2.0 bridge: AT command, navdata and PaVE video codecs, UDP/TCP link with watchdogs, and a ROS 2 node per drone.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'ardrone_bridge = ardrone_bridge.bridge_node:main',
        ],
    },
)
