"""
backstepping_master: the master unit, running the control law ``controller.law`` picks.

Every control period it builds the errors and runs the law, then commands the three wheel
servos. The law is any of the six built in (the paper's backstepping of eq 20, the default;
computed_torque, sliding_mode, kinematic_p, mpc, mppi) or one registered as an
omp_backstepping.laws entry point (omp_control.laws); the node keeps the paper's name for
its master.

master.error_source camera: waits for /camera/line, /compass/heading and /wheel_<i>/speed
(and /camera/line_curvature unless master.curvature_source is path) stamped for a period
(an exact-time synchroniser; run.mode realtime: at most INPUT_DEADLINE of wall time after
the camera frame, then it acts with the latest heading and speeds), e_p by eq 25, x2 by
eq 6. ground_truth: acts on /ground_truth/odom; odometry: on /odom (nav_msgs/Odometry from
any robot's odometry or localisation, in the path's frame). Either way it follows the latest
nav_msgs/Path on /plan (omp_control.plan: a spline through its poses, taken over smoothly
within master.plan_blend); a path it cannot follow is refused on /diagnostics with the reason,
and the old one kept.

It publishes with that stamp /wheel_commands (sensor_msgs/JointState: effort = u [V] in voltage
mode, velocity = the wheel speeds of alpha [rad/s] in velocity mode), with master.cmd_vel alpha
or reached /cmd_vel (geometry_msgs/TwistStamped in base_link: alpha of eq 12, or what its
voltages reach over the period; zero while stopped), and its internals /master/e_p, /master/e_b
(the law's velocity error), /master/lyapunov (V1, V2: for backstepping the Lyapunov functions
of eqs 14 and 16, for the other laws a measure of the errors) and, in camera mode,
/master/arc_length (its along-track estimate; geometry_msgs/Vector3Stamped). On /diagnostics
(``backstepping_master: periods``) every second they change and at the stop: the periods
(frames or poses) had, how many got no command in time (never answered, or answered more than
a period after their stamp: late).

Line lost: a controlled stop after master.line_lost_frames frames (braking to rest within the
supply, then 0 V: omp_control.stop), back with hysteresis (omp_control.master). Realtime: a
controlled stop while the camera, the compass or a wheel speed is older than
master.stale_periods periods (on the model's prediction of the wheel speeds when those are
stale), from the first STALE_WATCH of sim time past that age and then a period apart (the
brake's period), back on fresh data; said on /diagnostics by the wall time too when nothing
comes at all, /clock included (a link to the platform down). Each stop and resumption is
reported on /diagnostics naming the cause. Inputs stamped for a period already answered get
the same answer again. A clock jump (back, or ahead by more than a period and
CLOCK_TOLERANCE) starts everything that depends on time over (the synchroniser, the stale
watch, the line watch, the brake, the along-track estimate: omp_control.master restart), said
on /diagnostics.
Malformed, non-finite or implausible inputs are counted and dropped: a line further than
LINE_RANGE, an orientation that is no unit quaternion, a stamp that is no time or more than
omp_ros.msgs.CLOCK_TOLERANCE off the clock; every input is taken as its bytes, so that bytes
that are no message (an Odometry or a Path too) are counted as well.

A lifecycle (managed) node: with master.managed it drives only once configured and activated
(~/change_state; omp-launch does both before the plant starts), and while it is not active it
answers every period with the controlled stop (INACTIVE on /diagnostics): deactivating it
stops the platform as a stale input does. A transition its state has not (deactivating it
unconfigured) is refused, success false and the state kept, as rclcpp_lifecycle does. Its
configuration is read at the start, so that a bad one ends it at once (exit 2); configuring
it only moves it on. Without master.managed it activates itself at the start.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from omp_control.config import control_config
from omp_control.errors import BadMessage, PlanRefused
from omp_control.master import BacksteppingMaster, MasterOutput, stale_input
from omp_control.model import wheel_rates
from omp_control.parameters import MASTER_NODE, read_by
from omp_control.sync import ExactTimeSync
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import (
    checked_finite, checked_yaw, decode_imu, decode_vector3_stamped, deserialized, diagnostic,
    JointStateBytes, odometry_state, period_report, received_stamp, to_stamp,
    vector3_stamped_bytes)
from omp_ros.node import OmpNode
from omp_ros.runner import run
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import Imu, JointState

# [s] wall: realtime, how long a camera frame waits for its period's other inputs
INPUT_DEADLINE = 0.01
# [s] sim time: realtime, how often it looks for an input gone stale (each /clock by default)
STALE_WATCH = 0.005
# [m, m, rad] largest |e1|, |e2|, |e3| a camera under the platform sees
LINE_RANGE = (1.0, 1.0, math.pi)
KAPPA_RANGE = 1000.0  # [1/m] largest line curvature a camera sees (a 1 mm radius)
REPORT_PERIOD = 1.0  # [s] wall: the period counts on /diagnostics, when they changed
LAST_WORD_WAIT = 0.2  # [s] wall: at most this long for the last counts to be acknowledged
CAMERA_INPUTS = ('line', 'heading', 'w1', 'w2', 'w3')  # what one camera-mode period needs
INACTIVE = 'not active'  # the stop's reason while the lifecycle node is not active


def none_detected(v) -> bool:
    """Whether a detector's Vector3 reports nothing found: all three +inf (REP 117)."""
    return all(math.isinf(c) and c > 0 for c in (v.x, v.y, v.z))


class MasterNode(LifecycleNodeMixin, OmpNode):
    NAME = MASTER_NODE

    def __init__(self, **options):
        OmpNode.__init__(self, **options)
        LifecycleNodeMixin.__init__(self)
        # ~/change_state answered by on_change_state first: rclpy's raises on a transition
        # the state has not, which would end the process
        self._take_transition = self._service_change_state.callback
        self._service_change_state.callback = self.on_change_state
        self.active = False  # the lifecycle state is active: the law drives
        self.cfg = control_config(declare(self, read_by(MASTER_NODE)))
        self.core = BacksteppingMaster(self.cfg)
        self.camera_mode = self.core.error_source == 'camera'
        self.lockstep = self.cfg.params['run.mode'] == 'lockstep'
        self.clock_start = round(self.cfg.params['run.clock_start'] * 1e9)
        self.stale_ns = self.cfg.params['master.stale_periods'] * round(self.cfg.period * 1e9)
        camera_curvature = self.core.curvature_source != 'path'
        self.sync_keys = CAMERA_INPUTS + (('kappa',) if camera_curvature else ())
        self.clock_step = round(self.cfg.period * 1e9)  # lockstep: /clock every period
        self.pub_cmd = self.create_publisher(JointState, topics.COMMANDS, qos.RELIABLE)
        self.wheel_states = JointStateBytes(topics.WHEEL_NAMES)  # /wheel_commands' bytes
        if self.core.cmd_vel != 'off':
            self.pub_twist = self.create_publisher(TwistStamped, topics.CMD_VEL, qos.RELIABLE)
        self.pub_ep = self.create_publisher(Vector3Stamped, topics.E_P, qos.RELIABLE)
        self.pub_eb = self.create_publisher(Vector3Stamped, topics.E_B, qos.RELIABLE)
        self.pub_v = self.create_publisher(Vector3Stamped, topics.LYAPUNOV, qos.RELIABLE)
        if self.camera_mode:
            self.pub_arc = self.create_publisher(Vector3Stamped, topics.ARC_LENGTH, qos.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.reported = ''  # the stop reason last reported ('' = driving)
        self.before_jump = 0  # [ns] the time the clock last jumped back from
        self.start_over()
        if self.camera_mode:
            self.subscribe_decoded(Vector3Stamped, topics.LINE, decode_vector3_stamped,
                                   self.on_line, qos.SENSOR, 'line')
            if camera_curvature:
                self.subscribe_decoded(Vector3Stamped, topics.LINE_CURVATURE,
                                       decode_vector3_stamped, self.on_curvature, qos.SENSOR,
                                       'line curvature')
            self.subscribe_decoded(Imu, topics.HEADING, decode_imu, self.on_heading, qos.SENSOR,
                                   'heading')
            self.subscribe_wheels(topics.wheel_speed, self.on_speed, qos.RELIABLE, 'wheel speed')
            if not self.lockstep:
                self.steady_timer(0.002, self.check_deadline)
                self.create_timer(STALE_WATCH, self.check_stale)  # sim time
                # [s] wall: the stale limit, for a clock that stops with the link (check_silent)
                self.stale_wall = self.stale_ns * 1e-9 / self.cfg.params['run.rate']
                self.steady_timer(self.cfg.period / self.cfg.params['run.rate'],
                                  self.check_silent)
        else:
            self.subscribe_decoded(Odometry, topics.pose_input(self.core.error_source),
                                   lambda data: deserialized(data, Odometry), self.on_odom,
                                   qos.RELIABLE, 'odometry')
            self.subscribe_decoded(PathMsg, topics.PLAN, lambda data: deserialized(data, PathMsg),
                                   self.on_plan, qos.RELIABLE, 'plan')
        self.plans_refused = 0
        # the periods: frames (camera) or poses had, answered, answered after their period
        self.frames = self.answered = self.late = 0
        self.period_counts = None  # last said
        self.steady_timer(REPORT_PERIOD, self.report_periods)
        if not self.cfg.params['master.managed']:
            self.trigger_configure()
            self.trigger_activate()

    def start_over(self) -> None:
        """Forget every input and period answered (at the start, and when the clock jumps)."""
        self.sync = ExactTimeSync(self.sync_keys, max_age=self.stale_ns)
        self.last: tuple[int, MasterOutput] | None = None  # the last period answered
        self.latest = {}  # realtime: the latest heading and speeds
        # realtime: (stamp, wall time) of a frame short of inputs
        self.waiting: tuple[int, float] | None = None
        self.heard = (0, math.inf)  # realtime: (stamp [ns], wall time [s]) of the latest input
        self.newest_frame = 0  # [ns] the stamp of the newest frame or pose had
        # realtime: latest of each
        self.stamps = {'camera': None, 'compass': None, 'wheel speeds': None}
        self.wheel_stamps: dict[str, int] = {}  # realtime: latest stamp of each wheel's speed
        self.stop_due: int | None = None  # realtime: [ns] the stale stop's next command

    def on_time_jump(self, before: int, after: int) -> None:
        """
        Start over on the new time: no input, period or estimate of the old one is used again.

        Said on /diagnostics; the servos have applied 0 V on the jump, and the master commands
        again on the first period whose inputs are all of the new time.
        """
        back = after < before
        if back:
            self.before_jump = max(self.before_jump, before)
        self.start_over()
        self.core.restart(back)
        self.reported = 'clock jumped'
        self.pub_diag.publish(diagnostic(
            after, 'backstepping_master: commands', False,
            f'stopped: clock jumped {"back" if back else "ahead"} '
            f'{abs(after - before) * 1e-9:.3f} s, started over'))

    # --- lifecycle --------------------------------------------------------------------------

    def on_change_state(self, request, response):
        """
        Take a transition asked on ~/change_state, or refuse one its state has not.

        Refused: success false and the state kept, as rclcpp_lifecycle answers (rclpy's
        LifecycleNodeMixin raises instead, an RCLError that ends the process). A transition
        named by its label is rclpy's to find (it refuses an unknown one itself).
        """
        transition = request.transition
        possible = [t[0] for t in self._state_machine.available_transitions]
        if not transition.label and transition.id not in possible:
            state = self._state_machine.current_state[1]
            self.get_logger().warn(f'transition {transition.id} refused: not one from {state}')
            response.success = False
            return response
        return self._take_transition(request, response)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        self.get_logger().info('active: the law drives')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Make the controlled stop from the next period on."""
        self.active = False
        self.get_logger().info(f'deactivated: the controlled stop ({INACTIVE})')
        return super().on_deactivate(state)

    # --- inputs ---------------------------------------------------------------------------

    def on_line(self, msg: Vector3Stamped) -> None:
        v = msg.vector
        try:
            stamp = received_stamp(self, msg)
            if none_detected(v):
                line = None  # no line in view
            else:
                line = checked_finite(v.x, v.y, v.z)
                if any(abs(e) > limit for e, limit in zip(line, LINE_RANGE)):
                    raise BadMessage(f"line {line} out of the camera's range {LINE_RANGE}")
        except BadMessage as err:
            return self.drop('line', err)
        self._input(stamp, 'line', line, trigger=True)

    def on_curvature(self, msg: Vector3Stamped) -> None:
        v = msg.vector
        try:
            stamp = received_stamp(self, msg)
            if none_detected(v):
                kappa = math.nan  # none measured
            else:
                kappa, _, _ = checked_finite(v.x, v.y, v.z)
                if abs(kappa) > KAPPA_RANGE:
                    raise BadMessage(f'line curvature {kappa} 1/m beyond {KAPPA_RANGE} 1/m')
        except BadMessage as err:
            return self.drop('line curvature', err)
        self._input(stamp, 'kappa', kappa)

    def on_heading(self, msg: Imu) -> None:
        q = msg.orientation
        try:
            stamp = received_stamp(self, msg)
            yaw = checked_yaw(q.x, q.y, q.z, q.w)
        except BadMessage as err:
            return self.drop('heading', err)
        self._input(stamp, 'heading', yaw)

    def on_speed(self, i: int, msg: JointState) -> None:
        try:
            if len(msg.velocity) != 1:
                raise BadMessage(f'wheel {i} speed: {len(msg.velocity)} values, expected 1')
            (speed,) = checked_finite(msg.velocity[0])
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('wheel speed', err)
        self._input(stamp, f'w{i}', speed)

    def on_odom(self, msg: Odometry) -> None:
        try:
            pose, twist = odometry_state(msg)
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('odometry', err)
        if self._repeat(stamp):
            return
        if not self.active:
            return self._answer(stamp, self.core.stopped(
                INACTIVE, wheel_rates(pose[2], *twist, self.cfg.platform)))
        self._answer(
            stamp, self.core.from_pose((stamp - self.clock_start) * 1e-9, pose, twist))

    def on_plan(self, msg: PathMsg) -> None:
        """Follow a planner's path from now on, or refuse it (the old one kept) saying why."""
        now = self.get_clock().now().nanoseconds
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        try:
            path = self.core.replan(max(now - self.clock_start, 0) * 1e-9, points,
                                    msg.header.frame_id, topics.ODOM_FRAME)
        except PlanRefused as err:
            self.plans_refused += 1
            self.get_logger().warn(f'plan refused ({self.plans_refused} so far): {err.reason}')
            self.pub_diag.publish(diagnostic(now, topics.PLAN_STATUS, False,
                                             f'refused: {err.reason}; the old path kept'))
            return
        self.pub_diag.publish(diagnostic(
            now, topics.PLAN_STATUS, True,
            f'following {len(points)} poses, {path.length:.3f} m'
            f"{', closed' if path.closed else ''}"))

    def _input(self, stamp: int, key: str, value, trigger: bool = False) -> None:
        if trigger:
            self._count_frame(stamp)
        if self._repeat(stamp) or (self.last is not None and stamp < self.last[0]):
            return
        if self.clock_step < stamp - self.now_ns() and \
                stamp <= self.before_jump:
            # of the time before the clock went back: answering it would hold the new time off
            return self.drop(key, BadMessage('stamped before the clock went back'))
        if key not in ('line', 'kappa'):
            self.latest[key] = value
        self.heard = (max(stamp, self.heard[0]), time.monotonic())
        if key in ('line', 'heading'):
            self.stamps['camera' if key == 'line' else 'compass'] = stamp
        else:  # the wheel speeds are as old as the oldest wheel's (a dead servo's goes stale)
            self.wheel_stamps[key] = max(stamp, self.wheel_stamps.get(key, stamp))
            if len(self.wheel_stamps) == 3:
                self.stamps['wheel speeds'] = min(self.wheel_stamps.values())
        inputs = self.sync.add(stamp, key, value)
        if inputs is not None:
            self.waiting = None
            self._compute(stamp, inputs)
        elif trigger and not self.lockstep:
            self.waiting = (stamp, time.monotonic())

    def check_stale(self) -> None:
        """
        Realtime: a controlled stop while an input is master.stale_periods periods old.

        Looked for every STALE_WATCH, so that the stop begins as the input goes stale rather
        than up to a period later; its commands go out a period apart from then (the brake
        plans each one for a period), on the grid of its first.
        """
        now = self.get_clock().now().nanoseconds
        if now == 0 or self.last is None:
            return  # not started
        cause = stale_input(now, self.stamps, self.stale_ns)
        if cause is None:
            self.stop_due = None
            return
        if self.stop_due is None:
            self.stop_due = now
        if now < self.stop_due:
            return
        self.stop_due += self.clock_step * (1 + (now - self.stop_due) // self.clock_step)
        fresh = stale_input(now, {'wheel speeds': self.stamps['wheel speeds']},
                            self.stale_ns) is None
        speeds = tuple(self.latest[f'w{i}'] for i in (1, 2, 3)) if fresh else None
        self._publish(now, self.core.stopped(f'{cause} stale', speeds))
        self._report(now, f'{cause} stale')

    def check_silent(self) -> None:
        """
        Realtime: say a stale input on /diagnostics while nothing comes at all, not even /clock.

        A link to the platform gone down takes the sensors and the clock with it: sim time
        stands still here and check_stale never sees an input grow old. The platform's servos
        stop it on their own watchdogs; this says so, with the inputs' ages carried on by the
        wall time since the latest came.
        """
        stamp, wall = self.heard
        age = time.monotonic() - wall
        if self.last is None or age < self.stale_wall:
            return
        now = stamp + round(age * self.cfg.params['run.rate'] * 1e9)
        cause = stale_input(now, self.stamps, self.stale_ns)
        if cause is not None:
            self._report(max(now, self.get_clock().now().nanoseconds), f'{cause} stale')

    def check_deadline(self) -> None:
        """
        Realtime: a camera frame whose other inputs are late acts with the latest ones.

        Unless one of them is stale (master.stale_periods old): then the controlled stop holds,
        as a dead wheel servo's speeds would otherwise drive the other two wheels on.
        """
        if self.waiting is None or time.monotonic() - self.waiting[1] < INPUT_DEADLINE:
            return
        stamp, _ = self.waiting
        self.waiting = None
        if stale_input(self.get_clock().now().nanoseconds, self.stamps,
                       self.stale_ns) is not None:
            return  # the latest of a stale input is no input: the stop (check_stale) holds
        group = self.sync.group(stamp)
        if all(k in self.latest for k in CAMERA_INPUTS if k != 'line') and group is not None:
            self._compute(stamp, {**self.latest, 'line': group['line'],
                                  'kappa': group.get('kappa', math.nan)})

    def _compute(self, stamp: int, v: dict) -> None:
        self.sync.discard_through(stamp)
        if not self.active:
            return self._answer(stamp, self.core.stopped(INACTIVE, (v['w1'], v['w2'], v['w3'])))
        self._answer(
            stamp, self.core.from_camera(v['line'], v['heading'], (v['w1'], v['w2'], v['w3']),
                                         v.get('kappa', math.nan)))

    def _repeat(self, stamp: int) -> bool:
        """
        Tell whether an input is of the period just answered, answering it again in lockstep.

        Lockstep: the plant sent the frame again, so the same answer goes out again; realtime:
        a late input of that period, with nothing to do.
        """
        if self.last is not None and stamp == self.last[0]:
            if self.lockstep:
                self._publish(*self.last)
            return True
        return False

    def _count_frame(self, stamp: int) -> None:
        if stamp > self.newest_frame:
            self.frames, self.newest_frame = self.frames + 1, stamp

    def report_periods(self, always: bool = False) -> None:
        """
        Say on /diagnostics how many periods got no command in time (when that changed).

        A period is a frame (camera) or pose had; it missed if never answered or answered when
        the clock was more than a period past its stamp (late).
        """
        counts = (self.frames, max(self.frames - self.answered + self.late, 0), self.late)
        if counts != self.period_counts or always:
            self.period_counts = counts
            self.pub_diag.publish(period_report(
                max(self.get_clock().now().nanoseconds, 1), self.get_name(), *counts))

    def stop_safe(self) -> None:
        """Say the period counts a last time, and see them arrive."""
        self.report_periods(always=True)
        self.pub_diag.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))

    # --- outputs ----------------------------------------------------------------------------

    def _answer(self, stamp: int, out: MasterOutput) -> None:
        if not self.camera_mode:
            self._count_frame(stamp)
        self.answered += 1
        self.late += self.now_ns() - stamp > self.clock_step
        self.last = (stamp, out)
        self._publish(stamp, out)
        self._report(stamp, out.reason)

    def _report(self, stamp: int, reason: str) -> None:
        """Publish a diagnostic when the master stops (naming the cause) or drives again."""
        if reason != self.reported:
            self.reported = reason
            self.pub_diag.publish(diagnostic(stamp, 'backstepping_master: commands', not reason,
                                             f'stopped: {reason}' if reason else 'driving'))

    def _publish(self, stamp: int, out: MasterOutput) -> None:
        field = 'effort' if self.core.servo_mode == 'voltage' else 'velocity'
        self.pub_cmd.publish(self.wheel_states.encode(stamp, **{field: out.command}))
        if self.core.cmd_vel != 'off':
            twist = TwistStamped()
            twist.header.stamp, twist.header.frame_id = to_stamp(stamp), topics.BASE_FRAME
            t = twist.twist
            t.linear.x, t.linear.y, t.angular.z = (float(v) for v in out.twist)
            self.pub_twist.publish(twist)
        if out.step is None:
            return
        self.pub_ep.publish(vector3_stamped_bytes(stamp, *out.step.e_p))
        self.pub_eb.publish(vector3_stamped_bytes(stamp, *out.step.e_b))
        self.pub_v.publish(vector3_stamped_bytes(stamp, out.step.V1, out.step.V2, 0.0))
        if self.camera_mode:
            along = self.core.along
            kappa = float(self.cfg.path.sample(along.s).curvature)
            self.pub_arc.publish(vector3_stamped_bytes(stamp, along.s, along.std, kappa))


def main(args=None):
    return run(MasterNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
