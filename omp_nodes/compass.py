"""
compass: a CMPS03-like heading from the magnetic field.

Subscribes /imu/mag and publishes /compass/heading (sensor_msgs/Imu with the field's stamp:
orientation = the heading as a yaw, its variance from the noise and the resolution;
angular velocity and linear acceleration not provided, covariance[0] = -1 as REP 145 says).
Malformed or non-finite fields are counted and dropped.
"""

from __future__ import annotations

import math

from omp_control.errors import BadMessage
from omp_control.parameters import COMPASS_NODE, read_by
from omp_perception.compass import CompassParams, heading
from omp_perception.noise import COMPASS_STREAM, rng_for
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import checked_finite, quaternion, received_stamp
from omp_ros.node import OmpNode
from omp_ros.runner import run
from sensor_msgs.msg import Imu, MagneticField

UNKNOWN_VARIANCE = 1e6  # [rad^2] roll and pitch: the compass does not measure them


class CompassNode(OmpNode):
    NAME = COMPASS_NODE

    def __init__(self, **options):
        super().__init__(**options)
        p = declare(self, read_by(COMPASS_NODE))
        self.params, self.seed = CompassParams.from_params(p), p['run.seed']
        sigma = math.radians(self.params.noise_std)
        resolution = math.radians(self.params.resolution)
        self.variance = sigma**2 + resolution**2 / 12.0  # [rad^2] noise plus rounding
        self.pub = self.create_publisher(Imu, topics.HEADING, qos.SENSOR)
        self.create_subscription(MagneticField, topics.MAG, self.on_field, qos.SENSOR)

    def on_field(self, msg: MagneticField) -> None:
        f = msg.magnetic_field
        try:
            bx, by, _ = checked_finite(f.x, f.y, f.z)
            if bx == 0.0 and by == 0.0:
                raise BadMessage('no horizontal field')
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('field', err)
        yaw = heading(bx, by, self.params, rng_for(self.seed, COMPASS_STREAM, stamp))
        out = Imu()
        out.header = msg.header
        out.orientation = quaternion(yaw)
        out.orientation_covariance[8] = self.variance
        out.orientation_covariance[0] = out.orientation_covariance[4] = UNKNOWN_VARIANCE
        out.angular_velocity_covariance[0] = -1.0
        out.linear_acceleration_covariance[0] = -1.0
        self.pub.publish(out)


def main(args=None):
    return run(CompassNode, args)
