"""
Each node alone, as a real process.

Scripted inputs in over DDS, outputs checked, SIGINT -> 0.
"""

import math
import os
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import Vector3Stamped
from helpers import drain, EXPERIMENT, in_process, PAPER, RealtimeMaster, REPO, wait_until
from nav_msgs.msg import Odometry
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config, write_parameters
from omp_control.master import BacksteppingMaster
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_ros import qos, topics
from omp_ros.msgs import (image_to_msg, joint_state, odometry, quaternion, quaternion_to_yaw,
                          stamp_ns, to_stamp, vector3_stamped)
from omp_sim.sensors import CameraModel, magnetic_field, Scene
import pytest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, Imu, JointState, MagneticField
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.nodes  # node processes over DDS

CFG = load_config([PAPER, EXPERIMENT])
S = 1_000_000_000
T_EXP = round(CFG.period * S)  # [ns] the experiment's 75 ms period


def wheels(stamp, **fields):
    """Return a message for the three wheels, as the master and the plant send one."""
    return joint_state(stamp, topics.WHEEL_NAMES, **fields)


def stamped(t):
    """Return a predicate: a message stamped t is in the box."""
    return lambda box: any(stamp_ns(m.header.stamp) == t for m in box)


def servo_under_test(start_node, probe, wheel):
    """Start a servo at the experiment's 75 ms, its outputs collected, its inputs linked up."""
    proc = start_node(
        'wheel_servo', '-p', f'wheel:={wheel}', name=f'wheel_servo_{wheel}',
        config=(PAPER, EXPERIMENT))
    speeds = probe.collect(JointState, topics.wheel_speed(wheel), qos.RELIABLE)
    volts = probe.collect(JointState, topics.wheel_voltage(wheel), qos.RELIABLE)
    enc = probe.publisher(JointState, topics.ENCODERS, qos.RELIABLE)
    cmd = probe.publisher(JointState, topics.COMMANDS, qos.RELIABLE)
    probe.wait_for_subscribers(enc)
    probe.wait_for_subscribers(cmd)
    return proc, speeds, volts, enc, cmd


def test_line_detector_node(start_node, probe):
    proc = start_node('line_detector')
    lines = probe.collect(Vector3Stamped, topics.LINE, qos.SENSOR)
    pub = probe.publisher(Image, topics.IMAGE, qos.SENSOR)
    probe.wait_for_subscribers(pub)
    cam = CameraParams.from_params(CFG.params)
    pose = (0.3 + 0.01, 0.0, math.pi / 2 + 0.05)
    image = CameraModel(cam, CFG.path, Scene.from_params(CFG.params)).render(pose, None)
    expected = LineDetector(DetectorParams.from_params(CFG.params), cam).detect(image)

    bad = image_to_msg(image, 5 * S, 'camera')
    bad.encoding = 'bayer_rggb8'  # unsupported: dropped, node keeps running
    short = image_to_msg(image, 6 * S, 'camera')
    short.height += 1  # height * step != len(data)
    probe.exchange(pub, image_to_msg(image, 4 * S, 'camera'), lines, stamped(4 * S))  # linked up
    for msg in (bad, short):
        pub.publish(msg)
    probe.exchange(pub, image_to_msg(image, 7 * S, 'camera'), lines, stamped(7 * S))
    probe.exchange(
        pub, image_to_msg(np.full_like(image, 200), 8 * S, 'camera'), lines, stamped(8 * S))
    assert not any(stamp_ns(m.header.stamp) in (5 * S, 6 * S) for m in lines)
    found = next(m for m in lines if stamp_ns(m.header.stamp) == 7 * S)
    lost = next(m for m in lines if stamp_ns(m.header.stamp) == 8 * S)
    assert found.header.frame_id == lost.header.frame_id == 'camera'  # the image's frame, kept
    assert_allclose(
        [found.vector.x, found.vector.y, found.vector.z], [expected.e1, expected.e2, expected.e3],
        rtol=1e-12)
    assert math.isinf(lost.vector.x) and math.isinf(lost.vector.z)
    assert proc.stop() == 0


def test_compass_node(start_node, probe):
    proc = start_node('compass')
    out = probe.collect(Imu, topics.HEADING, qos.SENSOR)
    pub = probe.publisher(MagneticField, topics.MAG, qos.SENSOR)
    probe.wait_for_subscribers(pub)

    def field(k, theta):
        msg = MagneticField()
        msg.header.stamp = to_stamp(k * S)
        msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z = magnetic_field(
            theta, 2e-5, -4e-5)
        return msg

    sigma = math.radians(CFG.params['compass.noise_std'])
    for k, theta in ((1, 0.3), (2, -2.0)):
        probe.exchange(pub, field(k, theta), out, stamped(k * S))
        msg = next(m for m in out if stamp_ns(m.header.stamp) == k * S)
        q = msg.orientation
        assert (
            abs(math.remainder(quaternion_to_yaw(q.x, q.y, q.z, q.w) - theta, 2 * math.pi))
            < 5 * sigma
        )
        assert msg.orientation_covariance[8] > 0 and msg.angular_velocity_covariance[0] == -1
    pub.publish(field(3, float('nan')))  # dropped ...
    probe.exchange(pub, field(4, 1.0), out, stamped(4 * S))
    assert not any(stamp_ns(m.header.stamp) == 3 * S for m in out)  # ... and the node lives on
    assert proc.stop() == 0


def test_wheel_servo_node(start_node, probe):
    proc, speeds, volts, enc, cmd = servo_under_test(start_node, probe, 2)
    probe.exchange(enc, wheels(S, position=[0.0, 1.0, 0.0]), speeds, stamped(S))
    probe.exchange(
        enc, wheels(S + 75_000_000, position=[0.0, 1.03, 0.0]), speeds,
        stamped(S + 75_000_000))
    assert speeds[-1].velocity[0] == pytest.approx(0.03 / 0.075)
    probe.exchange(cmd, wheels(S, effort=[0.0, 3.5, 0.0]), volts, stamped(S))
    cmd.publish(wheels(2 * S, effort=[0.0, float('nan'), 0.0]))  # dropped
    # dropped: ahead of the servo's clock (1.075 s)
    cmd.publish(wheels(3 * S, effort=[0.0, 5.0, 0.0]))
    cmd.publish(b'\x00\x01\x00\x00' + bytes(6))  # bytes that are no JointState: dropped
    t = 29 * S // 10
    # watchdog: 0 V at t
    probe.exchange(enc, wheels(t, position=[0.0, 1.03, 0.0]), speeds, stamped(t))
    # clipped
    probe.exchange(cmd, wheels(3 * S, effort=[0.0, 50.0, 0.0]), volts, stamped(3 * S))
    by_stamp = {stamp_ns(v.header.stamp): v.effort[0] for v in volts}
    assert by_stamp == {S: 3.5, t: 0.0, 3 * S: 12.0}
    n = len(volts)
    proc.proc.send_signal(signal.SIGINT)
    wait_until(lambda: len(volts) > n, 10, 'the stop-safe voltage')
    assert volts[-1].effort[0] == 0.0  # stops safe
    assert proc.stop() == 0


def test_wheel_servo_watchdog_over_dds(start_node, probe):
    """
    0 V on the first encoder tick after the last valid command is 4 periods old.

    NaN and stale commands are dropped and do not refresh it.
    """
    proc, speeds, volts, enc, cmd = servo_under_test(start_node, probe, 1)
    T = 75_000_000

    probe.exchange(enc, wheels(S, position=[0.0, 0.0, 0.0]), speeds, stamped(S))
    probe.exchange(cmd, wheels(S, effort=[4.0, 0.0, 0.0]), volts, stamped(S))
    for k in range(1, 7):
        cmd.publish(wheels(S + k * T, effort=[float('nan'), 0.0, 0.0]))  # fresh, but NaN
        probe.exchange(
            enc, wheels(S + k * T, position=[0.0, 0.0, 0.0]), speeds, stamped(S + k * T))
    wait_until(lambda: any(v.effort[0] == 0.0 for v in volts), 5, "the watchdog's 0 V")
    cut = [stamp_ns(v.header.stamp) for v in volts if v.effort[0] == 0.0]
    assert cut[0] == S + 5 * T  # the first tick after 4 periods
    # 5 periods old when it comes: dropped
    cmd.publish(wheels(S + 1 * T, effort=[4.0, 0.0, 0.0]))
    probe.exchange(cmd, wheels(S + 6 * T, effort=[2.0, 0.0, 0.0]), volts, stamped(S + 6 * T))
    assert [v.effort[0] for v in volts if stamp_ns(v.header.stamp) == S + T] == []
    assert proc.stop() == 0


def test_master_node_ground_truth(start_node, probe):
    proc = start_node('backstepping_master')
    cmds = probe.collect(JointState, topics.COMMANDS, qos.RELIABLE)
    e_p = probe.collect(Vector3Stamped, topics.E_P, qos.RELIABLE)
    pub = probe.publisher(Odometry, topics.ODOM, qos.RELIABLE)
    probe.wait_for_subscribers(pub)
    pose, twist = (0.35, -0.03, 1.761), (0.001, 0.002, 0.01)
    stamp = round(CFG.params['run.clock_start'] * S) + 3 * 1_000_000  # t = 3 ms
    msg = odometry(stamp, pose, twist)
    probe.exchange(pub, msg, e_p, bool)
    expected = BacksteppingMaster(load_config(PAPER)).from_pose(0.003, pose, twist)
    assert stamp_ns(cmds[0].header.stamp) == stamp
    assert_allclose(cmds[0].effort, expected.command, rtol=1e-9)
    assert_allclose(
        [e_p[0].vector.x, e_p[0].vector.y, e_p[0].vector.z], expected.step.e_p, rtol=1e-9)
    assert proc.stop() == 0


def test_plant_sim_node_steps_when_the_voltages_arrive(start_node, probe):
    proc = start_node('plant_sim')
    clock = probe.collect(Clock, topics.CLOCK, 10)
    encoders = probe.collect(JointState, topics.ENCODERS, qos.RELIABLE)
    pubs = [probe.publisher(JointState, topics.wheel_voltage(i), qos.RELIABLE) for i in (1, 2, 3)]
    for p in pubs:
        probe.wait_for_subscribers(p)
    wait_until(lambda: encoders, 15, 'the first frame')  # sent again until the voltages come
    first = stamp_ns(encoders[-1].header.stamp)
    assert first == round(CFG.params['run.clock_start'] * S)
    for i, p in enumerate(pubs):
        p.publish(joint_state(first, [topics.WHEEL_NAMES[i]], effort=[1.0]))
    period = round(load_config(PAPER).period * S)
    wait_until(lambda: stamp_ns(encoders[-1].header.stamp) == first + period, 10, 'the next frame')
    assert max(stamp_ns(c.clock) for c in clock) == first + period
    assert proc.stop() == 0


@pytest.mark.parametrize('every', [3, 0])
def test_plant_sim_publishes_markers_with_every_nth_frame(start_node, probe, every):
    """run.markers_every: /markers with frames 0, n, 2n, ... of the periods driven (0: none)."""
    proc = start_node('plant_sim', '-p', f'run.markers_every:={every}')
    markers = probe.collect(MarkerArray, topics.MARKERS, qos.RELIABLE)
    truth = probe.collect(Odometry, topics.ODOM, qos.RELIABLE)
    pubs = [probe.publisher(JointState, topics.wheel_voltage(i), qos.RELIABLE) for i in (1, 2, 3)]
    for p in pubs:
        probe.wait_for_subscribers(p)
    wait_until(lambda: truth, 15, 'the first frame')
    first = stamp_ns(truth[0].header.stamp)
    period = round(load_config(PAPER).period * S)
    for k in range(7):  # frames 0 to 7
        for i, p in enumerate(pubs):
            p.publish(joint_state(first + k * period, [topics.WHEEL_NAMES[i]], effort=[1.0]))
        wait_until(lambda k=k: stamped(first + (k + 1) * period)(truth), 10, f'frame {k + 1}')
    expected = [first + k * period for k in range(8) if every and k % every == 0]

    def stamps():
        return sorted({stamp_ns(m.markers[0].header.stamp) for m in list(markers)})
    wait_until(lambda: len(stamps()) >= len(expected), 10, f'{len(expected)} /markers')
    assert stamps() == expected
    assert proc.stop() == 0


def test_plant_sim_cuts_a_silent_servos_motor_after_4_periods(start_node, probe, tmp_path):
    """
    Realtime: the motor driver's own timeout.

    Wheels 1 and 3 keep answering each frame, wheel 2 falls silent: its motor gets 0 V from the
    first period more than 4 periods after its last voltage; the others keep theirs.
    """
    overrides = tmp_path / 'realtime.yaml'
    write_parameters(
        overrides, {'run.mode': 'realtime', 'run.rate': 1.0, 'simulation.duration': 30.0})
    proc = start_node('plant_sim', config=(PAPER, EXPERIMENT, overrides))
    applied = probe.collect(JointState, topics.APPLIED, qos.RELIABLE)
    pubs = {
        i: probe.publisher(JointState, topics.wheel_voltage(i), qos.RELIABLE) for i in (1, 2, 3)}
    silent_from = [None]

    def answer(enc):
        stamp = stamp_ns(enc.header.stamp)
        for i, pub in pubs.items():
            if i == 2 and silent_from[0] is not None and stamp >= silent_from[0]:
                continue
            pub.publish(joint_state(stamp, [topics.WHEEL_NAMES[i - 1]], effort=[2.0 * i]))

    probe.node.create_subscription(JointState, topics.ENCODERS, answer, qos.RELIABLE)
    wait_until(lambda: sum(1 for m in applied if m.effort[1] == 4.0) >= 5, 20, 'wheel 2 driven')
    silent_from[0] = stamp_ns(applied[-1].header.stamp) + T_EXP
    wait_until(
        lambda: applied and stamp_ns(applied[-1].header.stamp) > silent_from[0] + 8 * T_EXP, 20,
        '8 periods')
    last_2 = max(stamp_ns(m.header.stamp) for m in applied if m.effort[1] == 4.0)
    after = [m for m in applied if stamp_ns(m.header.stamp) > last_2]
    cut = [stamp_ns(m.header.stamp) for m in after if m.effort[1] == 0.0]
    assert cut and cut[0] - last_2 <= 5 * T_EXP  # the first frame more than 4 periods on
    assert all(m.effort[1] == 0.0 for m in after if stamp_ns(m.header.stamp) >= cut[0])
    assert all(
        m.effort[0] == 2.0 and m.effort[2] == 6.0
        for m in after
        if stamp_ns(m.header.stamp) >= cut[0]
    )
    assert proc.stop() == 0


def test_master_stops_when_one_wheel_speed_goes_stale(tmp_path, domain):
    """
    Realtime: wheels 1 and 3 keep reporting, wheel 2 falls silent (its servo died).

    The wheel speeds are as old as the oldest wheel's, so after master.stale_periods periods the
    master stops (braking on the model's prediction, then 0 V) and names the cause.
    """
    from omp_nodes.backstepping_master import MasterNode
    from rclpy.time import Time as RosTime

    with in_process(MasterNode, tmp_path, domain, {'run.mode': 'realtime'}) as (node, out):
        clock = node.get_clock()
        for k in range(1, 30):
            t = S + k * T_EXP
            clock.set_ros_time_override(RosTime(nanoseconds=t))
            line = vector3_stamped(t, 0.002, 0.0, 0.01)
            heading = Imu()
            heading.header.stamp = to_stamp(t)
            heading.orientation = quaternion(math.pi / 2)
            node.on_line(line)
            node.on_heading(heading)
            for i in (1, 2, 3):
                if i != 2 or k <= 3:  # wheel 2's last speed is for period 3
                    node.on_speed(i, joint_state(t, [topics.WHEEL_NAMES[i - 1]], velocity=[0.1]))
            node.check_deadline()
            node.check_stale()
        reports = [m.status[0].message for m in drain(out, topics.DIAGNOSTICS)]
        assert reports and reports[-1] == 'stopped: wheel speeds stale', reports
        commands = drain(out, topics.COMMANDS)
        assert all(e == 0.0 for e in commands[-1].effort)


def test_the_stale_stop_begins_as_an_input_goes_stale_then_goes_a_period_apart(
        tmp_path, domain):
    """
    Realtime: the stop's first command at the first watch past master.stale_periods periods.

    Not up to a period later, as a watch once a period at its own phase would give; then one
    command a period (the brake plans each for a period): braking, then 0 V at rest by the
    model, each on the grid of the first, whichever watch ticks in between see it.
    """
    from omp_nodes.backstepping_master import MasterNode, STALE_WATCH
    from rclpy.time import Time as RosTime

    tick = round(STALE_WATCH * S)  # [ns]
    with in_process(MasterNode, tmp_path, domain, {'run.mode': 'realtime'}) as (node, out):
        assert tick in [timer.timer_period_ns for timer in node.timers]  # the watch
        clock = node.get_clock()
        last = S + 3 * T_EXP  # [ns] the last period every input came for
        for k in range(1, 4):
            t = S + k * T_EXP
            clock.set_ros_time_override(RosTime(nanoseconds=t))
            heading = Imu()
            heading.header.stamp = to_stamp(t)
            heading.orientation = quaternion(math.pi / 2)
            node.on_line(vector3_stamped(t, 0.002, 0.0, 0.01))
            node.on_heading(heading)
            for i in (1, 2, 3):
                node.on_speed(i, joint_state(t, [topics.WHEEL_NAMES[i - 1]], velocity=[0.1]))
        assert [stamp_ns(c.header.stamp) for c in drain(out, topics.COMMANDS)] == [
            S + k * T_EXP for k in range(1, 4)]
        for t in range(last + tick, last + 7 * T_EXP, tick):  # nothing comes any more
            clock.set_ros_time_override(RosTime(nanoseconds=t))
            node.check_stale()
        commands = drain(out, topics.COMMANDS)
        first = last + node.stale_ns + tick  # the first watch past the stale limit
        assert [stamp_ns(c.header.stamp) for c in commands] == list(
            range(first, last + 7 * T_EXP, T_EXP))
        assert any(e != 0.0 for e in commands[0].effort), commands[0]
        assert all(e == 0.0 for c in commands[1:] for e in c.effort), commands


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_node_exits_cleanly_on_signals(start_node, probe, sig):
    proc = start_node('compass')
    pub = probe.publisher(MagneticField, topics.MAG, qos.SENSOR)
    probe.wait_for_subscribers(pub)
    proc.proc.send_signal(sig)
    assert proc.proc.wait(timeout=5) == 0
    proc.stopped_by_us = True


@pytest.mark.parametrize(('text', 'line'), [
    ('servo: {mode: torque}', 'servo.mode: must be one of voltage, velocity'),
    ('servo: {kp: -2.0}', 'servo.kp: must be in [0, 10000] V s/rad, got -2.0'),  # out of range
    ('servo: {stale_periods: many}', 'servo.stale_periods: must be an integer, got many'),
    ('servo: [kp', '--params-file: '),  # no YAML
    (None, '--params-file: cannot read '),  # no file
    ('!/**:\n  ros__parameters:\n    use_sim_time: maybe\n',  # rclpy's own parameter
     "use_sim_time: Trying to set parameter 'use_sim_time' to 'maybe'"),
    *[(f'!{whole}', '--params-file: ') for whole in (  # YAML, but not a parameters file
        '[1, 2]', '42', '/**:\n  ros__parameters: 5\n', '/**:\n  ros__parameters:\n', '/**: 1\n')],
])
def test_bad_parameter_exits_2_naming_it_in_one_line(start_node, tmp_path, text, line):
    bad = tmp_path / 'bad.yaml'
    whole = text is not None and text.startswith('!')  # the whole file, alone
    if whole:
        bad.write_text(text[1:])
    elif text is not None:
        bad.write_text(f'/**:\n  ros__parameters:\n    {text}\n')
    proc = start_node('wheel_servo', '-p', 'wheel:=2', config=(bad,) if whole else (PAPER, bad))
    assert proc.proc.wait(timeout=20) == 2
    proc.stopped_by_us = True
    lines = proc.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'wheel_servo: error: {line}'), lines


NODE_MODULES = sorted(p.stem for p in (REPO / 'omp_nodes').glob('*.py') if p.stem != '__init__')


@pytest.mark.parametrize('module', NODE_MODULES)
def test_a_node_runs_as_a_module(module, tmp_path):
    """``python -m omp_nodes.<node>`` runs the node: here up to its refusal of a bad file."""
    bad = tmp_path / 'bad.yaml'
    bad.write_text('[1, 2]\n')
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}
    proc = subprocess.run([sys.executable, '-m', f'omp_nodes.{module}', '--ros-args',
                           '--params-file', str(bad)], capture_output=True, text=True, env=env,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count('\n') == 1 and ': error: ' in proc.stderr


@pytest.mark.parametrize('name, value, reason', [
    ('compass.noise_std', -1.0, 'out of range'),  # refused by the descriptor's FloatingPointRange
    ('compass.resolution', 0.0, 'out of range'),
    ('compass.bias', float('nan'), ''),
])
def test_invalid_set_parameters_is_refused_and_the_old_value_stays(
        start_node, probe, name, value, reason):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    start_node('compass')
    set_client = probe.node.create_client(SetParameters, '/compass/set_parameters')
    get_client = probe.node.create_client(GetParameters, '/compass/get_parameters')
    wait_until(
        lambda: set_client.service_is_ready() and get_client.service_is_ready(), 20,
        'parameter services')

    def call(client, request):
        """
        Call the service and return the answer.

        Asked again if it is lost (the reply can go out before the server has matched the client's
        reader, just after discovery).
        """
        for _ in range(3):
            future = client.call_async(request)
            deadline = time.monotonic() + 5.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f'no answer from {client.srv_name} after 3 tries')

    before = call(get_client, GetParameters.Request(names=[name])).values[0].double_value
    request = SetParameters.Request(parameters=[ParameterMsg(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    result = call(set_client, request).results[0]
    assert not result.successful and reason in result.reason and result.reason
    assert call(get_client, GetParameters.Request(names=[name])).values[0].double_value == before


def test_line_detector_reports_the_line_lost_on_diagnostics(start_node, probe):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    start_node('line_detector')
    diags = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
    pub = probe.publisher(Image, topics.IMAGE, qos.SENSOR)
    probe.wait_for_subscribers(pub)
    # the detector says the line lost once (reliable): its publisher must have matched ours
    probe.wait_matched_by('line_detector', (topics.DIAGNOSTICS,), kind='pub')
    probe.wait_matched_by('line_detector', (topics.IMAGE,))
    blank = np.full((121, 235), 200, np.uint8)
    sent = []
    for k in range(1, 200):  # distinct frames without a line until the (reliable) diagnostic comes
        sent.append(k * S)
        pub.publish(image_to_msg(blank, k * S, 'camera'))
        time.sleep(0.05)
        if diags:
            break
    wait_until(lambda: diags, 5, 'a diagnostic')
    status = diags[0].status[0]
    assert (
        status.level == DiagnosticStatus.WARN
        and status.message == 'line lost (2 frames without it)'
    )
    assert stamp_ns(diags[0].header.stamp) in sent[1:]  # at the second frame without a line it saw


def test_realtime_master_stops_on_stale_inputs_and_says_which(start_node, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    master = RealtimeMaster(start_node, probe, tmp_path)
    cmds, diags, clock = master.cmds, master.diags, master.clock
    t0 = 2 * S
    master.period(t0)  # every input of the period, again until answered (best effort)
    assert any(e != 0.0 for e in cmds[-1].effort)  # driving
    for k in range(1, 240):  # sim time goes on, the inputs do not
        clock.publish(Clock(clock=to_stamp(t0 + k * 5_000_000)))
        time.sleep(0.005)
    wait_until(
        lambda: any(d.status[0].level == DiagnosticStatus.WARN for d in diags), 5,
        'a stale diagnostic')
    warn = next(d.status[0] for d in diags if d.status[0].level == DiagnosticStatus.WARN)
    assert warn.message == 'stopped: camera stale'
    stopped = sorted((c for c in cmds if stamp_ns(c.header.stamp) > t0),
                     key=lambda c: stamp_ns(c.header.stamp))
    # a controlled stop on the model's prediction (the wheel speeds are stale too): braking
    # within the supply, then at rest by the model, 0 V
    braking = [i for i, c in enumerate(stopped) if any(c.effort)]
    assert braking == list(range(len(braking))) and len(stopped) > len(braking) + 2
    assert all(abs(e) <= 12.0 for c in stopped for e in c.effort)
    first = min(stamp_ns(c.header.stamp) for c in stopped)
    assert first - t0 <= 4 * 75_000_000  # within one check after 3 periods


def test_a_node_says_how_many_endpoints_dds_matched_to_each_of_its_own(probe, tmp_path, domain):
    """A subscription whose QoS the publisher cannot serve shows in the graph, never matched."""
    import json

    from omp_nodes.compass import CompassNode
    from std_srvs.srv import Trigger

    with in_process(CompassNode, tmp_path, domain) as (node, _):
        def heading_matches():
            response = node.on_matched_links(Trigger.Request(), Trigger.Response())
            links = {(kind, topic): n for kind, topic, n in json.loads(response.message)}
            assert ('sub', topics.MAG) in links  # its input too
            return links[('pub', topics.HEADING)]

        assert heading_matches() == 0
        probe.collect(Imu, topics.HEADING, qos.SENSOR)  # best effort, as offered: it matches
        wait_until(lambda: heading_matches() == 1, 20, 'the match')
        probe.collect(Imu, topics.HEADING, qos.RELIABLE)  # asks more than a sensor offers
        wait_until(lambda: node.count_subscribers(topics.HEADING) == 2, 20, 'the graph')
        time.sleep(1.0)  # time enough for a match that will not come
        assert heading_matches() == 1  # 1 of the 2 the graph shows: a supervisor would wait
