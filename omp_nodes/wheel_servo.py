"""
wheel_servo: one slave unit (parameter ``wheel``: 1, 2 or 3), owning one motor.

Subscribes /wheel_encoders (its wheel's angle) and /wheel_commands (its wheel's command:
effort = u_i [V] in voltage mode, velocity = setpoint [rad/s] in velocity mode). Publishes,
with the stamp of what it answers, /wheel_<i>/speed (velocity: the speed measured from the
encoder [rad/s], position: the encoder angle [rad]) and /wheel_<i>/voltage (effort: the
voltage it applies [V], the plant's input). Malformed or non-finite messages are counted
and dropped; on shutdown it applies 0 V. Watchdog (omp_control.servo): 0 V on the first
tick after its last valid command is servo.stale_periods control periods old; ticks are its
encoder readings and, in realtime, a sim-time timer every 5 ms. A clock jump (back, or
ahead by more than a period and omp_ros.msgs.CLOCK_TOLERANCE) applies 0 V at once, stamped
with the new time, and the servo starts over as at power-up: a watchdog whose clock went
back would otherwise never see the last command grow old. A command after its period is
late and dropped; the periods without a command in time are counted and said on /diagnostics
(``<node>: periods``, its values periods, missed, late) every second they change and at the
stop.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from omp_control.errors import BadMessage
from omp_control.parameters import read_by, SERVO_NODE
from omp_control.servo import ServoParams, WheelServo
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import checked_finite, joint_state, period_report, received_stamp
from omp_ros.node import OmpNode
from omp_ros.runner import run
from rclpy.duration import Duration
from sensor_msgs.msg import JointState

WATCHDOG_PERIOD = 0.005  # [s] sim time: realtime, the watchdog's timer
REPORT_PERIOD = 1.0  # [s] wall: the period counts on /diagnostics, when they changed
LAST_WORD_WAIT = 0.2  # [s] wall: at most this long for the last 0 V to be acknowledged


class WheelServoNode(OmpNode):
    NAME = SERVO_NODE

    def __init__(self):
        super().__init__()
        p = declare(self, read_by(SERVO_NODE))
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
        self.reported = None  # the period counts last said
        self.steady_timer(REPORT_PERIOD, self.report_periods)
        self.create_subscription(JointState, topics.ENCODERS, self.on_encoders, qos.RELIABLE)
        self.create_subscription(JointState, topics.COMMANDS, self.on_command, qos.RELIABLE)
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
        values = getattr(msg, field)
        if len(values) != 3:
            raise BadMessage(f'{field}: {len(values)} values, expected 3')
        if list(msg.name) and list(msg.name) != list(topics.WHEEL_NAMES):
            raise BadMessage(f'names {list(msg.name)}, expected {list(topics.WHEEL_NAMES)}')
        return checked_finite(values[self.index])[0]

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
            joint_state(stamp, (self.joint,), position=(angle,), velocity=(speed,)))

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
        self.pub_voltage.publish(joint_state(stamp, (self.joint,), effort=(voltage,)))

    def stop_safe(self) -> None:
        """Apply 0 V (a last message stamped just after the last command), and see it arrive."""
        self.publish_voltage(self.last_command_stamp + 1, 0.0)
        self.report_periods(always=True)
        # the process ends next: wait until the plant and the recorder have the 0 V
        self.pub_voltage.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))
        self.pub_diag.wait_for_all_acked(Duration(seconds=LAST_WORD_WAIT))


def main(args=None):
    return run(WheelServoNode, args)
