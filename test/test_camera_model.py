"""The camera model: pinhole K, distortion D and the mount pose, and the ideal camera in it."""

from dataclasses import replace
import math

from helpers import PAPER
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
from omp_control.config import load_config
from omp_control.errors import ConfigError
from omp_perception.camera import CameraParams
import pytest

P = load_config(PAPER).params
IDEAL = CameraParams.from_params(P)
PINHOLE = CameraParams.from_params({**P, 'camera.model': 'pinhole'})
#: a 640x480 camera with a wide lens, 12 cm up, tilted forward (and a little rolled, yawed)
REAL = replace(PINHOLE, width=640, height=480, K=(600.0, 610.0, 322.5, 238.0),
               D=(-0.3, 0.1, 0.001, -0.002, -0.02), mount_pose=(0.05, 0.01, 0.12, 0.02, 0.9, 0.03),
               mirrored=False)
CAMERAS = {
    'tilted': REAL,
    'tilted, mirrored': replace(REAL, mirrored=True),
    'straight down, rational_polynomial': replace(
        REAL, D=(0.2, -0.1, 0.001, 0.002, 0.01, 0.3, -0.1, 0.02),
        mount_pose=(0.1, -0.02, 0.2, 0.0, math.pi / 2, 0.5)),
    'looking far (horizon in view)': replace(REAL, mount_pose=(0.0, 0.0, 0.1, 0.0, 0.15, 0.0)),
}


def grid(camera, step=8.0):
    """Return every ``step``-th column and row of the camera's image [px]."""
    return np.meshgrid(np.arange(0.0, camera.width, step), np.arange(0.0, camera.height, step))


def test_the_ideal_camera_is_the_paper_calibration_to_the_last_digit():
    """The old formula: x = x0 + (centre row - row) mpp, y = y0 + (column - centre column) mpp."""
    cam = replace(IDEAL, mount_offset=(0.013, -0.007))
    u, v = grid(cam, 1.0)
    x, y = cam.pixel_to_body(u, v)
    uc, vc = (cam.width - 1) / 2.0, (cam.height - 1) / 2.0
    assert_array_equal(x, 0.013 + (vc - v) * cam.metres_per_pixel)
    assert_array_equal(y, -0.007 + (u - uc) * cam.metres_per_pixel)


@pytest.mark.parametrize('offset', [(0.0, 0.0), (0.013, -0.007)])
def test_the_ideal_camera_is_the_pinhole_model_of_its_intrinsics_and_pose(offset):
    """The table's pinhole defaults are the ideal camera; its K, D and pose give its pixels."""
    ideal = replace(IDEAL, mount_offset=offset)
    pinhole = replace(PINHOLE, mount_pose=(*offset, *PINHOLE.mount_pose[2:]))
    assert (pinhole.intrinsics, pinhole.distortion, pinhole.pose, pinhole.flipped) == (
        ideal.intrinsics, ideal.distortion, ideal.pose, ideal.flipped)
    u, v = grid(ideal, 1.0)
    assert_allclose(pinhole.pixel_to_body(u, v), ideal.pixel_to_body(u, v), rtol=0, atol=1e-15)
    x, y = ideal.pixel_to_body(u, v)
    assert_allclose(pinhole.body_to_pixel(x, y), ideal.body_to_pixel(x, y), rtol=0, atol=1e-9)
    assert_allclose(ideal.body_to_pixel(x, y), (u, v), rtol=0, atol=1e-9)


@pytest.mark.parametrize('camera', CAMERAS.values(), ids=CAMERAS.keys())
def test_pixel_to_floor_to_pixel_round_trips(camera):
    u, v = grid(camera)
    x, y = camera.pixel_to_body(u, v)
    seen = np.isfinite(x)
    assert seen.mean() > 0.5
    back = camera.body_to_pixel(x[seen], y[seen])
    assert_allclose(back, (u[seen], v[seen]), rtol=0, atol=1e-6)


@pytest.mark.parametrize('camera', CAMERAS.values(), ids=CAMERAS.keys())
def test_floor_to_pixel_to_floor_round_trips(camera):
    u, v = grid(camera, 40.0)
    x, y = camera.pixel_to_body(u, v)
    seen = np.isfinite(x)
    x, y = x[seen], y[seen]
    assert_allclose(camera.pixel_to_body(*camera.body_to_pixel(x, y)), (x, y), rtol=0, atol=1e-9)


def test_a_pinhole_straight_down_maps_by_its_height_and_focal_lengths():
    """Not mirrored: columns grow to the right (-y), rows to the back (-x), h / f apart."""
    cam = replace(REAL, D=(0.0,) * 5, mount_pose=(0.1, 0.02, 0.25, 0.0, math.pi / 2, 0.0))
    fx, fy, cx, cy = cam.intrinsics
    x, y = cam.pixel_to_body(cx + np.array([0.0, 30.0, 0.0]), cy + np.array([0.0, 0.0, 20.0]))
    assert_allclose(x, [0.1, 0.1, 0.1 - 20.0 * 0.25 / fy], atol=1e-15)
    assert_allclose(y, [0.02, 0.02 - 30.0 * 0.25 / fx, 0.02], atol=1e-15)


@pytest.mark.parametrize('pitch', [0.3, 0.9, 1.2])
def test_the_principal_ray_of_a_tilted_camera_meets_the_floor_ahead_by_its_height(pitch):
    cam = replace(REAL, D=(0.0,) * 5, mount_pose=(0.05, 0.0, 0.12, 0.0, pitch, 0.0))
    x, y = cam.pixel_to_body(cam.K[2], cam.K[3])
    assert_allclose((x, y), (0.05 + 0.12 / math.tan(pitch), 0.0), atol=1e-12)


def test_a_ray_above_the_horizon_and_a_point_behind_the_camera_are_nan():
    cam = CAMERAS['looking far (horizon in view)']
    u, v = grid(cam)
    x, y = cam.pixel_to_body(u, v)
    # the top rows look above the horizon, the bottom ones at the floor
    assert np.isnan(x[0]).all() and np.isnan(y[0]).all() and np.isfinite(x[-1]).all()
    behind_u, behind_v = cam.body_to_pixel(np.array([-0.5, 0.5]), np.array([0.0, 0.0]))
    assert np.isnan(behind_u[0]) and np.isnan(behind_v[0]) and np.isfinite(behind_u[1])


def test_a_camera_info_of_the_ideal_camera_keeps_it_and_another_makes_a_pinhole():
    fx, fy, cx, cy = IDEAL.intrinsics
    assert IDEAL.with_intrinsics([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], [0.0] * 5) is IDEAL
    k = [fx / 2, 0.0, cx, 0.0, fy / 2, cy, 0.0, 0.0, 1.0]
    cam = IDEAL.with_intrinsics(k, [0.0] * 5)
    assert not cam.ideal and cam.pose == IDEAL.pose and cam.flipped
    u, v = grid(IDEAL, 4.0)
    x, y = IDEAL.pixel_to_body(u, v)
    assert_allclose(cam.pixel_to_body(u, v), (2.0 * x, 2.0 * y), atol=1e-15)  # f halved


@pytest.mark.parametrize('fields, field, reason', [
    ({'K': (0.0, 610.0, 320.0, 240.0)}, 'camera.K', 'fx = 0.0'),
    ({'K': (600.0, math.nan, 320.0, 240.0)}, 'camera.K', 'finite'),
    ({'K': (600.0, 610.0, 700.0, 240.0)}, 'camera.K', 'principal point .* off the 640x480'),
    ({'K': (600.0, 610.0, 320.0, -1.0)}, 'camera.K', 'principal point'),
    ({'D': (0.1, 0.0, 0.0, 0.0)}, 'camera.D', '5 or 8'),
    ({'D': (0.1, 0.0, math.inf, 0.0, 0.0)}, 'camera.D', 'finite'),
    ({'mount_pose': (0.0, 0.0, 0.0, 0.0, 0.9, 0.0)}, 'camera.mount_pose', 'above the floor'),
    ({'mount_pose': (0.0, 0.0, 0.1, 0.0, -0.8, 0.0)}, 'camera.mount_pose', 'does not see'),
    ({'mount_pose': (0.0, 0.0, 0.1, 0.0, 0.9)}, 'camera.mount_pose', '6 finite'),
])
def test_a_camera_the_model_cannot_be_is_refused_naming_the_field(fields, field, reason):
    with pytest.raises(ConfigError, match=reason) as err:
        replace(REAL, **fields)
    assert err.value.field == field


def test_the_pinhole_parameters_are_checked_against_the_image_size():
    with pytest.raises(ConfigError, match='camera.K: principal point .* off the 235x121'):
        CameraParams.from_params({**P, 'camera.model': 'pinhole',
                                  'camera.K': (2000.0, 2000.0, 117.0, 600.0)})


def test_the_ideal_cameras_footprint_is_its_image_corners_on_the_floor():
    w, h = IDEAL.width - 1, IDEAL.height - 1
    corners = np.column_stack(IDEAL.pixel_to_body(np.array([0, w, w, 0]), np.array([0, 0, h, h])))
    assert_array_equal(IDEAL.footprint(), corners)


@pytest.mark.parametrize('name', CAMERAS)
def test_a_pinhole_footprint_traces_the_image_border_on_the_floor(name):
    camera = CAMERAS[name]
    outline = camera.footprint(per_side=16)
    assert np.isfinite(outline).all()
    u, v = camera.body_to_pixel(outline[:, 0], outline[:, 1])
    w, h = camera.width - 1, camera.height - 1
    # each point is seen on the border, a pixel of the first or last row or column
    off_border = np.minimum.reduce([np.abs(u), np.abs(u - w), np.abs(v), np.abs(v - h)])
    assert_allclose(off_border, 0.0, atol=1e-3)
    # round the border in order: the pixels' angle about the image centre always turns one way
    turn = np.diff(np.unwrap(np.arctan2(v - h / 2, u - w / 2)))
    assert (np.sign(turn) == np.sign(turn[0])).all()
    # 16 a side; a camera that sees the horizon leaves out what lies above it
    assert (len(outline) < 64) if 'horizon' in name else (len(outline) == 64)
