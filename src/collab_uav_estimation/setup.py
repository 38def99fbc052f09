"""ament_python package collab_uav_estimation: builds with colcon and installs with pip."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'collab_uav_estimation'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['collab_uav_common', 'numpy', 'scipy', 'opencv-python-headless', 'pyyaml'],
    zip_safe=False,
    maintainer='collab_uav maintainers',
    maintainer_email='maintainers@collab-uav.invalid',
    description=(
        'State filters, complementary filters, colour-marker segmentation, RPnP and the relative position observer of the rear UAV.'
    ),
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'state_estimator = collab_uav_estimation.state_estimator_node:main',
            'relative_estimator = collab_uav_estimation.relative_estimator_node:main',
            'target_pose = collab_uav_estimation.target_pose_node:main',
        ],
    },
)
