"""ament_python build of formation_control (colcon build, or pip for the offline tools)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'formation_control'

# Every executable: `ros2 run formation_control <name>` and a console script of the same name.
EXECUTABLES = {
    # ROS 2 nodes
    'virtual_leader': 'formation_control.nodes.leader.virtual_leader:main',
    # a robot as the leader
    'leader_relay': 'formation_control.nodes.leader.leader_relay:main',
    'robot_sim': 'formation_control.nodes.robot_sim.robot_sim:main',
    'follower_controller': 'formation_control.nodes.follower.follower_controller:main',
    'checker': 'formation_control.nodes.checker.checker:main',
    'lockstep_clock': 'formation_control.nodes.lockstep_clock.lockstep_clock:main',
    'recorder': 'formation_control.nodes.recording.recorder:main',
    'replay': 'formation_control.nodes.recording.replay:main',
    'formation': 'formation_control.nodes.one_process.all_nodes:main',   # every node in one process
    'foxglove_bridge': 'formation_control.nodes.live.foxglove_bridge:main',   # live view
    # offline tools (no ROS graph needed)
    'simulate': 'formation_control.cli.simulate:main',
    'check_formation': 'formation_control.cli.check_formation:main',
    'analyze': 'formation_control.cli.analyze:main',
    'sweep': 'formation_control.cli.sweep:main',
    'foxglove_layout': 'formation_control.cli.foxglove_layout:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='formation_control developers',
    maintainer_email='formation-control@example.com',
    description='Formation control of differential-drive robots with input saturation',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)
