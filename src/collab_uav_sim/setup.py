"""ament_python package collab_uav_sim: builds with colcon and installs with pip."""
from setuptools import find_packages, setup

package_name = 'collab_uav_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'numpy', 'scipy', 'pyyaml', 'opencv-python-headless'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'Multibody simulator of AR.Drone 2.0 quadrotors carrying a rigid load: inner loops, sensors, camera renderer, scenarios, fault injection, the lockstep protocol and the simulator node. A leaf: it imports only collab_uav_common.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': ['simulator = collab_uav_sim.simulator_node:main'],
    },
)
