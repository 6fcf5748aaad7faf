"""
line_detector: the camera's line, eq 24, on every image.

Subscribes /camera/image_raw (mono8) and publishes, with the image's stamp,
/camera/line (geometry_msgs/Vector3Stamped: e1 [m], e2 [m], e3 [rad]; all three +inf when
no line is found, as REP 117 reports "no detection") and /camera/line_points
(geometry_msgs/PolygonStamped: A, the midpoint and B in pixels; empty when no line),
/camera/line_marker (visualization_msgs/ImageMarker: the same points, for an image view),
/camera/line_curvature (geometry_msgs/Vector3Stamped: the line's curvature [1/m] fitted over
line_detector.curvature_rows rows and the rows fitted; all +inf when there is none), and on
/diagnostics when the line is lost (line_detector.lost_frames frames in a row without it)
and when it is back. Malformed images are counted and dropped.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Point32, PolygonStamped, Vector3Stamped
from omp_control.errors import BadMessage
from omp_control.parameters import DETECTOR_NODE, read_by
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_ros import qos, topics
from omp_ros.declare import declare
from omp_ros.msgs import diagnostic, image_from_msg, received_stamp, vector3_stamped
from omp_ros.node import OmpNode
from omp_ros.runner import run
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import ImageMarker


class LineDetectorNode(OmpNode):
    NAME = DETECTOR_NODE

    def __init__(self):
        super().__init__()
        p = declare(self, read_by(DETECTOR_NODE))
        self.camera = CameraParams.from_params(p)
        self.detector = LineDetector(DetectorParams.from_params(p), self.camera)
        self.pub_line = self.create_publisher(Vector3Stamped, topics.LINE, qos.SENSOR)
        self.pub_points = self.create_publisher(PolygonStamped, topics.LINE_POINTS, qos.SENSOR)
        self.pub_marker = self.create_publisher(ImageMarker, topics.LINE_MARKER, qos.SENSOR)
        self.pub_curvature = self.create_publisher(
            Vector3Stamped, topics.LINE_CURVATURE, qos.SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.reported_lost = False
        self.create_subscription(Image, topics.IMAGE, self.on_image, qos.SENSOR)

    def on_image(self, msg: Image) -> None:
        try:
            image = image_from_msg(msg, (self.camera.height, self.camera.width))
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
        points = PolygonStamped()
        points.header = msg.header
        if d.found:
            line = vector3_stamped(stamp, d.e1, d.e2, d.e3, msg.header.frame_id)
            mid_row = 0.5 * (d.A[1] + d.B[1])
            points.polygon.points = [
                Point32(x=float(c), y=float(r)) for c, r in (d.A, (d.m_x, mid_row), d.B)]
        else:
            line = vector3_stamped(stamp, math.inf, math.inf, math.inf, msg.header.frame_id)
        if math.isfinite(d.kappa):
            curvature = vector3_stamped(stamp, d.kappa, float(d.fitted), 0.0, msg.header.frame_id)
        else:
            curvature = vector3_stamped(
                stamp, math.inf, math.inf, math.inf, msg.header.frame_id)
        self.pub_line.publish(line)
        self.pub_curvature.publish(curvature)
        self.pub_points.publish(points)
        self.pub_marker.publish(image_marker(points))


def image_marker(points: PolygonStamped) -> ImageMarker:
    """Return the detected points as an ImageMarker for an image view (none: no line)."""
    marker = ImageMarker()
    marker.header = points.header
    marker.ns, marker.id, marker.type, marker.action = (
        'line', 0, ImageMarker.POINTS, ImageMarker.ADD)
    marker.scale = 4.0  # [px]
    marker.outline_color = ColorRGBA(r=1.0, g=0.2, b=0.1, a=1.0)
    marker.points = [Point(x=p.x, y=p.y) for p in points.polygon.points]
    marker.outline_colors = [marker.outline_color] * len(marker.points)
    return marker


def main(args=None):
    return run(LineDetectorNode, args)
