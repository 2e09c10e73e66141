"""Launch the dmv_sched team on a full ROS 2 Jazzy install (launch is not on PyPI).

    ros2 launch dmv_sched team.launch.py bag:=/path/to/bag rate:=5.0 scheduler:=dnn

Starts the bag player, one agent per robot (namespace /robotN) and the evaluator,
all with use_sim_time. The same processes that ``dmv-sched team`` starts; the
agents read share/dmv_sched/config/agent.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Player, five agents and the evaluator."""
    params = os.path.join(get_package_share_directory('dmv_sched'), 'config', 'agent.yaml')
    robots = [1, 2, 3, 4, 5]
    args = [
        DeclareLaunchArgument('bag', description='rosbag2 bag to play'),
        DeclareLaunchArgument('rate', default_value='1.0', description='replay rate'),
        DeclareLaunchArgument('scheduler', default_value='dnn', description='scheduler'),
        DeclareLaunchArgument('q', default_value='2', description='measurements per step'),
    ]
    agents = [
        Node(
            package='dmv_sched',
            executable='agent',
            namespace=f'robot{r}',
            name='agent',
            parameters=[
                params,
                {
                    'use_sim_time': True,
                    'robot_id': r,
                    'scheduler': LaunchConfiguration('scheduler'),
                    'max_measurements': LaunchConfiguration('q'),
                },
            ],
            output='screen',
        )
        for r in robots
    ]
    evaluator = Node(
        package='dmv_sched',
        executable='evaluator',
        name='evaluator',
        parameters=[{'use_sim_time': True, 'team': robots}],
        output='screen',
    )
    player = Node(
        package='dmv_sched',
        executable='bag_player',
        name='bag_player',
        parameters=[
            {
                'bag': LaunchConfiguration('bag'),
                'rate': LaunchConfiguration('rate'),
                'wait_subscribers': 1,
                'start_delay': 3.0,
            }
        ],
        output='screen',
    )
    return LaunchDescription([*args, *agents, evaluator, player])
