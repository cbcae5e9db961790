# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Start the shape estimator (and optionally RViz) for one arm.

    ros2 launch softarm_ros softarm_estimator.launch.py arm:=spatial_40mm namespace:=arm1 \\
        params_file:=/path/to/params.yaml rviz:=true

``arm`` overrides ``arm_config`` of the parameter file (an arm YAML path or a bundled arm);
``namespace`` puts the node and every topic under it (the shipped file is keyed ``/**``, so
it applies in any namespace).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare('softarm_ros')
    args = [
        DeclareLaunchArgument('arm', default_value='planar_30mm',
                              description='arm YAML file or bundled arm name'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and its topics'),
        DeclareLaunchArgument('params_file', default_value=PathJoinSubstitution(
            [share, 'config', 'softarm_estimator.yaml']),
            description='parameter file of softarm_estimator'),
        DeclareLaunchArgument('rviz', default_value='false',
                              description='also start RViz with the softarm view'),
    ]
    estimator = Node(package='softarm_ros', executable='softarm_estimator',
                     name='softarm_estimator', namespace=LaunchConfiguration('namespace'),
                     parameters=[LaunchConfiguration('params_file'),
                                 {'arm_config': LaunchConfiguration('arm')}],
                     output='screen')
    rviz = Node(package='rviz2', executable='rviz2', name='rviz2',
                namespace=LaunchConfiguration('namespace'),
                arguments=['-d', PathJoinSubstitution([share, 'rviz', 'softarm.rviz'])],
                condition=IfCondition(LaunchConfiguration('rviz')))
    return LaunchDescription(args + [estimator, rviz])
