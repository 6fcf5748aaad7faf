"""
A robot of the tests' own, written as a ros2_control system drives its motors.

The simulator's library stands for the hardware (omp_sim.plant: the platform of eq 9 and
its motors, the wheels' encoders in whole counts, the floor's camera and the magnetometer),
as a robot's driver wraps its own. Around it, what a ros2_control robot exposes:

* a joint_state_broadcaster look-alike: /joint_states every CONTROL_STEP, by joint name in
  an order of its own, with a joint that is no wheel among them (position [rad] from the
  encoders, velocity [rad/s] the drive's estimate over VELOCITY_WINDOW, effort [V] applied);
* a forward command controller look-alike on /<controller>/commands
  (std_msgs/Float64MultiArray, one value per joint in ``joints`` order, which is wheels 1, 2,
  3): ``command_interface`` velocity, a JointGroupVelocityController over the drive's PI
  velocity loop; effort, a JointGroupEffortController whose effort is the motor voltage.
  As upstream, it holds the last command until another comes, and ignores one of the wrong
  size;
* a camera driver: /camera/image_raw (camera.encoding, camera.width x camera.height) with
  /camera/camera_info, every control period, until ``camera_stop`` [s of the run];
* an IMU driver: sensor_msgs/Imu on /imu/data (the orientation) and sensor_msgs/MagneticField
  on /imu/mag, every control period;
* the clock: run.mode realtime, /clock every run.clock_period, paced to the wall clock times
  run.rate, the commands taken as they come; lockstep, as plant_sim's, each period's sensors
  (and /clock) out, then the command that answers them awaited (the frame sent again after
  run.resend_timeout of wall time) and held over the period. For the tests' measurement
  only, the true pose on /ground_truth/odom every period.

It reads the graph's parameters files as plant_sim does, and starts on its ~/start service
(std_srvs/Trigger) unless run.autostart. Run it as a node process:
``python test/robot_sim.py --ros-args --params-file ... -p controller:=... -p joints:=[...]``.
"""

from __future__ import annotations

from collections import deque
import threading
import time

from nav_msgs.msg import Odometry
import numpy as np
from omp_control.config import plant_config
from omp_control.parameters import PLANT_NODE, read_by
from omp_perception.camera import CameraParams
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import camera_info, image_to_msg, joint_state, odometry, quaternion, to_stamp
from omp_ros.node import OmpNode
from omp_ros.runner import run
from omp_sim.plant import PlantSimulator
from omp_sim.sensors import encoded, encoder_angle
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, MagneticField
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

CONTROL_STEP = 0.005  # [s] the controller manager's update period (a divisor of the period)
VELOCITY_WINDOW = 0.05  # [s] the drive's velocity: the encoder counts over this long
DRIVE_KP = 0.5  # [V s/rad] the drive's velocity loop, proportional gain
DRIVE_KI = 2.0  # [V/rad] and integral gain
OTHER_JOINT = 'camera_mount_joint'  # a joint of the robot that is no wheel
NEVER = 1e9  # [s] a camera that never stops
ROBOT_NAME = 'robot_sim'


class RobotSim(OmpNode):
    NAME = ROBOT_NAME
    runs_own_thread = True  # the hardware loop

    def __init__(self):
        super().__init__()
        self.set_parameters([Parameter('use_sim_time', value=False)])  # the clock's source
        self.cfg = plant_config(declare(self, read_by(PLANT_NODE)))
        p = self.cfg.params
        self.joints = list(self.declare_parameter(
            'joints', ['wheel_1', 'wheel_2', 'wheel_3']).value)
        controller = self.declare_parameter('controller', 'wheel_velocity_controller').value
        self.velocity = self.declare_parameter('command_interface', 'velocity').value == 'velocity'
        self.camera_stop = self.declare_parameter('camera_stop', NEVER).value  # [s]
        self.sim = PlantSimulator(self.cfg)
        self.camera = CameraParams.from_params(p)
        self.encoding = p['camera.encoding']
        self.control_steps = round(CONTROL_STEP / self.cfg.dt)
        self.window = round(VELOCITY_WINDOW / CONTROL_STEP)  # [control steps]
        self.readings = deque(maxlen=self.window + 1)  # (stamp, encoder angles)
        self.command = [0.0, 0.0, 0.0]  # the controller's: held until the next
        self.commands = 0  # commands taken so far
        self.answered = threading.Condition()  # lockstep: a command came
        self.u = (0.0, 0.0, 0.0)  # [V] the motors'
        self.speed = np.zeros(3)  # [rad/s] the drive's estimate
        self.integral = np.zeros(3)  # [rad] the velocity loops'
        self._halt = threading.Event()
        self._loop: threading.Thread | None = None
        # the broadcaster's order: not the controller's, with a joint that is no wheel
        self.broadcast = [self.joints[2], OTHER_JOINT, self.joints[0], self.joints[1]]
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, 10)
        self.pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, qos.RELIABLE)
        self.pub_image = self.create_publisher(Image, topics.IMAGE, qos.SENSOR)
        self.pub_info = self.create_publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR)
        self.pub_imu = self.create_publisher(Imu, topics.IMU, qos.SENSOR)
        self.pub_mag = self.create_publisher(MagneticField, topics.MAG, qos.SENSOR)
        self.pub_truth = self.create_publisher(Odometry, topics.ODOM, qos.RELIABLE)
        self.create_subscription(Float64MultiArray, f'/{controller}/commands', self.on_command,
                                 qos.RELIABLE)
        self.create_service(Trigger, '~/start', self.on_start)
        if p['run.autostart']:
            self.start()

    def on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) != len(self.joints):
            return self.get_logger().error(
                f'command of {len(msg.data)} values for {len(self.joints)} joints: ignored')
        with self.answered:
            self.command = list(msg.data)
            self.commands += 1
            self.answered.notify()

    def on_start(self, request, response):
        response.success = self._loop is None
        if response.success:
            self.start()
        return response

    def start(self) -> None:
        loop = self.realtime_loop if self.cfg.params['run.mode'] == 'realtime' else \
            self.lockstep_loop
        self._loop = threading.Thread(target=loop, name='robot', daemon=True)
        self._loop.start()

    def realtime_loop(self) -> None:
        """Integrate in plant steps paced to the wall clock; control, sensors and clock."""
        p, sim, dt = self.cfg.params, self.sim, self.cfg.dt
        clock_steps = max(1, round(p['run.clock_period'] / dt))
        end = round(self.cfg.duration / dt)
        wall0 = time.monotonic()
        while sim.steps < end and not self._halt.is_set():
            with self.answered:
                if sim.steps % self.control_steps == 0:
                    self.read()
                    self.drive()
                if sim.steps % self.cfg.substeps == 0:
                    self.publish_sensors()
                sim.advance(self.u, 1)
                if sim.steps % clock_steps == 0:
                    self.publish_clock()
            if sim.steps % self.control_steps == 0:  # also when behind: let commands in
                delay = wall0 + sim.steps * dt / p['run.rate'] - time.monotonic()
                time.sleep(max(delay, 0.0))

    def lockstep_loop(self) -> None:
        """Each period: the sensors out, its command awaited, the period integrated."""
        sim = self.sim
        end = round(self.cfg.duration / self.cfg.dt)
        while sim.steps < end and not self._halt.is_set():
            with self.answered:
                taken = self.commands
                self.publish_clock()
                self.read()
                self.publish_sensors()
                while self.commands == taken and not self._halt.is_set():
                    if not self.answered.wait(self.cfg.params['run.resend_timeout']):
                        self.publish_sensors()  # the same frame again
                for step in range(self.cfg.substeps):
                    if step % self.control_steps == 0:
                        if step:
                            self.read()
                        self.drive()
                    sim.advance(self.u, 1)

    def publish_clock(self) -> None:
        self.pub_clock.publish(Clock(clock=to_stamp(self.sim.stamp)))

    def read(self) -> None:
        """Read the joints and broadcast them: the controller manager's read, the broadcaster."""
        stamp = self.sim.stamp
        angles = np.array([encoder_angle(a, self.sim.cfg.params['encoder.counts_per_rev'])
                           for a in self.sim.wheel_angles])
        self.readings.append((stamp, angles))
        first_stamp, first = self.readings[0]
        self.speed = np.zeros(3) if stamp == first_stamp else (angles - first) / (
            (stamp - first_stamp) * 1e-9)
        rows = {j: i for i, j in enumerate(self.joints)}

        def column(values):
            return [0.0 if j == OTHER_JOINT else float(values[rows[j]]) for j in self.broadcast]
        self.pub_joints.publish(joint_state(stamp, self.broadcast, position=column(angles),
                                            velocity=column(self.speed), effort=column(self.u)))

    def drive(self) -> None:
        """Apply the controller's command to the motors: the controller manager's write."""
        if self.velocity:  # the drive's PI loop to the setpoint, with anti-windup at the supply
            error = np.array(self.command) - self.speed
            integral = self.integral + error * CONTROL_STEP
            raw = DRIVE_KP * error + DRIVE_KI * integral
            u = np.clip(raw, -self.cfg.u_max, self.cfg.u_max)
            self.integral = np.where(u == raw, integral, self.integral)
        else:
            u = np.clip(self.command, -self.cfg.u_max, self.cfg.u_max)
        self.u = tuple(float(v) for v in u)

    def publish_sensors(self) -> None:
        """Publish the camera's frame (until camera_stop), the IMU's and the true pose."""
        f = self.sim.frame()
        if self.sim.t < self.camera_stop:
            self.pub_info.publish(camera_info(self.camera, f.stamp, topics.CAMERA_FRAME))
            self.pub_image.publish(image_to_msg(encoded(f.image, self.encoding), f.stamp,
                                                topics.CAMERA_FRAME, self.encoding))
        imu = Imu()
        imu.header.stamp, imu.header.frame_id = to_stamp(f.stamp), topics.BASE_FRAME
        imu.orientation = quaternion(f.pose[2])
        self.pub_imu.publish(imu)
        mag = MagneticField()
        mag.header.stamp, mag.header.frame_id = to_stamp(f.stamp), topics.BASE_FRAME
        mag.magnetic_field.x, mag.magnetic_field.y, mag.magnetic_field.z = f.field
        self.pub_mag.publish(mag)
        self.pub_truth.publish(odometry(f.stamp, f.pose, f.twist))

    def destroy_node(self) -> None:
        """End the hardware loop before the publishers it uses go away."""
        self._halt.set()
        with self.answered:
            self.answered.notify()
        if self._loop is not None:
            self._loop.join()
        super().destroy_node()


if __name__ == '__main__':
    raise SystemExit(run(RobotSim))
