"""
wheel_servo: one slave unit (parameter ``wheel``: 1, 2 or 3), owning one motor.

servo.interface topics (the paper's slaves): subscribes /wheel_encoders (its wheel's angle)
and /wheel_commands (its wheel's command: effort = u_i [V] in voltage mode, velocity =
setpoint [rad/s] in velocity mode). Publishes, with the stamp of what it answers,
/wheel_<i>/speed (velocity: the speed measured from the encoder [rad/s], position: the
encoder angle [rad]) and /wheel_<i>/voltage (effort: the voltage it applies [V], the plant's
input). Malformed or non-finite messages are counted and dropped; on shutdown it applies 0 V.
Watchdog (omp_control.servo): 0 V on the first tick after its last valid command is
servo.stale_periods control periods old; ticks are its encoder readings and, in realtime, a
sim-time timer every 5 ms. A clock jump (back, or ahead by more than a period and
omp_ros.msgs.CLOCK_TOLERANCE) applies 0 V at once, stamped with the new time, and the servo
starts over as at power-up: a watchdog whose clock went back would otherwise never see the
last command grow old. A command after its period is late and dropped; the periods without a
command in time are counted and said on /diagnostics (``<node>: periods``, its values
periods, missed, late) every second they change and at the stop.

servo.interface ros2_control (a robot whose motors ros2_control drives: docs/robot.md): one
wheel_servo, no ``wheel``, stands for the three. The robot's hardware loop runs the motor
control, and a forward command controller takes one std_msgs/Float64MultiArray for all its
joints at once, so the cut is here, between the master and the controller: the master stays
as it is, and this node passes each /wheel_commands on as one Float64MultiArray on
servo.command_topic, in servo.joints order (servo.command_interface velocity: the master's
wheel speeds [rad/s], servo.mode velocity; effort: its voltages u [V], servo.mode voltage),
and each /joint_states (the joint_state_broadcaster's, read by joint name) back as
/wheel_<i>/speed with its stamp. A /joint_states that is no JointState, is empty, lacks a
joint or its velocity, holds a non-finite value or is older than servo.stale_periods periods
is counted and dropped with its reason on /diagnostics (on each change of reason): no speeds
go out for it, so the master's wheel speeds go stale and it makes the controlled stop, as for
a dead servo. Each joint's command keeps the servo's watchdog and checks (omp_control.servo,
clipped to servo.max_speed or plant.u_max): the commands past their age, zeros go out on
the command topic, and zeros again on shutdown. A period's command goes out once: the
master's answer to a frame sent again is not passed on again. A forward command controller
holds its last command for ever: what stops the motors if this node dies is the robot's own
(its driver's timeout).
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from omp_control.errors import BadMessage, ConfigError
from omp_control.parameters import read_by, SERVO_NODE
from omp_control.servo import ServoParams, WheelServo
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import (
    checked_finite, decode_joint_state, diagnostic, joint_state, JointStateBytes, period_report,
    received_stamp)
from omp_ros.node import OmpNode
from omp_ros.runner import run
from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

WATCHDOG_PERIOD = 0.005  # [s] sim time: realtime, the watchdog's timer
REPORT_PERIOD = 1.0  # [s] wall: the period counts on /diagnostics, when they changed
LAST_WORD_WAIT = 0.2  # [s] wall: at most this long for the last 0 V to be acknowledged
#: servo.command_interface -> the servo.mode whose commands that interface takes
INTERFACE_MODE = {'velocity': 'velocity', 'effort': 'voltage'}
JOINTS_STATUS = 'wheel_servo: joint_states'  # its status on /diagnostics


class WheelServoNode(OmpNode):
    NAME = SERVO_NODE

    def __init__(self, **options):
        super().__init__(**options)
        p = declare(self, [s for s in read_by(SERVO_NODE) if s.name != 'wheel'])
        self.link = None  # servo.interface ros2_control: the one link to the controller
        if p['servo.interface'] == 'ros2_control':
            self.link = ControllerLink(self, p)
            if p['run.mode'] == 'realtime':
                self.create_timer(WATCHDOG_PERIOD, self.link.on_timer)  # sim time
            return
        p.update(declare(self, [s for s in read_by(SERVO_NODE) if s.name == 'wheel']))
        self.wheel = p['wheel']
        self.index = self.wheel - 1
        self.joint = topics.WHEEL_NAMES[self.index]
        self.servo = WheelServo(ServoParams.from_params(p))
        self.velocity_mode = self.servo.params.mode == 'velocity'
        self.last_command_stamp = 0
        self.clock_step = round(p['controller.period'] * 1e9)  # lockstep: /clock every period
        self.pub_speed = self.create_publisher(
            JointState, topics.wheel_speed(self.wheel), qos.RELIABLE)
        self.pub_voltage = self.create_publisher(
            JointState, topics.wheel_voltage(self.wheel), qos.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.wheel_state = JointStateBytes((self.joint,))  # its speeds' and voltages' bytes
        self.reported = None  # the period counts last said
        self.steady_timer(REPORT_PERIOD, self.report_periods)
        self.subscribe_decoded(JointState, topics.ENCODERS, decode_joint_state, self.on_encoders,
                               qos.RELIABLE, 'encoder reading')
        self.subscribe_decoded(JointState, topics.COMMANDS, decode_joint_state, self.on_command,
                               qos.RELIABLE, 'command')
        if p['run.mode'] == 'realtime':
            self.create_timer(WATCHDOG_PERIOD, self.on_timer)  # sim time

    def on_time_jump(self, before: int, after: int) -> None:
        self.servo.restart()
        self.last_command_stamp = after
        self.publish_voltage(after, 0.0)

    def on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if now > 0 and self.servo.tick(now):
            self.publish_voltage(now, 0.0)

    def _entry(self, msg: JointState, field: str) -> float:
        return checked_finite(wheel_entries(msg, field)[self.index])[0]

    def on_encoders(self, msg: JointState) -> None:
        try:
            angle = self._entry(msg, 'position')
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('encoder reading', err)
        speed = self.servo.measure(stamp, angle)
        if self.servo.tick(stamp):
            self.publish_voltage(stamp, 0.0)
        self.pub_speed.publish(
            self.wheel_state.encode(stamp, position=(angle,), velocity=(speed,)))

    def on_command(self, msg: JointState) -> None:
        try:
            command = self._entry(msg, 'velocity' if self.velocity_mode else 'effort')
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('command', err)
        voltage = self.servo.apply(stamp, command)
        if voltage is None:
            return self.drop('command', BadMessage(self.servo.refused))
        self.publish_voltage(stamp, voltage)
        self.last_command_stamp = max(self.last_command_stamp, stamp)

    def report_periods(self, always: bool = False) -> None:
        """Say on /diagnostics how many periods got no command in time (when that changed)."""
        s = self.servo
        counts = (s.periods, s.missed, s.late)
        if counts != self.reported or always:
            self.reported = counts
            self.pub_diag.publish(period_report(
                max(self.last_command_stamp, 1), self.get_name(), *counts))

    def publish_voltage(self, stamp: int, voltage: float) -> None:
        self.pub_voltage.publish(self.wheel_state.encode(stamp, effort=(voltage,)))

    def stop_safe(self) -> None:
        """Apply 0 V (a last message stamped just after the last command), and see it arrive."""
        if self.link is not None:
            return self.link.stop_safe()
        self.publish_voltage(self.last_command_stamp + 1, 0.0)
        self.report_periods(always=True)
        # the process ends next: wait until the plant and the recorder have the 0 V
        self.pub_voltage.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))
        self.pub_diag.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))


def wheel_entries(msg: JointState, field: str) -> list[float]:
    """Return the three entries of ``field`` of a /wheel_commands or /wheel_encoders."""
    values = getattr(msg, field)
    if len(values) != 3:
        raise BadMessage(f'{field}: {len(values)} values, expected 3')
    if list(msg.name) and list(msg.name) != list(topics.WHEEL_NAMES):
        raise BadMessage(f'names {list(msg.name)}, expected {list(topics.WHEEL_NAMES)}')
    return list(values)


def joint_readings(msg: JointState, joints) -> tuple[list[float] | None, list[float]]:
    """
    Return the positions [rad] (None if the message has none) and velocities [rad/s] of joints.

    In the order of ``joints``, read by name from a joint_state_broadcaster's JointState, which
    may name other joints too, in any order. BadMessage if it is empty, lacks a joint, has no
    velocities or other than one per name, or a value it gives is not finite.
    """
    names = list(msg.name)
    if not names:
        raise BadMessage('no joints (an empty message)')
    missing = [j for j in joints if j not in names]
    if missing:
        raise BadMessage(f"joint {missing[0]!r} missing (it names {', '.join(names)})")
    if len(msg.velocity) != len(names):
        raise BadMessage(f'{len(msg.velocity)} velocities for {len(names)} joints')
    rows = [names.index(j) for j in joints]
    velocity = list(checked_finite(*(msg.velocity[i] for i in rows)))
    if len(msg.position) != len(names):
        return None, velocity
    return list(checked_finite(*(msg.position[i] for i in rows))), velocity


class ControllerLink:
    """servo.interface ros2_control: the master's commands to the controller, its joints back."""

    def __init__(self, node: OmpNode, p: dict):
        self.node = node
        self.joints = tuple(p['servo.joints'])
        interface = p['servo.command_interface']
        if INTERFACE_MODE[interface] != p['servo.mode']:
            raise ConfigError('servo.command_interface', (
                f"{interface} takes the master's commands of servo.mode "
                f"{INTERFACE_MODE[interface]}, got servo.mode {p['servo.mode']}"))
        self.field = 'velocity' if interface == 'velocity' else 'effort'
        limit = p['servo.max_speed'] if interface == 'velocity' else p['plant.u_max']
        # each joint's watchdog and checks; the command passed on as it is, clipped to limit
        guard = ServoParams('voltage', 0.0, 0.0, limit,
                            p['servo.stale_periods'] * p['controller.period'])
        self.guards = [WheelServo(guard) for _ in self.joints]
        self.stale_ns = round(guard.stale_after * 1e9)
        try:
            self.pub_cmd = node.create_publisher(
                Float64MultiArray, p['servo.command_topic'], qos.RELIABLE)
        except InvalidTopicNameException as err:
            raise ConfigError('servo.command_topic', str(err).splitlines()[0]) from None
        self.pub_speed = [node.create_publisher(JointState, topics.wheel_speed(i), qos.RELIABLE)
                          for i in (1, 2, 3)]
        self.pub_diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.dropped = 0  # /joint_states dropped
        self.reported = ''  # the reason last reported on /diagnostics ('' = reading)
        self.last_command_stamp = 0
        node.create_subscription(JointState, topics.JOINT_STATES, self.on_joint_states_data,
                                 qos.RELIABLE, raw=True)
        node.subscribe_decoded(JointState, topics.COMMANDS, decode_joint_state, self.on_command,
                               qos.RELIABLE, 'command')

    def tick(self, now: int) -> None:
        """Run the watchdogs at ``now`` [ns]: zeros on the command topic once the commands age."""
        cut = [g.tick(now) for g in self.guards]
        if any(cut):
            self.publish_command([0.0] * len(self.joints))

    def on_timer(self) -> None:
        now = self.node.get_clock().now().nanoseconds
        if now > 0:
            self.tick(now)

    def on_joint_states_data(self, data: bytes) -> None:
        """Read a serialized /joint_states, or drop bytes that are none."""
        try:
            msg = decode_joint_state(data)
        except BadMessage as err:
            return self.refuse(err)
        self.on_joint_states(msg)

    def on_joint_states(self, msg: JointState) -> None:
        try:
            stamp = received_stamp(self.node, msg)
            positions, velocities = joint_readings(msg, self.joints)
            if self.node.get_clock().now().nanoseconds - stamp > self.stale_ns:
                raise BadMessage(f'stale: more than {self.stale_ns * 1e-9:g} s old')
        except BadMessage as err:
            return self.refuse(err)
        self.report(stamp, '')
        self.tick(stamp)
        for i, pub in enumerate(self.pub_speed):
            pub.publish(joint_state(stamp, (topics.WHEEL_NAMES[i],),
                                    position=() if positions is None else (positions[i],),
                                    velocity=(velocities[i],)))

    def refuse(self, err: BadMessage) -> None:
        """Count and drop a /joint_states, its reason on /diagnostics."""
        self.dropped += 1
        self.report(self.node.get_clock().now().nanoseconds, str(err))
        self.node.drop('joint states', err)

    def report(self, stamp: int, reason: str) -> None:
        """Say on /diagnostics when why /joint_states are dropped changes ('': they are not)."""
        if reason == self.reported:
            return
        self.reported = reason
        self.pub_diag.publish(diagnostic(
            stamp, JOINTS_STATUS, not reason,
            f'dropped ({self.dropped} so far): {reason}' if reason
            else f"reading {', '.join(self.joints)}"))

    def on_command(self, msg: JointState) -> None:
        try:
            commands = list(checked_finite(*wheel_entries(msg, self.field)))
            stamp = received_stamp(self.node, msg)
        except BadMessage as err:
            return self.node.drop('command', err)
        out = [g.apply(stamp, c) for g, c in zip(self.guards, commands)]
        refused = next((g.refused for g, v in zip(self.guards, out) if v is None), None)
        if refused is not None:
            return self.node.drop('command', BadMessage(refused))
        if stamp <= self.last_command_stamp:
            return  # a period's command sent again (lockstep): the controller has it
        self.publish_command(out)
        self.last_command_stamp = stamp

    def publish_command(self, values) -> None:
        self.pub_cmd.publish(Float64MultiArray(data=[float(v) for v in values]))

    def stop_safe(self) -> None:
        """Send zeros to the controller, and see them arrive."""
        self.publish_command([0.0] * len(self.joints))
        self.pub_cmd.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))


def main(args=None):
    return run(WheelServoNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
