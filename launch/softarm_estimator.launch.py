# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Start the shape estimator for one arm (and, on request, a mount transform, RViz and
the inverse node).

    ros2 launch softarm_ros softarm_estimator.launch.py namespace:=arm1 \\
        params_file:=/path/to/params.yaml parent_frame:=tool0 base_z:=0.05 rviz:=true

The arguments and what they start are :mod:`softarm_ros.launch_plan` (``arm`` empty keeps
the parameter file's ``arm_config``); this file only declares them and builds the nodes.
"""
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from softarm_ros.launch_plan import ARGUMENTS, plan


def _nodes(context):
    share = FindPackageShare('softarm_ros').perform(context)
    args = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    p = plan(args, default_params=f'{share}/config/softarm_estimator.yaml')
    nodes = [Node(package='softarm_ros', executable='softarm_estimator',
                  name='softarm_estimator', namespace=p.namespace,
                  parameters=[p.params_file, p.overrides], ros_arguments=list(p.ros_arguments),
                  output='screen')]
    if p.static_transform is not None:
        nodes.append(Node(package='tf2_ros', executable='static_transform_publisher',
                          name='softarm_mount', namespace=p.namespace,
                          arguments=list(p.static_transform),
                          parameters=[{'use_sim_time': p.overrides['use_sim_time']}]))
    if p.with_inverse:
        nodes.append(Node(package='softarm_ros', executable='softarm_inverse',
                          name='softarm_inverse', namespace=p.namespace,
                          parameters=[p.params_file, *([p.inverse_shared] if p.inverse_shared
                                                       else []), p.overrides],
                          ros_arguments=list(p.ros_arguments), output='screen'))
    if p.rviz:
        nodes.append(Node(package='rviz2', executable='rviz2', name='rviz2',
                          namespace=p.namespace,
                          arguments=['-d', f'{share}/rviz/softarm.rviz', '-f', p.base_frame]))
    return nodes


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()] + [OpaqueFunction(function=_nodes)])
