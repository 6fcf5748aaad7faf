"""The 3D view's markers and the Foxglove layout: geometry, and what third-party readers see."""

import json
import math

from geometry_msgs.msg import Point
from helpers import PAPER, PAPER_PLATFORM, PATHS, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config
from omp_control.model import drive_directions, wheel_positions
from omp_perception.camera import CameraParams
from omp_ros import topics
from omp_ros.markers import HEIGHT, marker_array, PlatformMarkers, TRACK_EVERY, TRACK_SPACING
from omp_ros.msgs import quaternion, quaternion_to_yaw, to_stamp
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

CFG = load_config(PAPER)
CAMERA = CameraParams.from_params(CFG.params)
LAYOUT = json.loads((REPO / 'config' / 'foxglove_layout.json').read_text())


def yaw(q):
    return quaternion_to_yaw(q.x, q.y, q.z, q.w)


@pytest.mark.parametrize('pose', [(0.3, 0.0, math.pi / 2), (-0.1, 0.25, -2.0)])
def test_the_markers_draw_the_platform_where_it_is(pose):
    msg = marker_array(7, TRACK_EVERY, pose, PAPER_PLATFORM, CAMERA, CFG.path)
    by_id = {(m.ns, m.id): m for m in msg.markers}
    assert {m.header.frame_id for m in msg.markers} == {topics.ODOM_FRAME}
    body = by_id['platform', 0]
    assert_allclose([body.pose.position.x, body.pose.position.y], pose[:2])
    assert yaw(body.pose.orientation) == pytest.approx(pose[2])
    assert body.scale.x == pytest.approx(2 * PAPER_PLATFORM.L)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for i, p in enumerate(wheel_positions(PAPER_PLATFORM.L), start=1):
        w = by_id['platform', i].pose
        expected = (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1])
        assert_allclose([w.position.x, w.position.y], expected, atol=1e-12)
        # a wheel's box lies along its drive direction: perpendicular to its spoke
        spoke = math.atan2(expected[1] - pose[1], expected[0] - pose[0])
        assert math.cos(yaw(w.orientation) - spoke) == pytest.approx(0, abs=1e-9)
    corners = np.array([(q.x, q.y) for q in by_id['platform', 5].points])
    centre = corners[:4].mean(axis=0)
    ox, oy = CAMERA.mount_offset
    assert_allclose(centre, (pose[0] + c * ox - s * oy, pose[1] + s * ox + c * oy), atol=1e-9)
    assert_allclose(np.hypot(*(corners[1] - corners[0])), (CAMERA.width - 1)
                    * CAMERA.metres_per_pixel)
    track = np.array([(q.x, q.y) for q in by_id['track', 0].points])
    assert_allclose(np.hypot(track[:, 0], track[:, 1]), 0.3, atol=1e-6)  # the paper's circle
    assert ('track', 0) not in {(m.ns, m.id) for m in marker_array(
        7, TRACK_EVERY + 1, pose, PAPER_PLATFORM, CAMERA, CFG.path).markers}


def test_rosbags_decodes_the_markers():
    from rosbags.typesys import get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    msg = marker_array(7, 0, (0.3, 0.0, 1.0), PAPER_PLATFORM, CAMERA, CFG.path)
    back = store.deserialize_cdr(serialize_message(msg), 'visualization_msgs/msg/MarkerArray')
    assert len(back.markers) == len(msg.markers)
    for a, b in zip(back.markers, msg.markers):
        assert (a.ns, a.id, a.type, a.header.frame_id) == (b.ns, b.id, b.type, b.header.frame_id)
        assert len(a.points) == len(b.points)


def plain_marker(stamp, ns, i, kind, rgba):
    m = Marker()
    m.header.stamp, m.header.frame_id = to_stamp(stamp), topics.ODOM_FRAME
    m.ns, m.id, m.type, m.action = ns, i, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def plain_points(xy, z=0.0):
    return [Point(x=float(x), y=float(y), z=z) for x, y in xy]


def plain_marker_array(stamp, k, pose, platform, camera, path):
    """Return period k's MarkerArray, every marker made anew (the reference)."""
    x, y, theta = (float(v) for v in pose)
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    body = plain_marker(stamp, 'platform', 0, Marker.CYLINDER, (0.6, 0.6, 0.65, 0.6))
    body.pose.position.x, body.pose.position.y, body.pose.position.z = x, y, HEIGHT / 2
    body.pose.orientation = quaternion(theta)
    body.scale.x = body.scale.y = 2.0 * platform.L
    body.scale.z = HEIGHT
    out = [body]
    centres = wheel_positions(platform.L) @ R.T + (x, y)
    for i, (centre, d) in enumerate(zip(centres, drive_directions(theta)), start=1):
        wheel = plain_marker(stamp, 'platform', i, Marker.CUBE, (0.1, 0.1, 0.1, 0.9))
        wheel.pose.position.x, wheel.pose.position.y = float(centre[0]), float(centre[1])
        wheel.pose.position.z = platform.r
        wheel.pose.orientation = quaternion(math.atan2(d[1], d[0]))
        wheel.scale.x, wheel.scale.y, wheel.scale.z = 2.0 * platform.r, 0.02, 2.0 * platform.r
        out.append(wheel)
    arrow = plain_marker(stamp, 'platform', 4, Marker.ARROW, (0.9, 0.3, 0.1, 1.0))
    arrow.points = plain_points([(x, y), (x + platform.L * c, y + platform.L * s)], HEIGHT)
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.02
    out.append(arrow)
    outline = camera.footprint()
    footprint = plain_marker(stamp, 'platform', 5, Marker.LINE_STRIP, (0.1, 0.5, 0.9, 1.0))
    footprint.points = plain_points(np.vstack([outline, outline[:1]]) @ R.T + (x, y), 0.001)
    footprint.scale.x = 0.002
    out.append(footprint)
    if k % TRACK_EVERY == 0:
        g = path.sample(np.linspace(0.0, path.length,
                                    max(2, math.ceil(path.length / TRACK_SPACING) + 1)))
        track = plain_marker(stamp, 'track', 0, Marker.LINE_STRIP, (0.0, 0.0, 0.0, 1.0))
        track.points = plain_points(np.column_stack([g.x, g.y]))
        track.scale.x = 0.005
        out.append(track)
    msg = MarkerArray()
    msg.markers = out
    return msg


TILTED = CameraParams.from_params(
    load_config([PAPER, REPO / 'config' / 'camera_usb_tilted.yaml']).params)


@pytest.mark.parametrize('camera', [CAMERA, TILTED], ids=['ideal', 'tilted'])
@pytest.mark.parametrize('track', ['circle', 'figure_eight', 'waypoints_open'])
def test_markers_moved_each_period_are_those_made_anew(camera, track):
    """One PlatformMarkers over a run's periods: field for field the markers made each period."""
    path = PATHS[track]()
    markers = PlatformMarkers(PAPER_PLATFORM, camera, path)
    rng = np.random.default_rng(3)
    for k in [0, 1, 2, TRACK_EVERY - 1, TRACK_EVERY, TRACK_EVERY + 1, 7 * TRACK_EVERY, 1000]:
        stamp = 75_000_000 * k + int(rng.integers(0, 10**6))
        pose = (*rng.uniform(-2.0, 2.0, 2), rng.uniform(-4.0, 4.0))
        expected = plain_marker_array(stamp, k, pose, PAPER_PLATFORM, camera, path)
        assert markers.array(stamp, k, pose) == expected  # every field, floats exactly


def panels(node):
    """Return the panel ids of a layout's mosaic tree."""
    if isinstance(node, str):
        return [node]
    return panels(node['first']) + panels(node['second'])


def test_the_layout_is_whole():
    assert sorted(panels(LAYOUT['layout'])) == sorted(LAYOUT['configById'])
    kinds = {name.split('!')[0] for name in LAYOUT['configById']}
    assert {'3D', 'Image', 'Plot'} <= kinds
    bands = {p['paths'][0]['value']: p['maxYValue'] for p in LAYOUT['configById'].values()
             if 'maxYValue' in p}
    from omp_sim.metrics import PAPER as FIGURES
    band = FIGURES['error_band']
    assert bands == pytest.approx({'/master/e_p.vector.x': band['x_m'],
                                   '/master/e_p.vector.y': band['y_m'],
                                   '/master/e_p.vector.z': band['theta_rad']}, rel=1e-3)
