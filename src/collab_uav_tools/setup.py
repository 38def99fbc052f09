"""ament_python package collab_uav_tools: builds with colcon and installs with pip."""
from setuptools import find_packages, setup

package_name = 'collab_uav_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'collab_uav_control', 'collab_uav_estimation', 'collab_uav_sim', 'collab_uav_emulator', 'ardrone_bridge', 'numpy', 'pyyaml', 'matplotlib', 'rosbags', 'distributed'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'The collab-uav application: missions, sweeps, reports, bag recording and replay, topic tools, teleop, emulate and fly, and the process-graph builder that starts the nodes of every other package.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': ['collab-uav = collab_uav_tools.cli:main'],
    },
)
