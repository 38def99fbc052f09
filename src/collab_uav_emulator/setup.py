"""ament_python package collab_uav_emulator: builds with colcon and installs with pip."""
from setuptools import find_packages, setup

package_name = 'collab_uav_emulator'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'collab_uav_sim', 'ardrone_bridge', 'numpy'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'Emulated AR.Drone 2.0 quadrotors on loopback addresses: the drone side of the AT, navdata and PaVE protocol, backed by the simulator, and the ardrone_emulator node.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': ['ardrone_emulator = collab_uav_emulator.emulator_node:main'],
    },
)
