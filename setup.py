import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'dob_control_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*', 'sim_nodes', 'sim_nodes.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'urdf'), glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='dob_control_ros developers',
    maintainer_email='dev@dob-control-ros.invalid',
    description='Disturbance observers and MPC/QP controllers as ROS 2 nodes with MCAP recording.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'wmr_plant = sim_nodes.wmr_plant:main',
            'virtual_leader = sim_nodes.virtual_leader:main',
            'drmpc_controller = dob_control_ros.nodes.drmpc_controller:main',
            'mcap_recorder = dob_control_ros.nodes.recorder_node:main',
            'bag_player = dob_control_ros.nodes.player_node:main',
            'el_plant = sim_nodes.el_plant:main',
            'ctc_controller = dob_control_ros.nodes.ctc_controller:main',
            'cnric_controller = dob_control_ros.nodes.cnric_controller:main',
            'teleop_controller = dob_control_ros.nodes.teleop_controller:main',
            'operator_environment = sim_nodes.operator_environment:main',
            'scenario_runner = dob_control_ros.runner:main',
            'offline_check = dob_control_ros.bag.checks:main',
        ],
    },
)
