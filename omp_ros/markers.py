"""
visualization_msgs/MarkerArray of the platform for a 3D view (RViz, Foxglove), in ``odom``.

Namespace ``platform``: the body (id 0, a disc of radius L), the three wheels (ids 1-3, each
a box 2r across, turned to its drive direction, eq 3), the heading (id 4, an arrow) and the
camera's footprint on the floor (id 5, the image's outline, omp_perception.camera). Namespace
``track``: the reference path (id 0, a line strip a centimetre a point), in the first array
and every TRACK_EVERY after, so that a bag opened anywhere shows it soon. Frames are carried
by frame_id only: tf2_msgs has no wheel for pip, so no /tf is published.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Point
import numpy as np
from omp_control.model import drive_directions, PlatformParams, wheel_positions
from omp_control.paths import ReferencePath
from omp_perception.camera import CameraParams
from omp_ros import topics
from omp_ros.msgs import quaternion, to_stamp
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

TRACK_EVERY = 40  # [periods] the track is sent again this often (3 s at 75 ms)
TRACK_SPACING = 0.01  # [m] between the track's points
HEIGHT = 0.02  # [m] of the body and the wheels above the floor


def _marker(stamp: int, ns: str, i: int, kind: int, rgba) -> Marker:
    m = Marker()
    m.header.stamp, m.header.frame_id = to_stamp(stamp), topics.ODOM_FRAME
    m.ns, m.id, m.type, m.action = ns, i, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def _points(xy, z: float = 0.0) -> list[Point]:
    return [Point(x=float(x), y=float(y), z=z) for x, y in xy]


class PlatformMarkers:
    """
    The /markers of one platform, camera and track: built once, moved to each period's pose.

    What does not change from period to period (each marker's namespace, type, colour and
    size, the camera's footprint in the body frame, the track) is made once; a period sets the
    stamps, the poses and the points. A publisher serialises the message as it publishes it,
    so the next period may change the same markers.
    """

    def __init__(self, platform: PlatformParams, camera: CameraParams, path: ReferencePath):
        self.platform, self.path = platform, path
        self.spokes = wheel_positions(platform.L)  # p_Wi in the moving frame (eq 2) [m]
        outline = camera.footprint()
        self.outline = np.vstack([outline, outline[:1]])  # the footprint, closed, in base_link [m]
        self.body = _marker(0, 'platform', 0, Marker.CYLINDER, (0.6, 0.6, 0.65, 0.6))
        self.body.pose.position.z = HEIGHT / 2
        self.body.scale.x = self.body.scale.y = 2.0 * platform.L
        self.body.scale.z = HEIGHT
        self.wheels = []
        for i in (1, 2, 3):
            wheel = _marker(0, 'platform', i, Marker.CUBE, (0.1, 0.1, 0.1, 0.9))
            wheel.pose.position.z = platform.r
            wheel.scale.x, wheel.scale.y, wheel.scale.z = 2.0 * platform.r, 0.02, 2.0 * platform.r
            self.wheels.append(wheel)
        self.arrow = arrow = _marker(0, 'platform', 4, Marker.ARROW, (0.9, 0.3, 0.1, 1.0))
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.02  # shaft, head width, length
        self.footprint = _marker(0, 'platform', 5, Marker.LINE_STRIP, (0.1, 0.5, 0.9, 1.0))
        self.footprint.scale.x = 0.002  # [m] line width
        self._track: Marker | None = None  # made when first sent

    def platform_markers(self, stamp: int, pose) -> list[Marker]:
        """Return the body, wheels, heading and camera footprint at ``pose`` [m, m, rad]."""
        x, y, theta = (float(v) for v in pose)
        c, s = math.cos(theta), math.sin(theta)
        R = np.array([[c, -s], [s, c]])
        body = self.body
        body.pose.position.x, body.pose.position.y = x, y
        body.pose.orientation = quaternion(theta)
        centres = self.spokes @ R.T + (x, y)
        for wheel, centre, d in zip(self.wheels, centres, drive_directions(theta)):
            wheel.pose.position.x, wheel.pose.position.y = float(centre[0]), float(centre[1])
            wheel.pose.orientation = quaternion(math.atan2(d[1], d[0]))
        self.arrow.points = _points(
            [(x, y), (x + self.platform.L * c, y + self.platform.L * s)], HEIGHT)
        self.footprint.points = _points(self.outline @ R.T + (x, y), 0.001)
        out = [body, *self.wheels, self.arrow, self.footprint]
        header_stamp = to_stamp(stamp)
        for m in out:
            m.header.stamp = header_stamp
        return out

    def track_marker(self, stamp: int) -> Marker:
        """Return the reference path as a line strip a TRACK_SPACING a point."""
        if self._track is None:
            path = self.path
            g = path.sample(np.linspace(0.0, path.length,
                                        max(2, math.ceil(path.length / TRACK_SPACING) + 1)))
            self._track = _marker(0, 'track', 0, Marker.LINE_STRIP, (0.0, 0.0, 0.0, 1.0))
            self._track.points = _points(np.column_stack([g.x, g.y]))
            self._track.scale.x = 0.005
        self._track.header.stamp = to_stamp(stamp)
        return self._track

    def array(self, stamp: int, k: int, pose) -> MarkerArray:
        """Return period k's MarkerArray: the platform at ``pose``, the track now and then."""
        msg = MarkerArray()
        msg.markers = self.platform_markers(stamp, pose)
        if k % TRACK_EVERY == 0:
            msg.markers.append(self.track_marker(stamp))
        return msg


def marker_array(stamp: int, k: int, pose, platform: PlatformParams, camera: CameraParams,
                 path: ReferencePath) -> MarkerArray:
    """Return period k's MarkerArray of a platform, camera and track (PlatformMarkers.array)."""
    return PlatformMarkers(platform, camera, path).array(stamp, k, pose)
