"""ament_python package collab_uav_sim: builds with colcon and installs with pip."""
from glob import glob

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
    install_requires=['collab_uav_common', 'collab_uav_control', 'numpy', 'scipy', 'pyyaml', 'opencv-python-headless', 'rosbags', 'matplotlib', 'distributed', 'ardrone_bridge', 'collab_uav_estimation'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'Multibody simulator of two AR.Drone 2.0 quadrotors carrying a rigid load, its sensors and camera, the AR.Drone protocol emulator and the collab-uav command-line tool.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'collab-uav = collab_uav_sim.cli:main',
            'simulator = collab_uav_sim.simulator_node:main',
            'ardrone_emulator = collab_uav_sim.emulator_node:main',
        ],
    },
)
