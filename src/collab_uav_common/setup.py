"""ament_python package collab_uav_common: builds with colcon and installs with pip."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'collab_uav_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed', 'config/*.yaml', 'config/*.xml',
                                'config/scenarios/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('collab_uav_common/config/*.yaml') +
         glob('collab_uav_common/config/*.xml')),
        ('share/' + package_name + '/config/scenarios',
         glob('collab_uav_common/config/scenarios/*.yaml')),
    ],
    install_requires=['numpy', 'pyyaml'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'Shared infrastructure of collab_uav: configuration files and their loader, validated node parameters, QoS profiles, message conversions, diagnostics helpers and the DDS environment guard.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [

        ],
    },
)
