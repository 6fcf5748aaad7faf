"""
The whole node graph on a full ROS 2 Jazzy install.

    ros2 launch omp_backstepping graph.launch.py [config:=a.yaml,b.yaml] [mode:=lockstep]
        [error_source:=camera] [record:=/path/to/bag] [composed:=true]

Starts the nodes omp-launch starts (omp_ros.supervisor.graph_nodes: the line detector, the
compass, three wheel servos, the master, the recorder when ``record`` names a bag folder,
and the plant, which starts the clock), each with the parameters files of ``config``
(comma-separated; a name without a folder is one of the package's share/config files) and
the launch arguments on top: ``mode`` (run.mode: lockstep or realtime) and ``error_source``
(master.error_source: camera, ground_truth or odometry). The master is a lifecycle node
(master.managed), as under omp-launch: launch configures it, activates it once it is
inactive, and starts the plant (its ~/start service) once it is active; on shutdown it asks
the master to deactivate, its controlled stop, while it stops the nodes (for a stop seen
through, deactivate it first: ``ros2 lifecycle set /backstepping_master deactivate``). With
``composed:=true`` the same nodes run in one process (composed_graph, as omp-launch
--composed), each its own ROS node under its own name, the master unmanaged and the plant
started at once. Every node gets the Fast DDS profile omp-launch gives its own
(omp_ros/fastdds.xml), unless the environment names one. Unlike omp-launch it does not
supervise the run (no silence check, no summary): stop it with Ctrl-C.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument, EmitEvent, ExecuteProcess, OpaqueFunction, RegisterEventHandler,
    SetEnvironmentVariable)
from launch.event_handlers import OnShutdown
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition
from omp_ros.processes import dds_profile_env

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

    def node(executable, name=None, extra=None, kind=Node):
        names.append(name or executable)
        return kind(package=PACKAGE, executable=executable, name=name or executable,
                    namespace='', parameters=[*files, {**on_top, **(extra or {})}],
                    output='screen')
    nodes = [node('line_detector'), node('compass')]
    nodes += [node('wheel_servo', f'wheel_servo_{i}', {'wheel': i}) for i in (1, 2, 3)]
    master = node('backstepping_master', extra={'master.managed': True}, kind=LifecycleNode)
    nodes.append(master)
    if record:
        nodes.append(node('bag_recorder', extra={'bag.folder': record}))
    # last, and started once the master is active: it starts the clock
    nodes.append(node('plant_sim', extra={'run.autostart': False}))
    if LaunchConfiguration('composed').perform(context).lower() in ('true', '1'):
        # one process: each node's own parameters (a servo's wheel) are composed_graph's
        folder = {'bag.folder': record} if record else {}
        return [Node(package=PACKAGE, executable='composed_graph', arguments=names,
                     parameters=[*files, {**on_top, **folder}], output='screen')]
    return nodes + _lifecycle(master)


def _lifecycle(master):
    """Configure the master, activate it, then start the plant; deactivate it on shutdown."""
    def change(transition):
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(master),
                                           transition_id=transition))
    return [
        RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=master, start_state='configuring', goal_state='inactive',
            entities=[change(Transition.TRANSITION_ACTIVATE)])),
        RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=master, start_state='activating', goal_state='active',
            entities=[ExecuteProcess(cmd=['ros2', 'service', 'call', '/plant_sim/start',
                                          'std_srvs/srv/Trigger'], output='screen')])),
        RegisterEventHandler(OnShutdown(on_shutdown=[
            change(Transition.TRANSITION_DEACTIVATE)])),
        change(Transition.TRANSITION_CONFIGURE),
    ]


def generate_launch_description():
    # the DDS profile omp-launch gives its nodes (unless the environment names one)
    profile = [SetEnvironmentVariable(k, v) for k, v in dds_profile_env().items()]
    return LaunchDescription([
        *profile,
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
