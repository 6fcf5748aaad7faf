"""
The master on a robot that is not ours: odometry in, /cmd_vel out.

A holonomic base of the test's own (the kind a Robotino or ros2_controllers' omni drive is
to the master): its body velocity follows the last /cmd_vel through a first-order lag, and it
publishes its pose on /odom and the graph's /clock, period by period, each once the master
has answered the last. The master process, fed from /odom, must bring it onto the paths.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from helpers import EXPERIMENT, PAPER, REPO
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
import numpy as np
from omp_control.config import config_from_parameters, read_parameters, write_parameters
from omp_control.model import body_to_world, wrap_angle
from omp_control.paths import ReferenceGenerator
from omp_ros import qos, topics
from omp_ros.msgs import odometry, stamp_ns, to_stamp
import pytest
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.nodes  # node processes over DDS

S = 1_000_000_000
LAG = 0.2  # [s] the base's velocity lag behind /cmd_vel
STEP = 0.001  # [s] its integration step


class LaggingBase:
    """A holonomic base: body velocity v' = (v_cmd - v) / LAG; the pose integrates it."""

    def __init__(self, pose):
        self.pose = np.array(pose, dtype=float)  # [m, m, rad] in odom
        self.v = np.zeros(3)  # [m/s, m/s, rad/s] body frame

    def advance(self, command, duration: float) -> None:
        for _ in range(round(duration / STEP)):
            self.v += (np.asarray(command) - self.v) * (STEP / LAG)
            vx, vy = body_to_world(self.pose[2], self.v[0], self.v[1])
            self.pose += STEP * np.array([vx, vy, self.v[2]])

    def world_twist(self):
        return (*body_to_world(self.pose[2], self.v[0], self.v[1]), self.v[2])


def drive(probe, cfg, base, periods: int, each_period=None):
    """
    Run the lockstep exchange: /clock and /odom of period k out, /cmd_vel of k back.

    ``each_period(k)`` runs after the clock of period k is out.
    """
    clock = probe.publisher(Clock, topics.CLOCK, 10)
    odom = probe.publisher(Odometry, topics.WHEEL_ODOM, qos.RELIABLE)
    twists = probe.collect(TwistStamped, topics.CMD_VEL, qos.RELIABLE)
    probe.wait_for_subscribers(odom)
    start = round(cfg.params['run.clock_start'] * S)
    T = round(cfg.period * S)
    poses = []
    for k in range(periods):
        stamp = start + k * T
        tick = Clock()
        tick.clock = to_stamp(stamp)

        clock.publish(tick)  # the clock first: the master checks stamps against it
        if each_period is not None:
            each_period(k)

        def answered(box, stamp=stamp):
            return any(stamp_ns(m.header.stamp) == stamp for m in box)
        probe.exchange(odom, odometry(stamp, base.pose, base.world_twist()), twists, answered,
                       every=0.5)
        cmd = next(m for m in twists if stamp_ns(m.header.stamp) == stamp)
        assert cmd.header.frame_id == topics.BASE_FRAME
        poses.append(base.pose.copy())
        base.advance((cmd.twist.linear.x, cmd.twist.linear.y, cmd.twist.angular.z), cfg.period)
    return np.array(poses)


@pytest.mark.parametrize('track, seconds', [(None, 20.0), ('track_figure_eight.yaml', 25.0)])
def test_the_master_brings_a_base_of_its_own_onto_the_path(
        start_node, probe, tmp_path, track, seconds):
    files = [PAPER, EXPERIMENT] + ([REPO / 'config' / track] if track else [])
    overrides = {'master.error_source': 'odometry', 'master.cmd_vel': 'alpha'}
    write_parameters(tmp_path / 'robot.yaml', overrides)
    cfg = config_from_parameters({**read_parameters(files), **overrides})
    proc = start_node('backstepping_master', config=(*files, tmp_path / 'robot.yaml'))
    base = LaggingBase(cfg.params['initial.pose'])
    poses = drive(probe, cfg, base, round(seconds / cfg.period))
    t = np.arange(len(poses)) * cfg.period
    x_r = ReferenceGenerator(cfg.path, cfg.v_R, cfg.s0).at(t).x_r
    err = poses - x_r
    err[:, 2] = wrap_angle(err[:, 2])
    assert np.abs(err[0, :2]).max() > 0.02  # it starts centimetres off
    late = t >= seconds - 10.0
    assert np.abs(err[late, :2]).max() < 1e-3, np.abs(err[late]).max(axis=0)
    assert np.abs(err[late, 2]).max() < math.radians(1.0)
    assert proc.stop() == 0


def path_message(points, frame_id='odom'):
    msg = PathMsg()
    msg.header.frame_id = frame_id
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        msg.poses.append(pose)
    return msg


TH = np.linspace(0.0, 2.0 * math.pi, 61)
SHIFTED = np.column_stack([0.02 + 0.32 * np.cos(TH), 0.32 * np.sin(TH)])  # 2 cm over, 2 cm out
BAD = {  # what each refusal names
    'empty': path_message([]),
    'too short': path_message([(0.3, 0.0)]),
    'non-finite': path_message([(0.3, 0.0), (math.nan, 0.1), (0.2, 0.2)]),
    "frame 'map'": path_message(SHIFTED, 'map'),
    'self-intersecting': path_message([(0, 0), (1, 0), (1, 1), (0.5, -0.5)]),
}


def test_a_path_on_plan_mid_run_is_followed_and_bad_ones_refused(start_node, probe, tmp_path):
    overrides = {'master.error_source': 'odometry', 'master.cmd_vel': 'alpha'}
    write_parameters(tmp_path / 'robot.yaml', overrides)
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]), **overrides})
    proc = start_node('backstepping_master', config=(PAPER, EXPERIMENT, tmp_path / 'robot.yaml'))
    plan = probe.publisher(PathMsg, topics.PLAN, qos.RELIABLE)
    reports = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
    probe.wait_for_subscribers(plan)
    base = LaggingBase(cfg.params['initial.pose'])

    def planner(k):
        if k == 80:  # 6 s: on the paper's circle by now
            plan.publish(path_message(SHIFTED))
        if k == 160:
            for msg in BAD.values():
                plan.publish(msg)
    poses = drive(probe, cfg, base, 320, planner)
    said = [m.status[0].message for m in reports if m.status[0].name.endswith('plan')]
    assert said[0].startswith('following 61 poses') and 'closed' in said[0]
    assert len(said) == 1 + len(BAD)
    for reason, message in zip(BAD, said[1:]):
        assert message.startswith('refused: ' + reason) and 'old path kept' in message
    late = poses[-60:]  # the last 4.5 s: on the planned circle, whatever came after it
    assert np.abs(np.hypot(late[:, 0] - 0.02, late[:, 1]) - 0.32).max() < 1e-3
    assert proc.stop() == 0
