"""
The whole node graph on a full ROS 2 Jazzy install.

    ros2 launch omp_backstepping graph.launch.py [config:=a.yaml,b.yaml] [mode:=lockstep]
        [error_source:=camera] [record:=/path/to/bag] [composed:=true]

Starts the nodes omp-launch starts (omp_ros.supervisor.graph_nodes: the line detector, the
compass, three wheel servos, the master, the recorder when ``record`` names a bag folder,
and the plant, which starts the clock), each with the parameters files of ``config``
(comma-separated; a name without a folder is one of the package's share/config files) and
the launch arguments on top: ``mode`` (run.mode: lockstep or realtime) and ``error_source``
(master.error_source: camera, ground_truth or odometry). With ``composed:=true`` the same
nodes run in one process (composed_graph, as omp-launch --composed), each its own ROS node
under its own name. Unlike omp-launch it does not supervise the run (no silence check, no
summary): stop it with Ctrl-C.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'omp_backstepping'
CONFIG = 'paper_circle.yaml,paper_experiment.yaml'  # the paper's experiment


def _nodes(context):
    share = os.path.join(get_package_share_directory(PACKAGE), 'config')
    files = [f if os.path.dirname(f) else os.path.join(share, f)
             for f in LaunchConfiguration('config').perform(context).split(',') if f]
    on_top = {'run.mode': LaunchConfiguration('mode').perform(context),
              'master.error_source': LaunchConfiguration('error_source').perform(context),
              'run.autostart': True}
    record = LaunchConfiguration('record').perform(context)
    names = []  # the nodes' names, in start order

    def node(executable, name=None, extra=None):
        names.append(name or executable)
        return Node(package=PACKAGE, executable=executable, name=name or executable,
                    parameters=[*files, {**on_top, **(extra or {})}], output='screen')
    nodes = [node('line_detector'), node('compass')]
    nodes += [node('wheel_servo', f'wheel_servo_{i}', {'wheel': i}) for i in (1, 2, 3)]
    nodes.append(node('backstepping_master'))
    if record:
        nodes.append(node('bag_recorder', extra={'bag.folder': record}))
    nodes.append(node('plant_sim'))  # last: it starts the clock
    if LaunchConfiguration('composed').perform(context).lower() in ('true', '1'):
        # one process: each node's own parameters (a servo's wheel) are composed_graph's
        folder = {'bag.folder': record} if record else {}
        return [Node(package=PACKAGE, executable='composed_graph', arguments=names,
                     parameters=[*files, {**on_top, **folder}], output='screen')]
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value=CONFIG,
                              description='parameters files, comma-separated (later wins)'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='run.mode: lockstep or realtime'),
        DeclareLaunchArgument(
            'error_source', default_value='camera',
            description='master.error_source: camera, ground_truth or odometry'),
        DeclareLaunchArgument('record', default_value='',
                              description='bag folder for the recorder (empty: none)'),
        DeclareLaunchArgument('composed', default_value='false',
                              description='true: every node in one process'),
        OpaqueFunction(function=_nodes),
    ])
