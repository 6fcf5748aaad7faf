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


def platform_markers(stamp: int, pose, platform: PlatformParams,
                     camera: CameraParams) -> list[Marker]:
    """Return the body, wheels, heading and camera footprint at ``pose`` [m, m, rad]."""
    x, y, theta = (float(v) for v in pose)
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    body = _marker(stamp, 'platform', 0, Marker.CYLINDER, (0.6, 0.6, 0.65, 0.6))
    body.pose.position.x, body.pose.position.y, body.pose.position.z = x, y, HEIGHT / 2
    body.pose.orientation = quaternion(theta)
    body.scale.x = body.scale.y = 2.0 * platform.L
    body.scale.z = HEIGHT
    out = [body]
    centres = wheel_positions(platform.L) @ R.T + (x, y)
    for i, (centre, d) in enumerate(zip(centres, drive_directions(theta)), start=1):
        wheel = _marker(stamp, 'platform', i, Marker.CUBE, (0.1, 0.1, 0.1, 0.9))
        wheel.pose.position.x, wheel.pose.position.y = float(centre[0]), float(centre[1])
        wheel.pose.position.z = platform.r
        wheel.pose.orientation = quaternion(math.atan2(d[1], d[0]))
        wheel.scale.x, wheel.scale.y, wheel.scale.z = 2.0 * platform.r, 0.02, 2.0 * platform.r
        out.append(wheel)
    arrow = _marker(stamp, 'platform', 4, Marker.ARROW, (0.9, 0.3, 0.1, 1.0))
    arrow.points = _points([(x, y), (x + platform.L * c, y + platform.L * s)], HEIGHT)
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.02  # shaft, head width, length
    out.append(arrow)
    w, h = camera.width - 1, camera.height - 1
    bx, by = camera.pixel_to_body(np.array([0, w, w, 0, 0]), np.array([0, 0, h, h, 0]))
    footprint = _marker(stamp, 'platform', 5, Marker.LINE_STRIP, (0.1, 0.5, 0.9, 1.0))
    footprint.points = _points(np.column_stack([bx, by]) @ R.T + (x, y), 0.001)
    footprint.scale.x = 0.002  # [m] line width
    out.append(footprint)
    return out


def track_marker(stamp: int, path: ReferencePath) -> Marker:
    """Return the reference path as a line strip a TRACK_SPACING a point."""
    g = path.sample(np.linspace(0.0, path.length,
                                max(2, math.ceil(path.length / TRACK_SPACING) + 1)))
    track = _marker(stamp, 'track', 0, Marker.LINE_STRIP, (0.0, 0.0, 0.0, 1.0))
    track.points = _points(np.column_stack([g.x, g.y]))
    track.scale.x = 0.005
    return track


def marker_array(stamp: int, k: int, pose, platform: PlatformParams, camera: CameraParams,
                 path: ReferencePath) -> MarkerArray:
    """Return period k's MarkerArray: the platform at ``pose``, the track now and then."""
    msg = MarkerArray()
    msg.markers = platform_markers(stamp, pose, platform, camera)
    if k % TRACK_EVERY == 0:
        msg.markers.append(track_marker(stamp, path))
    return msg
