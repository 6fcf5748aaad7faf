"""
A clock that jumps: /clock going back (a replay restarted) or ahead, with a private /clock.

Every node notices through rclpy's time-jump callback and starts over what depends on time:
the servo applies 0 V and takes commands of the new time (its watchdog still cuts), the master
says so on /diagnostics and commands on the new time's inputs, never on the old ones.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from helpers import EXPERIMENT, in_process, PAPER, RealtimeMaster, wait_until
from omp_control.config import load_config, write_parameters
from omp_control.master import BacksteppingMaster
from omp_control.servo import ServoParams, WheelServo
from omp_nodes.wheel_servo import WATCHDOG_PERIOD
from omp_ros import qos, topics
from omp_ros.msgs import joint_state, stamp_ns, to_stamp, vector3_stamped
import pytest
from rclpy.clock import ClockType
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

S = 1_000_000_000  # [ns] a second
T = 75_000_000  # [ns] the experiment's period
TICK = round(WATCHDOG_PERIOD * 1e9)  # [ns] the servo's realtime watchdog timer
RESEND = 0.1  # [s] wall: how often a /clock not yet answered is sent again
CFG = load_config([PAPER, EXPERIMENT])


def wheels(stamp, **fields):
    return joint_state(stamp, topics.WHEEL_NAMES, **fields)


def clock_until(pub, t: int, answered, timeout: float, what: str) -> None:
    """
    Publish /clock at t [ns] again every RESEND until ``answered()``.

    The nodes take /clock best effort (rclpy's time source): one message may be lost, and a
    jump sent once may never be seen. Sent again, the same time is no jump again.
    """
    deadline = time.monotonic() + timeout
    while not answered():
        assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
        pub.publish(Clock(clock=to_stamp(t)))
        end = time.monotonic() + RESEND
        while time.monotonic() < end and not answered():
            time.sleep(0.01)


def test_a_restarted_servo_applies_0_v_and_takes_commands_of_the_new_time():
    servo = WheelServo(ServoParams('voltage', 0.0, 0.0, 12.0, stale_after=4 * T * 1e-9))
    servo.measure(10 * S, 0.0)
    servo.tick(10 * S)
    assert servo.apply(10 * S, 5.0) == 5.0
    servo.restart()  # the clock went back to 2 s
    assert servo.voltage == 0.0 and servo.now is None
    assert servo.apply(10 * S, 5.0) is None  # no clock of the new time yet
    servo.tick(2 * S)
    assert servo.apply(2 * S, 3.0) == 3.0  # the new time's command, though older
    assert servo.tick(2 * S + 5 * T)  # and its watchdog still cuts
    assert servo.voltage == 0.0


@pytest.mark.parametrize('back', [True, False])
def test_the_master_core_restarts_its_along_track_estimate(back):
    core = BacksteppingMaster(CFG)
    for _ in range(40):
        core.from_camera((0.001, 0.002, 0.01), 1.6, (4.0, -2.0, -2.0))
    s, P0 = core.along.s, core.along_params.P0
    assert s != CFG.s0 and core.along.P < P0
    core.restart(back)
    assert core.along.s == (CFG.s0 if back else s) and core.along.P == P0
    assert core.last_line is None  # no line until one is seen
    assert core.from_camera(None, 1.6, (0.0, 0.0, 0.0)).reason == 'line lost'


@pytest.mark.parametrize('node', ['compass', 'plant_sim'], ids=['sim time', 'system time'])
def test_now_ns_is_the_time_rclpy_now_gives(tmp_path, domain, node):
    from omp_nodes.compass import CompassNode
    from omp_nodes.plant_sim import PlantSimNode

    node_class = CompassNode if node == 'compass' else PlantSimNode
    with in_process(node_class, tmp_path, domain, {'run.autostart': False}) as (node, _):
        clock = node.get_clock()
        if clock.ros_time_is_active:  # sim time: unset (0), then as /clock sets it
            assert node.now_ns() == clock.now().nanoseconds == 0
            for t in (S, 2 * S + 5 * T, S + 1):
                clock.set_ros_time_override(Time(nanoseconds=t, clock_type=ClockType.ROS_TIME))
                assert node.now_ns() == clock.now().nanoseconds == t
        else:  # the plant's own clock: the system's, read between two of rclpy's
            for _ in range(3):
                before = clock.now().nanoseconds
                now = node.now_ns()
                assert before <= now <= clock.now().nanoseconds


def test_a_master_node_drops_inputs_stamped_before_the_clock_went_back(tmp_path, domain):
    from omp_nodes.backstepping_master import MasterNode

    with in_process(MasterNode, tmp_path, domain, {'run.mode': 'realtime'}) as (node, out):
        node.before_jump = 3 * S
        node.get_clock().set_ros_time_override(
            Time(nanoseconds=2 * S, clock_type=ClockType.ROS_TIME))
        # within the clock's tolerance, but more than a period ahead: of the old time
        node.on_line(vector3_stamped(2 * S + 5 * T, 0.001, 0.002, 0.01))
        assert node.dropped == 1 and len(node.sync) == 0
        node.on_line(vector3_stamped(2 * S, 0.001, 0.002, 0.01))  # of the new time
        assert node.dropped == 1 and len(node.sync) == 1


@pytest.mark.nodes
@pytest.mark.parametrize('jump', [-3 * S, 5 * S], ids=['back', 'ahead'])
def test_a_servo_on_a_jumping_clock_stops_and_follows_the_new_time(
        start_node, probe, tmp_path, jump):
    realtime = tmp_path / 'realtime.yaml'
    write_parameters(realtime, {'run.mode': 'realtime'})
    start_node('wheel_servo', '-p', 'wheel:=1', name='wheel_servo_1',
               config=(PAPER, EXPERIMENT, realtime))
    volts = probe.collect(JointState, topics.wheel_voltage(1), qos.RELIABLE)
    clock = probe.publisher(Clock, topics.CLOCK, 10)
    enc = probe.publisher(JointState, topics.ENCODERS, qos.RELIABLE)
    cmd = probe.publisher(JointState, topics.COMMANDS, qos.RELIABLE)
    for p in (clock, enc, cmd):
        probe.wait_for_subscribers(p)
    # the first /clock it takes must be t0's: a later one would be its clock's start, no jump
    probe.wait_matched_by('wheel_servo', (topics.CLOCK, topics.ENCODERS, topics.COMMANDS))

    def drive(t, volt):
        """Send the clock, a reading and a command at t until the servo applies ``volt``."""
        deadline = time.monotonic() + 15
        while not any(stamp_ns(v.header.stamp) == t and v.effort[0] == volt for v in volts):
            assert time.monotonic() < deadline, f'no {volt} V at {t} ns'
            clock.publish(Clock(clock=to_stamp(t)))
            enc.publish(wheels(t, position=[0.0, 0.0, 0.0]))
            cmd.publish(wheels(t, effort=[volt, 0.0, 0.0]))
            time.sleep(0.1)

    t0 = 10 * S
    drive(t0, 4.0)
    t1 = t0 + jump
    n = len(volts)
    clock_until(clock, t1, lambda: any(stamp_ns(v.header.stamp) == t1 for v in volts[n:]), 10,
                'the jump')
    assert [v.effort[0] for v in volts[n:] if stamp_ns(v.header.stamp) == t1] == [0.0]
    cmd.publish(wheels(t0 + T, effort=[6.0, 0.0, 0.0]))  # of the old time: never applied
    drive(t1 + T, 2.0)  # the new time's command is followed
    assert all(v.effort[0] != 6.0 for v in volts)
    n = len(volts)
    # the new time goes on, no command comes: the watchdog cuts. A /clock each timer tick: one
    # lost (best effort) delays the cut by a tick, not by a period
    for t in range(t1 + 2 * T, t1 + 12 * T, TICK):
        clock.publish(Clock(clock=to_stamp(t)))
        time.sleep(0.01)
    wait_until(lambda: any(v.effort[0] == 0.0 for v in volts[n:]), 10, "the watchdog's 0 V")
    cut = min(stamp_ns(v.header.stamp) for v in volts[n:] if v.effort[0] == 0.0)
    assert cut - (t1 + T) <= 5 * T


@pytest.mark.nodes
def test_a_master_on_a_clock_gone_back_says_so_and_commands_on_the_new_time(
        start_node, probe, tmp_path):
    master = RealtimeMaster(start_node, probe, tmp_path)
    cmds, diags = master.cmds, master.diags
    t0 = 20 * S
    master.period(t0)
    assert any(e != 0.0 for e in cmds[-1].effort)  # driving
    t1 = 4 * S  # the replay restarted

    def said():  # the master's word on its commands (a stale input may come before the jump)
        return [d.status[0] for d in diags
                if d.status[0].name == 'backstepping_master: commands']

    clock_until(master.clock, t1, lambda: any('clock' in d.message for d in said()), 10,
                'the jump on /diagnostics')
    jump = next(d for d in said() if 'clock' in d.message)
    assert jump.level == DiagnosticStatus.WARN
    assert jump.message == 'stopped: clock jumped back 16.000 s, started over'
    master.period(t1 + T)  # not frozen by the old time's last period
    new = [c for c in cmds if stamp_ns(c.header.stamp) == t1 + T]
    assert all(math.isfinite(e) for e in new[0].effort) and any(new[0].effort)
    wait_until(lambda: said()[-1].message == 'driving', 5, 'driving again')
