"""
compass: the platform's heading theta, from a magnetometer or from an IMU.

Publishes /compass/heading (sensor_msgs/Imu with its input's stamp: orientation = the heading
as a yaw, its variance; roll and pitch not measured (variance 1e6), angular velocity and
linear acceleration not provided, covariance[0] = -1 as REP 145 says). compass.source:

* magnetometer: subscribes /imu/mag (sensor_msgs/MagneticField, platform frame) and reads a
  CMPS03-like heading (omp_perception.compass), its variance from the noise and the
  resolution; the hard-iron offset compass.hard_iron is subtracted, compass.declination turns
  magnetic north into true north. With compass.tilt_compensation it also subscribes /imu/data
  and de-rotates the field by the roll and pitch of the latest gravity there (its
  linear_acceleration), which must be stamped within GRAVITY_MAX_AGE of the field's.
* imu: subscribes /imu/data (sensor_msgs/Imu of any IMU driver, orientation in ENU as REP
  103 and 145 have it, mounted along base_link): the heading is the yaw of its orientation,
  theta itself (the frame convention in omp_perception.compass); the yaw variance is passed
  on from its orientation_covariance[8]. No bias, noise or declination is added: the IMU's
  own estimate is taken as it comes.

Malformed, non-finite or unusable inputs (a field without a horizontal part, an Imu without
orientation or gravity, a quaternion that is not unit) are counted and dropped, with the
reason logged: no heading comes of them.
"""

from __future__ import annotations

import math

from omp_control.errors import BadMessage
from omp_control.parameters import COMPASS_NODE, read_by
from omp_perception.compass import CompassParams, heading
from omp_perception.noise import COMPASS_STREAM, rng_for
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import (
    checked_finite, checked_gravity, checked_orientation, decode_imu, decode_magnetic_field,
    imu_bytes, received_stamp)
from omp_ros.node import OmpNode
from omp_ros.runner import run
from sensor_msgs.msg import Imu, MagneticField

UNKNOWN_VARIANCE = 1e6  # [rad^2] roll and pitch: the compass does not measure them
GRAVITY_MAX_AGE = 0.5  # [s] tilt compensation: the gravity's stamp this near the field's


class CompassNode(OmpNode):
    NAME = COMPASS_NODE

    def __init__(self, **options):
        super().__init__(**options)
        p = declare(self, read_by(COMPASS_NODE))
        self.params, self.seed = CompassParams.from_params(p), p['run.seed']
        sigma = math.radians(self.params.noise_std)
        resolution = math.radians(self.params.resolution)
        self.variance = sigma**2 + resolution**2 / 12.0  # [rad^2] noise plus rounding
        self.gravity: tuple[int, tuple[float, float, float]] | None = None  # (stamp, [m/s^2])
        self.pub = self.create_publisher(Imu, topics.HEADING, qos.SENSOR)
        source, tilt = p['compass.source'], p['compass.tilt_compensation']
        self.tilt_compensation = source == 'magnetometer' and tilt
        inputs = {topics.MAG: (MagneticField, decode_magnetic_field, self.on_field, 'field'),
                  topics.IMU: (Imu, decode_imu, self.on_imu, 'orientation') if source == 'imu'
                  else (Imu, decode_imu, self.on_gravity, 'gravity')}
        for topic in topics.compass_inputs(source, tilt):
            msg_type, decode, callback, what = inputs[topic]
            self.subscribe_decoded(msg_type, topic, decode, callback, qos.SENSOR, what)

    def on_field(self, msg: MagneticField) -> None:
        f = msg.magnetic_field
        try:
            bx, by, bz = checked_finite(f.x, f.y, f.z)
            stamp = received_stamp(self, msg)
            gravity = self.gravity_for(stamp) if self.tilt_compensation else None
            yaw = heading(bx, by, self.params, rng_for(self.seed, COMPASS_STREAM, stamp), bz,
                          gravity)
        except BadMessage as err:
            return self.drop('field', err)
        self.publish_heading(msg, stamp, yaw, self.variance)

    def gravity_for(self, stamp: int) -> tuple[float, float, float]:
        """Return the latest gravity [m/s^2], or BadMessage if none is near ``stamp`` [ns]."""
        if self.gravity is None:
            raise BadMessage(f'no gravity on {topics.IMU} yet (tilt compensation)')
        age = abs(stamp - self.gravity[0]) * 1e-9  # [s]
        if age > GRAVITY_MAX_AGE:
            raise BadMessage(
                f'the gravity is stamped {age:.3f} s from the field (over {GRAVITY_MAX_AGE} s)')
        return self.gravity[1]

    def on_gravity(self, msg: Imu) -> None:
        try:
            self.gravity = (received_stamp(self, msg), checked_gravity(msg))
        except BadMessage as err:
            return self.drop('gravity', err)

    def on_imu(self, msg: Imu) -> None:
        try:
            stamp = received_stamp(self, msg)
            yaw, variance = checked_orientation(msg)
        except BadMessage as err:
            return self.drop('orientation', err)
        self.publish_heading(msg, stamp, yaw, variance)

    def publish_heading(self, msg, stamp: int, yaw: float, variance: float) -> None:
        """Publish the heading yaw [rad] with its variance [rad^2], in the input's frame."""
        self.pub.publish(imu_bytes(stamp, msg.header.frame_id, yaw,
                                   (UNKNOWN_VARIANCE, UNKNOWN_VARIANCE, variance)))


def main(args=None):
    return run(CompassNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
