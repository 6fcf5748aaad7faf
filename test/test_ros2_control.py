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

from helpers import EXPERIMENT, in_process, PAPER, REPO, run, wait_until
from nav_msgs.msg import Odometry
import numpy as np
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
        assert [list(m.data) for m in out[COMMANDS]] == [[1.0, -2.0, 3.0]]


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

CAMERA_STOP = 16.0  # [s] of the run: the robot's camera publishes nothing from here
REST_WITHIN = 1.5  # [s] after the stop: the wheels at rest (the drive's loop settled)
REST_SHARE = 0.1  # [1] at rest: the wheels' speeds within this share of their driving speeds
#: each command interface's forward command controller
TOPIC = {'velocity': COMMANDS, 'effort': '/wheel_effort_controller/commands'}
DURATION = 19.0  # [s] of sim time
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
    last_frame: float  # [s] the camera's last
    commands: list[tuple[float, list[float]]]  # the controller's: as the robot's clock had it
    speeds: list[tuple[float, list[float]]]  # [rad/s] /joint_states' velocities by stamp
    robot_exit: int


@pytest.fixture
def robot_graph(domain, tmp_path, start_node, probe):
    """
    Return run(track, interface) -> RobotRun: the graph (no plant_sim) driving the robot.

    The nodes as ``ros2 run`` starts them, with the parameters files; the robot started once
    the graph shows every link. ``interface``: servo.command_interface (and the robot's).
    """
    robots = []

    def go(track, interface):
        link = {**LINK, 'servo.command_interface': interface, 'servo.mode':
                wheel_servo.INTERFACE_MODE[interface], 'servo.command_topic': TOPIC[interface]}
        overrides = {**CAMERA, **link, 'run.mode': 'realtime', 'run.rate': 1.0,
                     'run.autostart': False, 'simulation.duration': DURATION}
        write_parameters(tmp_path / 'robot.yaml', overrides)
        files = [PAPER, EXPERIMENT, *([REPO / 'config' / track] if track else []),
                 tmp_path / 'robot.yaml']
        cfg = config_from_parameters(read_parameters(files))
        for name in ('line_detector', 'compass', 'wheel_servo', 'backstepping_master'):
            start_node(name, config=files)
        argv = [sys.executable, str(ROBOT), '--ros-args']
        for f in files:
            argv += ['--params-file', str(f)]
        argv += ['-p', f"joints:=[{','.join(JOINTS)}]", '-p', f'camera_stop:={CAMERA_STOP}',
                 '-p', f'command_interface:={interface}',
                 '-p', f"controller:={TOPIC[interface].split('/')[1]}"]
        robots.append(ManagedProcess('robot_sim', argv, node_env(domain),
                                     tmp_path / 'robot_sim.log'))
        node, clock, commands = probe.node, [0], []
        truth = probe.collect(Odometry, topics.ODOM, qos.RELIABLE)
        joints = probe.collect(JointState, topics.JOINT_STATES, qos.RELIABLE)
        frames = probe.collect(CameraInfo, topics.CAMERA_INFO, qos.SENSOR)
        node.create_subscription(
            Clock, topics.CLOCK, lambda m: clock.append(stamp_ns(m.clock)), 10)
        node.create_subscription(
            Float64MultiArray, TOPIC[interface],
            lambda m: commands.append((clock[-1], list(m.data))), qos.RELIABLE)
        wait_until(lambda: linked(node, TOPIC[interface]), 60.0, 'the graph')
        client = node.create_client(Trigger, '/robot_sim/start')
        wait_until(client.service_is_ready, 30.0, "the robot's ~/start")
        future = client.call_async(Trigger.Request())
        wait_until(future.done, 30.0, "the robot's start")
        start = round(cfg.params['run.clock_start'] * S)
        wait_until(lambda: clock[-1] >= start + round(DURATION * S), 60.0 + 3 * DURATION,
                   'the run to end')
        code = robots[-1].stop()

        def run_time(stamp):
            return (stamp - start) / S
        return RobotRun(
            cfg, np.array([run_time(stamp_ns(m.header.stamp)) for m in truth]),
            np.array([odometry_state(m)[0] for m in truth]),
            max(run_time(stamp_ns(m.header.stamp)) for m in frames),
            [(run_time(c), v) for c, v in commands],
            [(run_time(stamp_ns(m.header.stamp)), list(m.velocity)) for m in joints], code)

    yield go
    for proc in robots:
        if proc.returncode is None:
            proc.stop()


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.parametrize('track, interface', [
    (None, 'velocity'), ('track_figure_eight.yaml', 'velocity'), (None, 'effort')])
def test_the_graph_drives_a_ros2_control_robot_round_the_track_and_stops_it(
        robot_graph, track, interface):
    """
    Within the band over the late window; its camera stopped, zeros within the stale limit.

    The master's stale-input stop: every command zero from master.stale_periods + 1 periods
    after the camera's last frame (sim time), and the wheels come to rest.
    """
    r = robot_graph(track, interface)
    assert r.robot_exit == 0
    _, err = true_errors(r.cfg, r.t, r.pose)
    driving = r.t < CAMERA_STOP
    late, _ = window_errors(r.t[driving], err[driving], LATE_FROM)
    assert np.all(late <= BAND), late
    period = r.cfg.period
    stop = r.last_frame + (r.cfg.params['master.stale_periods'] + 1) * period
    assert r.last_frame > CAMERA_STOP - 2 * period  # it saw the camera to its end
    assert all(v == [0.0, 0.0, 0.0] for s, v in r.commands if s >= stop)
    assert any(v != [0.0, 0.0, 0.0] for s, v in r.commands if s < stop)
    wheels = np.array([v for s, v in r.speeds if s >= stop + REST_WITHIN])
    driven = np.array([v for s, v in r.speeds if LATE_FROM <= s < r.last_frame])
    assert np.abs(wheels).max() <= REST_SHARE * np.abs(driven).max()
