"""compass: a CMPS03-like heading from the magnetic field.

Subscribes /imu/mag and publishes /compass/heading (sensor_msgs/Imu with the field's stamp:
orientation = the heading as a yaw, its variance from the noise and the resolution;
angular velocity and linear acceleration not provided, covariance[0] = -1 as REP 145 says).
Malformed or non-finite fields are counted and dropped.
"""

from __future__ import annotations

import math

from rclpy.node import Node
from sensor_msgs.msg import Imu, MagneticField

from omp_control.errors import BadMessage
from omp_control.params import COMPASS, pick
from omp_perception.compass import CompassParams, heading
from omp_ros import qos, topics
from omp_ros.msgs import finite, received_stamp, yaw_to_quaternion
from omp_ros.params import declare
from omp_ros.runner import run
from omp_sim.sensors import COMPASS_STREAM, rng_for

class CompassNode(Node):
    def __init__(self):
        super().__init__("compass")
        p = declare(self, COMPASS + pick("run.seed"))
        self.params, self.seed = CompassParams.from_params(p), p["run.seed"]
        self.dropped = 0
        sigma = math.radians(self.params.noise_std)
        resolution = math.radians(self.params.resolution)
        self.variance = sigma**2 + resolution**2 / 12.0  # [rad^2] noise plus rounding
        self.pub = self.create_publisher(Imu, topics.HEADING, qos.SENSOR)
        self.create_subscription(MagneticField, topics.MAG, self.on_field, qos.SENSOR)

    def on_field(self, msg: MagneticField) -> None:
        f = msg.magnetic_field
        try:
            bx, by, _ = finite(f.x, f.y, f.z)
            if bx == 0.0 and by == 0.0:
                raise BadMessage("no horizontal field")
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            self.dropped += 1
            self.get_logger().warn(f"dropped field ({self.dropped} so far): {err}", throttle_duration_sec=5.0)
            return
        yaw = heading(bx, by, self.params, rng_for(self.seed, COMPASS_STREAM, stamp))
        out = Imu()
        out.header = msg.header
        o = out.orientation
        o.x, o.y, o.z, o.w = yaw_to_quaternion(yaw)
        out.orientation_covariance[8] = self.variance
        out.orientation_covariance[0] = out.orientation_covariance[4] = 1e6  # roll, pitch unknown
        out.angular_velocity_covariance[0] = -1.0
        out.linear_acceleration_covariance[0] = -1.0
        self.pub.publish(out)


def main(args=None):
    return run(CompassNode, args, "compass")
