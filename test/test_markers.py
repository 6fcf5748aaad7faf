"""The 3D view's markers and the Foxglove layout: geometry, and what third-party readers see."""

import json
import math

from helpers import PAPER, PAPER_PLATFORM, REPO
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config
from omp_control.model import wheel_positions
from omp_perception.camera import CameraParams
from omp_ros import topics
from omp_ros.markers import marker_array, TRACK_EVERY
from omp_ros.msgs import quaternion_to_yaw
import pytest
from rclpy.serialization import serialize_message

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
