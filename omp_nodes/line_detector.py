"""
line_detector: the camera's line, eq 24, on every image.

Subscribes /camera/image_raw (sensor_msgs/Image: mono8, mono16, bgr8, rgb8, bgra8, rgba8 or
yuv422_yuy2, read as grey) or, with line_detector.transport compressed,
/camera/image_raw/compressed (sensor_msgs/CompressedImage: JPEG or PNG), and
/camera/camera_info when one is published. A valid CameraInfo's K and D win over the
parameters' (camera.K and camera.D, or the ideal camera's: omp_perception.camera) from then
on, with the mount pose and the mirroring of the parameters (or the ideal camera's); the
detector's floor grid is rebuilt when they change (a CameraInfo equal to the parameters'
camera keeps it, the ideal camera measuring its image). A CameraInfo of another size than
camera.width x camera.height, without a finite positive focal length, with a distortion
model other than plumb_bob and rational_polynomial (or a D not of its length), or one the
camera model or the detector's rows cannot use (a principal point off the image, rows A and
B out of its view) is reported once (log and /diagnostics) and the frames after it are
dropped until a valid one comes; the valid one is kept (``intrinsics``). A CameraInfo that
differs from the last one only in its stamp (a driver's, with every frame) is not read
again: it is taken serialized and compared past the stamp (INFO_STAMP_END), and its CDR
encapsulation (in another byte order the same bytes say something else), since the answer
is the last one's; bytes that are no CameraInfo at all are counted and dropped, the last
one's answer standing. It publishes, with
the image's stamp, /camera/line (geometry_msgs/Vector3Stamped: e1 [m], e2 [m], e3 [rad]; all
three +inf when no line is found, as REP 117 reports "no detection") and /camera/line_points
(geometry_msgs/PolygonStamped: A, the midpoint and B in the image's pixels; empty when no
line), /camera/line_marker (visualization_msgs/ImageMarker: the same points, for an image view),
/camera/line_curvature (geometry_msgs/Vector3Stamped: the line's curvature [1/m] fitted over
line_detector.curvature_rows rows and the rows fitted; all +inf when there is none), and on
/diagnostics when the line is lost (line_detector.lost_frames frames in a row without it)
and when it is back. Malformed images (an unknown encoding, a size that is not the
calibration's, data that does not fill height * step, a corrupt JPEG) are counted and dropped
with the reason in the log.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, Vector3Stamped
from omp_control.errors import BadMessage, ConfigError
from omp_control.parameters import DETECTOR_NODE, read_by
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import (
    CDR_ORIGIN, checked_camera_info, compressed_from_msg, decode_image, deserialized, diagnostic,
    image_from_msg, image_marker_bytes, ImageData, Intrinsics, polygon_bytes, received_stamp,
    vector3_stamped_bytes)
from omp_ros.node import OmpNode
from omp_ros.runner import run
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from visualization_msgs.msg import ImageMarker

#: [B] a serialized CameraInfo's stamp ends here: the CDR encapsulation (4 B), then the
#: header's stamp, sec and nanosec (4 B each); frame_id and the calibration follow
INFO_STAMP_END = 12


class LineDetectorNode(OmpNode):
    NAME = DETECTOR_NODE

    def __init__(self, **options):
        super().__init__(**options)
        p = declare(self, read_by(DETECTOR_NODE))
        self.configured = CameraParams.from_params(p)  # the parameters' camera
        self.camera = self.configured  # the one measured with: a CameraInfo's K and D
        self.detector_params = DetectorParams.from_params(p)
        self.detector = LineDetector(self.detector_params, self.camera)
        self.pub_line = self.create_publisher(Vector3Stamped, topics.LINE, qos.SENSOR)
        self.pub_points = self.create_publisher(PolygonStamped, topics.LINE_POINTS, qos.SENSOR)
        self.pub_marker = self.create_publisher(ImageMarker, topics.LINE_MARKER, qos.SENSOR)
        self.pub_curvature = self.create_publisher(
            Vector3Stamped, topics.LINE_CURVATURE, qos.SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.reported_lost = False
        self.shape = (self.camera.height, self.camera.width)  # [px]
        self.intrinsics: Intrinsics | None = None  # the last valid camera_info's
        self.info_refused: str | None = None  # why the last camera_info was refused
        self.info_read = (b'', b'')  # the last camera_info read: its encapsulation, past its stamp
        if p['line_detector.transport'] == 'compressed':
            self.create_subscription(
                CompressedImage, topics.COMPRESSED, self.on_compressed, qos.SENSOR)
        else:
            self.subscribe_decoded(Image, topics.IMAGE, decode_image, self.on_image, qos.SENSOR,
                                   'image')
        self.create_subscription(CameraInfo, topics.CAMERA_INFO, self.on_camera_info_data,
                                 qos.SENSOR, raw=True)

    def on_camera_info_data(self, data: bytes) -> None:
        """Read a serialized CameraInfo, unless only its stamp differs from the last one read."""
        read = (data[:CDR_ORIGIN], data[INFO_STAMP_END:])  # its encapsulation, past its stamp
        if read == self.info_read:
            return  # the last one's answer stands: valid and measured with, or refused
        try:
            msg = deserialized(data, CameraInfo)
        except BadMessage as err:
            return self.drop('camera_info', err)  # no CameraInfo: the last one's answer stands
        self.info_read = read
        self.on_camera_info(msg)

    def on_camera_info(self, msg: CameraInfo) -> None:
        """Measure with a valid CameraInfo; report a refused one once, until a valid one comes."""
        try:
            intrinsics = checked_camera_info(msg, self.shape)
            camera = self.configured.with_intrinsics(intrinsics.k, intrinsics.d)
            if camera != self.camera:
                detector = LineDetector(self.detector_params, camera)
                detector.missing = self.detector.missing  # the frames without the line go on
                self.camera, self.detector = camera, detector
            self.intrinsics = intrinsics
        except (BadMessage, ConfigError) as err:
            if str(err) != self.info_refused:
                self.info_refused = str(err)
                self.get_logger().warn(f'camera_info refused, dropping the frames: {err}')
                self.pub_diag.publish(diagnostic(
                    self.get_clock().now().nanoseconds, 'line_detector: camera_info', False,
                    f'refused: {err}'))
            return
        if self.info_refused is not None:
            self.info_refused = None
            self.pub_diag.publish(diagnostic(
                self.get_clock().now().nanoseconds, 'line_detector: camera_info', True, 'valid'))

    def on_image(self, msg: ImageData) -> None:
        self.on_frame(msg, image_from_msg)

    def on_compressed(self, msg: CompressedImage) -> None:
        self.on_frame(msg, compressed_from_msg)

    def on_frame(self, msg, grey) -> None:
        """Detect the line in an image message, read as grey by ``grey`` (or drop it)."""
        try:
            if self.info_refused is not None:
                raise BadMessage(f'its camera_info was refused: {self.info_refused}')
            image = grey(msg, self.shape)
            stamp = received_stamp(self, msg)
        except BadMessage as err:
            return self.drop('image', err)
        d = self.detector.track(image, stamp)
        if self.detector.lost != self.reported_lost:
            self.reported_lost = self.detector.lost
            message = (
                f'line lost ({self.detector.missing} frames without it)'
                if self.reported_lost
                else 'line found'
            )
            self.pub_diag.publish(
                diagnostic(stamp, 'line_detector: line', not self.reported_lost, message))
        frame = msg.header.frame_id
        points = self.detector.image_points(d) if d.found else []  # [px]
        if d.found:
            line = vector3_stamped_bytes(stamp, d.e1, d.e2, d.e3, frame)
        else:
            line = vector3_stamped_bytes(stamp, math.inf, math.inf, math.inf, frame)
        if math.isfinite(d.kappa):
            curvature = vector3_stamped_bytes(stamp, d.kappa, float(d.fitted), 0.0, frame)
        else:
            curvature = vector3_stamped_bytes(stamp, math.inf, math.inf, math.inf, frame)
        self.pub_line.publish(line)
        self.pub_curvature.publish(curvature)
        self.pub_points.publish(polygon_bytes(stamp, frame, points))  # and as image markers:
        self.pub_marker.publish(image_marker_bytes(stamp, frame, points))


def main(args=None):
    return run(LineDetectorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
