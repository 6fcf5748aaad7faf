"""
plant_sim: the simulated platform, its sensors and the clock of the graph.

Subscribes /wheel_<i>/voltage (the voltage each servo applies) and publishes /clock, the
sensor frame of every control period (/camera/image_raw in camera.encoding, with
/camera/camera_info and, unless camera.transport is raw, /camera/image_raw/compressed;
/imu/mag, /wheel_encoders), the ground truth /ground_truth/odom, the wheel odometry /odom
(dead reckoning on the encoders by eqs 4-6 from the initial pose: it drifts, as a real
robot's does), /markers (the platform, its wheels and camera footprint and the track for a 3D
view: omp_ros.markers; with every run.markers_every-th frame) and the latched /path. The image
is the paper's camera's (camera.model ideal) or a pinhole camera's seen through its model
(omp_sim.sensors.camera_model: any size, tilt and distortion), and /camera/camera_info carries
the model's K and D and the image's size.

run.mode lockstep: publish the frame of period k, wait until all three voltages stamped for
it have arrived (an exact-time synchroniser), integrate one period, publish period k + 1. A
frame whose voltages have not come within run.resend_timeout (wall time) is sent again:
noise is a function of the stamp, so it is the same frame, and every node answers a repeat
with what it answered before.
run.mode realtime: integrate in 1 ms steps paced to the wall clock times run.rate, publish
/clock every run.clock_period and a frame every period, applying at each step whatever
voltages came last; a wheel whose last voltage is more than servo.stale_periods periods old
gets 0 V (the motor driver's own timeout: a dead servo does not leave its motor running).
Either way /plant/applied_voltages has, stamped for each period, the voltages the motors get
from its start. Malformed or non-finite voltages are counted and dropped.

Either way the plant stops at simulation.duration and the node keeps running until it is
told to stop. Unless run.autostart, it waits for its ~/start service (std_srvs/Trigger).

With plant.imu every frame also has /imu/data (sensor_msgs/Imu, base_link): an ideal level
IMU, the true heading as orientation (ENU), the turn rate, the gravity (+g up); its
covariances are 0 (REP 145's "unknown": the readings are exact).
"""

from __future__ import annotations

import threading
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from omp_control.config import plant_config
from omp_control.dynamics import saturate
from omp_control.errors import BadMessage
from omp_control.parameters import PLANT_NODE, read_by
from omp_control.sync import ExactTimeSync
from omp_perception.camera import CameraParams
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.markers import PlatformMarkers
from omp_ros.msgs import (
    CameraInfoBytes, checked_finite, checked_stamp, clock_bytes, compressed_to_msg, image_bytes,
    imu_bytes, JointStateBytes, magnetic_field_bytes, marker_array_bytes, odometry_bytes,
    quaternion)
from omp_ros.node import OmpNode
from omp_ros.runner import run
from omp_sim.floor import G
from omp_sim.plant import PlantSimulator
from omp_sim.sensors import check_encoding, compressed, encoded
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, Imu, JointState, MagneticField
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

RESEND_CHECK_PERIOD = 0.05  # [s] wall: lockstep, how often it looks whether to send a frame again
PATH_POSES = 400  # segments of the /path message


class PlantSimNode(OmpNode):
    NAME = PLANT_NODE

    def __init__(self, **options):
        super().__init__(**options)
        self.set_parameters([Parameter('use_sim_time', value=False)])  # the clock's source
        self.cfg = plant_config(declare(self, read_by(PLANT_NODE)))
        p = self.cfg.params
        self.sim = PlantSimulator(self.cfg)
        self.lockstep = p['run.mode'] == 'lockstep'
        self.runs_own_thread = not self.lockstep  # the realtime loop (see omp_ros.runner)
        self.end_steps = round(self.cfg.duration / self.cfg.dt)
        self._lock = threading.Lock()
        self._driver_timeout = p['servo.stale_periods'] * round(self.cfg.period * 1e9)  # [ns]
        self._voltages = ExactTimeSync((1, 2, 3), max_age=self._driver_timeout)  # lockstep
        self._latest: dict[int, tuple[int, float]] = {}  # realtime: wheel -> (stamp, voltage)
        self._sent_at = 0.0  # wall time the current frame was sent
        self._started = False
        self._halt = threading.Event()  # realtime: the loop ends (the node is going away)
        self._loop: threading.Thread | None = None

        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, 10)
        self.pub_image = self.create_publisher(Image, topics.IMAGE, qos.SENSOR)
        self.pub_mag = self.create_publisher(MagneticField, topics.MAG, qos.SENSOR)
        self.pub_imu = (
            self.create_publisher(Imu, topics.IMU, qos.SENSOR) if p['plant.imu'] else None)
        self.pub_enc = self.create_publisher(JointState, topics.ENCODERS, qos.RELIABLE)
        self.wheel_states = JointStateBytes(topics.WHEEL_NAMES)  # its JointStates' bytes
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.RELIABLE)
        self.pub_wheel_odom = self.create_publisher(Odometry, topics.WHEEL_ODOM, qos.RELIABLE)
        self.pub_markers = self.create_publisher(MarkerArray, topics.MARKERS, qos.RELIABLE)
        self._markers_every = p['run.markers_every']  # [frames] between /markers; 0: none
        self._camera = CameraParams.from_params(p)
        self._markers = PlatformMarkers(self.cfg.plant_platform, self._camera, self.cfg.path)
        self._encoding, self._transport = p['camera.encoding'], p['camera.transport']
        check_encoding(self._encoding, self._camera.width)
        self.pub_info = self.create_publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR)
        # the calibration's bytes, made once: each frame's has its stamp
        self._info = CameraInfoBytes(self._camera, topics.CAMERA_FRAME)
        if self._transport != 'raw':
            self.pub_compressed = self.create_publisher(
                CompressedImage, topics.COMPRESSED, qos.SENSOR)
        self.pub_path = self.create_publisher(PathMsg, topics.PATH, qos.LATCHED)
        self.pub_applied = self.create_publisher(JointState, topics.APPLIED, qos.RELIABLE)
        self.subscribe_wheels(topics.wheel_voltage, self.on_voltage, qos.RELIABLE, 'voltage')
        self.create_service(Trigger, '~/start', self.on_start)
        if self.lockstep:
            self.steady_timer(RESEND_CHECK_PERIOD, self.check_resend)
        if p['run.autostart']:
            self.start()

    # --- starting -------------------------------------------------------------------------

    def on_start(self, request, response):
        response.success = self.start()
        response.message = 'started' if response.success else 'already running'
        return response

    def start(self) -> bool:
        with self._lock:
            if self._started:
                return False
            self._started = True
        self.publish_path()
        if self.lockstep:
            with self._lock:
                self.publish_frame()
        else:
            self._loop = threading.Thread(target=self.realtime_loop, name='plant_realtime',
                                          daemon=True)
            self._loop.start()
        self.get_logger().info(f"started ({self.cfg.params['run.mode']}, {self.cfg.duration:g} s)")
        return True

    # --- lockstep ---------------------------------------------------------------------------

    def on_voltage(self, i: int, msg: JointState) -> None:
        try:
            if len(msg.effort) != 1:
                raise BadMessage(f'wheel {i} voltage: {len(msg.effort)} efforts, expected 1')
            (u,) = checked_finite(msg.effort[0])
            stamp = checked_stamp(msg.header.stamp)
        except BadMessage as err:
            return self.drop('voltage', err)
        with self._lock:
            self._latest[i] = (stamp, u)
            if self.lockstep:
                voltages = self._voltages.add(stamp, i, u)
                if voltages is not None and self._started:
                    self.try_advance(stamp, voltages)

    def try_advance(self, stamp: int, voltages: dict) -> None:
        """Advance one period with the three voltages stamped for the current frame."""
        if self.sim.steps >= self.end_steps or stamp != self.sim.stamp:
            return
        u = (voltages[1], voltages[2], voltages[3])
        self.publish_applied(stamp, u)
        self.sim.advance(u)
        self.publish_frame()

    def check_resend(self) -> None:
        with self._lock:
            if self._started and self.sim.steps < self.end_steps and \
                    time.monotonic() - self._sent_at > self.cfg.params['run.resend_timeout']:
                self.publish_frame()

    # --- realtime -------------------------------------------------------------------------

    def realtime_loop(self) -> None:
        rate, dt = self.cfg.params['run.rate'], self.cfg.dt
        substeps = self.cfg.substeps
        clock_steps = max(1, round(self.cfg.params['run.clock_period'] / dt))
        wall0 = time.monotonic()
        while self.sim.steps < self.end_steps:
            if self._halt.is_set():
                return
            with self._lock:
                u = self.driven()
                if self.sim.steps % substeps == 0:
                    self.publish_frame()
                    self.publish_applied(self.sim.stamp, u)
                self.sim.advance(u, 1)
                if self.sim.steps % clock_steps == 0:
                    self.publish_clock()
            if self.sim.steps % clock_steps == 0 or self.sim.steps % substeps == 0:
                delay = wall0 + self.sim.steps * dt / rate - time.monotonic()
                # also when behind: let the executor thread take the voltages
                time.sleep(max(delay, 0.0))
        with self._lock:
            self.publish_frame()

    def destroy_node(self) -> None:
        """End the realtime loop before the publishers it uses go away."""
        self._halt.set()
        if self._loop is not None:
            self._loop.join()
        super().destroy_node()

    def driven(self) -> tuple[float, float, float]:
        """
        Return each wheel's latest voltage [V] (realtime).

        A voltage older than the driver's timeout is 0 V.
        """
        now = self.sim.stamp
        latest = (self._latest.get(i) for i in (1, 2, 3))
        return tuple(
            0.0 if v is None or now - v[0] > self._driver_timeout else v[1] for v in latest)

    # --- publishing ---------------------------------------------------------------------------

    def publish_applied(self, stamp: int, u) -> None:
        self.pub_applied.publish(
            self.wheel_states.encode(stamp, effort=saturate(u, self.cfg.u_max)))

    def publish_clock(self) -> None:
        self.pub_clock.publish(clock_bytes(self.sim.stamp))

    def publish_frame(self) -> None:
        """
        Publish the sensors of the current period.

        Encoders, IMU and field first (the servos and the compass answer while the line detector
        works on the image), ground truth last.
        """
        f = self.sim.frame()
        self.publish_clock()
        self.pub_enc.publish(self.wheel_states.encode(f.stamp, position=f.encoder_angles))
        if self.pub_imu is not None:  # level: the gravity straight up
            self.pub_imu.publish(imu_bytes(f.stamp, topics.BASE_FRAME, f.pose[2],
                                           (0.0, 0.0, 0.0), f.twist[2], (0.0, 0.0, G)))
        self.pub_mag.publish(magnetic_field_bytes(f.stamp, topics.BASE_FRAME, f.field))
        self.publish_image(f.image, f.stamp)
        self.pub_wheel_odom.publish(odometry_bytes(f.stamp, f.odom_pose, f.odom_twist))
        self.pub_odom.publish(odometry_bytes(f.stamp, f.pose, f.twist))
        if self._markers_every and f.k % self._markers_every == 0:  # run.markers_every
            self.pub_markers.publish(
                marker_array_bytes(self._markers.array(f.stamp, f.k, f.pose).markers))
        self._sent_at = time.monotonic()

    def publish_image(self, image, stamp: int) -> None:
        """Publish the camera's frame in camera.encoding (and compressed), with its camera_info."""
        frame = topics.CAMERA_FRAME
        self.pub_info.publish(self._info.encode(stamp))
        self.pub_image.publish(
            image_bytes(encoded(image, self._encoding), stamp, frame, self._encoding))
        if self._transport != 'raw':
            data, fmt = compressed(image, self._encoding, self._transport,
                                   self.cfg.params['camera.jpeg_quality'])
            self.pub_compressed.publish(compressed_to_msg(data, fmt, stamp, frame))

    def publish_path(self) -> None:
        path = self.cfg.path
        g = path.sample([i * path.length / PATH_POSES for i in range(PATH_POSES + 1)])
        msg = PathMsg()
        msg.header.frame_id = topics.ODOM_FRAME
        for x, y, h in zip(g.x, g.y, g.heading):
            pose = PoseStamped()
            pose.header.frame_id = topics.ODOM_FRAME
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation = quaternion(float(h))
            msg.poses.append(pose)
        self.pub_path.publish(msg)


def main(args=None):
    return run(PlantSimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
