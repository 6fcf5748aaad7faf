"""
A robot whose motors ros2_control drives: servo.interface ros2_control.

The one wheel_servo between the master and the robot's controllers: /joint_states read by
joint name (what it drops, and why, on /diagnostics), the master's commands passed on as one
Float64MultiArray, its watchdog's zeros. Then the graph on a robot of the tests' own
(test/robot_sim.py: a joint_state_broadcaster, a JointGroupVelocityController over the
drive's loop, a 640x480 bgr8 camera, an IMU), with no plant_sim: round the paper's circle
and the figure-eight within the band, and to rest when its camera stops.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
from helpers import EXPERIMENT, in_process, PAPER, REPO, run, wait_until
from nav_msgs.msg import Odometry
import numpy as np
from omp_cli import launch
from omp_control.config import (
    config_from_parameters, read_parameters, SimConfig, write_parameters)
from omp_control.errors import BadMessage
from omp_control.parameters import default_of
from omp_nodes import wheel_servo
from omp_nodes.wheel_servo import joint_readings, JOINTS_STATUS, WheelServoNode
from omp_ros import qos, topics
from omp_ros.msgs import joint_state, odometry_state, stamp_ns
from omp_ros.processes import ManagedProcess, node_env
from omp_sim.metrics import BAND, LATE_FROM, window_errors
from omp_sim.trajectory import true_errors
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

S = 1_000_000_000
ROBOT = REPO / 'test' / 'robot_sim.py'
JOINTS = ('left_wheel_joint', 'back_wheel_joint', 'right_wheel_joint')  # wheels 1, 2, 3
COMMANDS = default_of('servo.command_topic')
LINK = {'servo.interface': 'ros2_control', 'servo.mode': 'velocity',
        'servo.joints': list(JOINTS)}
HEIGHT = 480  # [px] the robot's camera, 640 x 480
#: 640 x 480 px in bgr8, the paper's camera's floor from top to bottom (and more to the sides)
CAMERA = {'camera.width': 640, 'camera.height': HEIGHT, 'camera.encoding': 'bgr8',
          'camera.metres_per_pixel': default_of('camera.metres_per_pixel')
          * default_of('camera.height') / HEIGHT}


def states(names, velocity, position=None, stamp=S):
    return joint_state(stamp, names, position=position or [0.0] * len(names), velocity=velocity)


@pytest.mark.parametrize('msg, reason', [
    (states([], []), 'no joints (an empty message)'),
    (states(['left_wheel_joint', 'right_wheel_joint'], [0.1, 0.2]),
     "joint 'back_wheel_joint' missing (it names left_wheel_joint, right_wheel_joint)"),
    (joint_state(S, JOINTS, position=[0.0] * 3), '0 velocities for 3 joints'),
    (states(JOINTS, [0.1, math.nan, 0.3]), 'non-finite value nan'),
    (states(JOINTS, [0.1, 0.2, 0.3], [0.0, math.inf, 0.0]), 'non-finite value inf'),
])
def test_a_joint_state_it_cannot_read_says_why(msg, reason):
    with pytest.raises(BadMessage) as err:
        joint_readings(msg, JOINTS)
    assert str(err.value) == reason


def test_joints_are_read_by_name_among_others_in_any_order():
    msg = states(['camera_mount_joint', 'right_wheel_joint', 'left_wheel_joint',
                  'back_wheel_joint'], [9.0, 0.3, 0.1, 0.2], [9.0, 3.0, 1.0, 2.0])
    assert joint_readings(msg, JOINTS) == ([1.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    msg.position = []  # a broadcaster of velocity interfaces only
    assert joint_readings(msg, JOINTS) == (None, [0.1, 0.2, 0.3])


@pytest.mark.parametrize('value, words', [
    (['a', 'b'], 'must be a list of 3 names, got 2'),
    (['a', 'b', 'a'], "element 2 names 'a' again"),
    (['a', '', 'c'], "element 1 must be a non-empty string, got ''"),
])
def test_servo_joints_must_name_three_joints_once_each(value, words):
    code, out, err = run(wheel_servo.main, ['--ros-args', '-p', f'servo.joints:={value}'])
    assert code == 2, err
    assert err.strip().splitlines()[-1] == f'wheel_servo: error: servo.joints: {words}'


def test_an_interface_that_takes_other_commands_than_the_master_sends_is_refused(tmp_path):
    write_parameters(tmp_path / 'p.yaml', {**LINK, 'servo.mode': 'voltage'})
    code, _, err = run(wheel_servo.main, ['--ros-args', '--params-file', str(tmp_path / 'p.yaml')])
    assert code == 2
    assert err.strip() == (
        "wheel_servo: error: servo.command_interface: velocity takes the master's commands of "
        'servo.mode velocity, got servo.mode voltage')


def test_omp_launch_refuses_a_robots_graph_in_one_line(tmp_path):
    write_parameters(tmp_path / 'robot.yaml', LINK)
    code, _, err = run(launch.main, ['--config', str(PAPER), '--config',
                                     str(tmp_path / 'robot.yaml'), '--no-record'])
    assert code == 2
    assert err.strip() == (
        'omp-launch: error: servo.interface: omp-launch runs plant_sim and the three wheel '
        "servos ('topics'): start a robot's nodes with ros2 run")


@pytest.mark.nodes
def test_the_link_reads_joint_states_and_passes_the_commands_on(tmp_path, domain):
    with in_process(WheelServoNode, tmp_path, domain, LINK) as (node, out):
        link = node.link
        link.on_joint_states(states(['right_wheel_joint', 'x', 'left_wheel_joint',
                                     'back_wheel_joint'], [0.3, 9.0, 0.1, 0.2]))
        for i, speed in enumerate((0.1, 0.2, 0.3), start=1):
            (msg,) = out[topics.wheel_speed(i)]
            assert (list(msg.name), list(msg.velocity)) == ([topics.WHEEL_NAMES[i - 1]], [speed])
            assert stamp_ns(msg.header.stamp) == S
        link.on_command(joint_state(S, topics.WHEEL_NAMES, velocity=(1.0, -2.0, 3.0)))
        link.on_command(joint_state(S + 1, topics.WHEEL_NAMES, velocity=(1.0, math.nan, 3.0)))
        link.on_command(joint_state(S, topics.WHEEL_NAMES, velocity=(1.0, -2.0, 3.0)))  # again
        link.on_command(joint_state(S + 2, topics.WHEEL_NAMES, velocity=(4.0, 5.0, 6.0)))
        assert [list(m.data) for m in out[COMMANDS]] == [[1.0, -2.0, 3.0], [4.0, 5.0, 6.0]]


@pytest.mark.nodes
def test_what_it_drops_is_counted_and_said_on_diagnostics_once_a_reason(tmp_path, domain):
    with in_process(WheelServoNode, tmp_path, domain, LINK) as (node, out):
        link = node.link
        bad = states(['left_wheel_joint'], [0.1])
        for msg in (bad, bad, states(JOINTS, [0.1, 0.2, math.nan]), states(JOINTS, [0.1] * 3)):
            link.on_joint_states(msg)
        said = [(m.status[0].name, m.status[0].level, m.status[0].message)
                for m in out[topics.DIAGNOSTICS]]
        assert said == [
            (JOINTS_STATUS, b'\x01', "dropped (1 so far): joint 'back_wheel_joint' missing "
             '(it names left_wheel_joint)'),
            (JOINTS_STATUS, b'\x01', 'dropped (3 so far): non-finite value nan'),
            (JOINTS_STATUS, b'\x00', 'reading left_wheel_joint, back_wheel_joint, '
             'right_wheel_joint')]
        assert len(out[topics.wheel_speed(1)]) == 1  # only the last was read
        assert link.dropped == 3


@pytest.mark.nodes
def test_the_watchdog_and_the_stop_send_zeros_to_the_controller(tmp_path, domain):
    with in_process(WheelServoNode, tmp_path, domain, LINK) as (node, out):
        link = node.link
        stale = link.stale_ns  # servo.stale_periods periods of paper_experiment.yaml
        T = stale // default_of('servo.stale_periods')
        link.on_joint_states(states(JOINTS, [0.0] * 3))
        link.on_command(joint_state(S, topics.WHEEL_NAMES, velocity=(1.0, 2.0, 3.0)))
        link.tick(S + stale)  # not yet past its age
        link.tick(S + stale + 1)
        link.tick(S + stale + 2)  # once
        assert [list(m.data) for m in out[COMMANDS]] == [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]
        link.on_command(joint_state(S + stale + T, topics.WHEEL_NAMES, velocity=(4.0, 5.0, 6.0)))
        link.stop_safe()
        assert [list(m.data) for m in out[COMMANDS][2:]] == [[4.0, 5.0, 6.0], [0.0, 0.0, 0.0]]


@pytest.mark.nodes
def test_a_joint_state_older_than_the_servos_age_limit_is_dropped(tmp_path, domain):
    with in_process(WheelServoNode, tmp_path, domain, {**LINK, 'use_sim_time': False}) as (
            node, out):
        now = node.get_clock().now().nanoseconds
        age = node.link.stale_ns / S  # [s] servo.stale_periods periods
        node.link.on_joint_states(states(JOINTS, [0.1] * 3, stamp=now - round(2 * age * S)))
        assert not out[topics.wheel_speed(1)]
        (msg,) = out[topics.DIAGNOSTICS]
        assert msg.status[0].message == f'dropped (1 so far): stale: more than {age:g} s old'


# --- the graph on a robot of the tests' own -----------------------------------------------

DURATION = 19.0  # [s] of sim time: lockstep, round the track
CAMERA_STOP = 6.0  # [s] of the run: realtime, the robot's camera publishes nothing from here
STOP_RUN = 9.0  # [s] of sim time: realtime, the camera stopped and the wheels at rest
REST_WITHIN = 1.5  # [s] after the stop: the wheels at rest (the drive's loop settled)
REST_SHARE = 0.1  # [1] at rest: the wheels' speeds within this share of their driving speeds
#: each command interface's forward command controller, and the master's field for it
TOPIC = {'velocity': COMMANDS, 'effort': '/wheel_effort_controller/commands'}
FIELD = {'velocity': 'velocity', 'effort': 'effort'}
MASTER_STATUS = 'backstepping_master: commands'  # the master's stops on /diagnostics
#: what must link before the robot starts: (topic, publisher, subscriber) by node name
LINKS = ((topics.IMAGE, 'robot_sim', 'line_detector'), (topics.MAG, 'robot_sim', 'compass'),
         (topics.JOINT_STATES, 'robot_sim', 'wheel_servo'),
         (topics.LINE, 'line_detector', 'backstepping_master'),
         (topics.HEADING, 'compass', 'backstepping_master'),
         (topics.wheel_speed(3), 'wheel_servo', 'backstepping_master'),
         (topics.COMMANDS, 'backstepping_master', 'wheel_servo'))


def linked(node, command_topic: str) -> bool:
    """Whether the graph shows each of LINKS and the command topic's, by node name."""
    for topic, pub, sub in (*LINKS, (command_topic, 'wheel_servo', 'robot_sim')):
        if pub not in {i.node_name for i in node.get_publishers_info_by_topic(topic)} or \
                sub not in {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}:
            return False
    return True


@dataclass
class RobotRun:
    """What a run of the graph on the robot gave, in seconds of the run (sim time)."""

    cfg: SimConfig
    t: np.ndarray  # [s] each period's
    pose: np.ndarray  # [m, m, rad] the robot's true pose then
    last_frame: float  # [s] the camera's last the probe saw
    commands: list[list[float]]  # the controller's, as they came
    # the master's /wheel_commands: (stamp [s], values) in its sim time
    wheel_commands: list[tuple[float, list[float]]]
    speeds: list[tuple[float, list[float]]]  # [rad/s] /joint_states' velocities by stamp
    reports: list[tuple[float, str]]  # the master's on /diagnostics: (stamp [s], message)
    robot_exit: int


@pytest.fixture
def robot_graph(domain, tmp_path, start_node, probe):
    """
    Return run(track, interface, mode) -> RobotRun: the graph (no plant_sim) on the robot.

    The nodes as ``ros2 run`` starts them, with the parameters files; the robot started once
    the graph shows every link. ``interface``: servo.command_interface (and the robot's);
    ``mode``: run.mode, lockstep round the track for DURATION, realtime for STOP_RUN with
    the camera stopped at CAMERA_STOP.
    """
    robots = []

    def go(track, interface, mode):
        link = {**LINK, 'servo.command_interface': interface, 'servo.mode':
                wheel_servo.INTERFACE_MODE[interface], 'servo.command_topic': TOPIC[interface]}
        duration = DURATION if mode == 'lockstep' else STOP_RUN
        overrides = {**CAMERA, **link, 'run.mode': mode, 'run.rate': 1.0,
                     'run.autostart': False, 'simulation.duration': duration}
        write_parameters(tmp_path / 'robot.yaml', overrides)
        files = [PAPER, EXPERIMENT, *([REPO / 'config' / track] if track else []),
                 tmp_path / 'robot.yaml']
        cfg = config_from_parameters(read_parameters(files))
        for name in ('line_detector', 'compass', 'wheel_servo', 'backstepping_master'):
            start_node(name, config=files)
        argv = [sys.executable, str(ROBOT), '--ros-args']
        for f in files:
            argv += ['--params-file', str(f)]
        camera_stop = CAMERA_STOP if mode == 'realtime' else 2 * duration
        argv += ['-p', f"joints:=[{','.join(JOINTS)}]", '-p', f'camera_stop:={camera_stop}',
                 '-p', f'command_interface:={interface}',
                 '-p', f"controller:={TOPIC[interface].split('/')[1]}"]
        robots.append(ManagedProcess('robot_sim', argv, node_env(domain),
                                     tmp_path / 'robot_sim.log'))
        node, clock, commands = probe.node, [0], []
        truth = probe.collect(Odometry, topics.ODOM, qos.RELIABLE)
        joints = probe.collect(JointState, topics.JOINT_STATES, qos.RELIABLE)
        wheel_commands = probe.collect(JointState, topics.COMMANDS, qos.RELIABLE)
        diagnostics = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        frames = probe.collect(CameraInfo, topics.CAMERA_INFO, qos.SENSOR)
        node.create_subscription(
            Clock, topics.CLOCK, lambda m: clock.append(stamp_ns(m.clock)), 10)
        node.create_subscription(
            Float64MultiArray, TOPIC[interface],
            lambda m: commands.append(list(m.data)), qos.RELIABLE)
        wait_until(lambda: linked(node, TOPIC[interface]), 60.0, 'the graph')
        client = node.create_client(Trigger, '/robot_sim/start')
        wait_until(client.service_is_ready, 30.0, "the robot's ~/start")
        future = client.call_async(Trigger.Request())
        wait_until(future.done, 30.0, "the robot's start")
        start = round(cfg.params['run.clock_start'] * S)
        end = start + round(duration * S) - round(cfg.period * S)  # the last period's
        wait_until(lambda: clock[-1] >= end and any(
            stamp_ns(m.header.stamp) >= end for m in truth), 120.0 + 10 * duration,
            'the run to end')
        code = robots[-1].stop()

        def run_time(stamp):
            return (stamp - start) / S
        return RobotRun(
            cfg, np.array([run_time(stamp_ns(m.header.stamp)) for m in truth]),
            np.array([odometry_state(m)[0] for m in truth]),
            max(run_time(stamp_ns(m.header.stamp)) for m in frames),
            commands,
            [(run_time(stamp_ns(m.header.stamp)), list(getattr(m, FIELD[interface])))
             for m in wheel_commands],
            [(run_time(stamp_ns(m.header.stamp)), list(m.velocity)) for m in joints],
            [(run_time(stamp_ns(m.header.stamp)), m.status[0].message) for m in diagnostics
             if m.status[0].name == MASTER_STATUS], code)

    yield go
    for proc in robots:
        if proc.returncode is None:
            proc.stop()


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.long
@pytest.mark.parametrize('track, interface', [
    (None, 'velocity'), ('track_figure_eight.yaml', 'velocity'), (None, 'effort')])
def test_the_graph_drives_a_ros2_control_robot_round_the_track(robot_graph, track, interface):
    """Lockstep: the true errors over the late window within the 1 mm and 1 degree band."""
    r = robot_graph(track, interface, 'lockstep')
    assert r.robot_exit == 0
    _, err = true_errors(r.cfg, r.t, r.pose)
    late, _ = window_errors(r.t, err, LATE_FROM)
    assert np.all(late <= BAND), late
    assert r.t[-1] >= DURATION - 2 * r.cfg.period  # every period to the end
    assert np.abs(err[0, :2]).max() > 0.02  # from centimetres off


@pytest.mark.nodes
@pytest.mark.slow
def test_the_master_stops_the_robot_when_its_camera_stops(robot_graph):
    """
    Realtime: the stale camera stops it in sim time, zero speeds at once, the wheels at rest.

    From master.stale_periods + 1 periods after the camera's last frame (in the sim time of
    the master's stamps: its check runs once a period), the master is stopped for the
    camera, every command it sends is zero and the controller is left holding zeros; the
    wheels turn at under REST_SHARE of their driving speeds REST_WITHIN later.
    """
    r = robot_graph(None, 'velocity', 'realtime')
    assert r.robot_exit == 0
    period = r.cfg.period
    last_frame = (math.ceil(CAMERA_STOP / period) - 1) * period  # [s] the camera's last
    assert r.last_frame <= last_frame + 1e-9  # what the probe saw of it (best effort)
    stop = last_frame + (r.cfg.params['master.stale_periods'] + 1) * period
    assert [m for s, m in r.reports if s <= stop][-1] == 'stopped: camera stale', r.reports
    assert all(m != 'driving' for s, m in r.reports if s > stop), r.reports
    assert any(v != [0.0, 0.0, 0.0] for s, v in r.wheel_commands if s < stop)
    after = [v for s, v in r.wheel_commands if s >= stop]
    assert after and all(v == [0.0, 0.0, 0.0] for v in after), after
    assert r.commands[-1] == [0.0, 0.0, 0.0]  # what the controller holds
    wheels = np.array([v for s, v in r.speeds if s >= stop + REST_WITHIN])
    driven = np.array([v for s, v in r.speeds if s < last_frame])
    assert np.abs(wheels).max() <= REST_SHARE * np.abs(driven).max()
