"""
The simulated camera through its model: a pinhole camera's image is the floor its pixels see.

Tilted, distorted cameras of any size: each pixel shows the grey of the floor point its ray
meets (the line, the floor, a texture), the floor's grey where it meets none within the
rendered range; the vignetting and the pixel noise are the camera image's; the ideal camera
renders as it always has, and a pinhole camera that is the ideal one renders its image
(plant_sim's frames of the model: test_camera_encodings).
"""

from dataclasses import replace
import math

from helpers import EXPERIMENT, PAPER, REPO, run
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
from omp_cli.sim import main as sim_main
from omp_control.config import load_config
from omp_control.errors import ConfigError
from omp_control.paths import Circle, Line
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_perception.noise import seed_for
from omp_sim.sensors import (
    camera_model, CameraModel, floor_grid, ProjectedCamera, Scene, TrackFeatures)
import pytest

pytestmark = pytest.mark.forks  # omp-sim's figure worker forks

TILTED = REPO / 'config' / 'camera_usb_tilted.yaml'
P = load_config([PAPER, EXPERIMENT]).params
USB = load_config([PAPER, EXPERIMENT, TILTED]).params
PLAIN = Scene(noise_std=0.0)  # [grey] the levels alone
IDEAL = CameraParams.from_params(P)


def pinhole(width, height, k, d, pose, mirrored=False) -> CameraParams:
    return CameraParams(width, height, 0.0005, (0.0, 0.0), 0.019, 'pinhole', k, d, pose,
                        mirrored)


#: straight down, tilted and distorted (the USB camera), askew (rolled, yawed, off-centre,
#: mirrored) and looking at the horizon (its top rows see no floor)
CAMERAS = {
    'down': pinhole(320, 240, (300.0, 300.0, 159.5, 119.5), (0.0,) * 5,
                    (0.0, 0.0, 0.1, 0.0, math.pi / 2, 0.0)),
    'usb': CameraParams.from_params(USB),
    'askew': pinhole(400, 300, (380.0, 370.0, 190.0, 160.0), (-0.2, 0.05, 0.001, 0.001, 0.0),
                     (0.05, 0.02, 0.15, 0.05, 0.9, 0.2), mirrored=True),
    'horizon': pinhole(320, 240, (250.0, 250.0, 160.0, 120.0), (-0.1, 0.0, 0.0, 0.0, 0.0),
                       (-0.05, 0.0, 0.1, 0.0, 0.35, 0.0)),
}


def floor_points(camera: CameraParams, pose, reach: float):
    """Return the global floor point (x, y) [m] every pixel sees within ``reach`` (NaN: none)."""
    rows, cols = np.mgrid[0:camera.height, 0:camera.width]
    bx, by = camera.pixel_to_body(cols, rows)
    far = ~(np.hypot(bx, by) <= reach)
    bx[far], by[far] = np.nan, np.nan
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    return x + c * bx - s * by, y + s * bx + c * by


@pytest.mark.parametrize('name', CAMERAS)
def test_each_pixel_shows_the_floor_point_its_ray_meets(name):
    camera = CAMERAS[name]
    res, reach = 0.0005, 0.5  # [m/px, m] the floor grid, the floor rendered
    pose = (0.3, 0.012, 0.3)  # the line y = 0 askew across the view
    image = ProjectedCamera(camera, Line((-1.0, 0.0), (2.0, 0.0)), PLAIN, resolution=res,
                            reach=reach).render(pose, None)
    assert image.shape == (camera.height, camera.width) and image.dtype == np.uint8
    x, y = floor_points(camera, pose, reach)
    off = np.abs(y)  # [m] from the line's middle
    half = 0.5 * camera.line_width  # [m]
    # the line as the ideal camera draws it: its edge anti-aliased over 3 grid px
    inside, outside = off < half - 3 * res, ~(off <= half + 3 * res)  # NaN: outside
    assert inside.sum() > 1000 and outside.sum() > 1000
    assert_array_equal(image[inside], PLAIN.line_level)
    assert_array_equal(image[outside], PLAIN.floor_level)


def test_pixels_that_see_no_floor_in_range_show_the_floor_grey():
    camera, reach = CAMERAS['horizon'], 0.3  # [m]
    textured = TrackFeatures(texture_level=10.0, texture_scale=0.004)
    pose = (2.0, 2.0, 0.0)  # no line in view: the floor's texture only
    image = ProjectedCamera(camera, Circle(0.3), PLAIN, textured, reach=reach).render(pose, None)
    bx, by = camera.pixel_to_body(*np.mgrid[0:camera.height, 0:camera.width][::-1])
    seen = np.hypot(bx, by) <= reach
    assert 0 < seen.sum() < seen.size and np.isnan(bx[0]).all()  # its top row: above the horizon
    assert_array_equal(image[~seen], PLAIN.floor_level)
    assert image[seen].astype(float).std() > 3.0  # the grained floor


def test_the_pixel_noise_is_the_camera_images_and_a_function_of_its_seed():
    model = ProjectedCamera(CAMERAS['usb'], Circle(0.3), Scene())
    pose = (2.0, 2.0, 0.0)  # the floor alone
    a, b, c = (model.render(pose, seed_for(1, 1, k)) for k in (4, 4, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.astype(float).std() == pytest.approx(Scene().noise_std, rel=0.05)


def test_the_vignetting_darkens_the_camera_images_corners():
    camera, share = CAMERAS['usb'], 0.3  # [1]
    image = ProjectedCamera(camera, Circle(0.3), replace(PLAIN, vignetting=share)).render(
        (2.0, 2.0, 0.0), None)
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    uc, vc = camera.center
    r2 = (u - uc)**2 + (v - vc)**2
    expected = PLAIN.floor_level * (1.0 - share * r2 / r2.max())  # [grey]
    assert_allclose(image, expected, rtol=0, atol=0.5 + 1e-4)
    assert image[0, 0] == round(PLAIN.floor_level * (1.0 - share))


def test_a_pinhole_camera_that_is_the_ideal_one_renders_its_image():
    """The paper's camera written as a pinhole one: the same line, to a grey level and 0.05 mm."""
    as_pinhole = replace(IDEAL, model='pinhole', K=IDEAL.intrinsics, D=IDEAL.distortion,
                         mount_pose=IDEAL.pose, mirrored=IDEAL.flipped)
    detector = LineDetector(DetectorParams.from_params(P), IDEAL)
    for pose in [(0.3, 0.0, math.pi / 2), (0.31, 0.004, math.pi / 2 + 0.05)]:
        ideal = CameraModel(IDEAL, Circle(0.3), PLAIN).render(pose, None)
        seen = ProjectedCamera(as_pinhole, Circle(0.3), PLAIN,
                               resolution=IDEAL.metres_per_pixel).render(pose, None)
        assert np.abs(seen.astype(float) - ideal).mean() < 1.0  # [grey]
        a, b = detector.detect(ideal), detector.detect(seen)
        assert_allclose([b.e1, b.e2], [a.e1, a.e2], rtol=0, atol=5e-5)
        assert b.e3 == pytest.approx(a.e3, abs=math.radians(0.05))


def test_the_parameters_camera_is_the_ideal_one_or_through_its_model():
    ideal = camera_model(P, Circle(0.3))
    assert isinstance(ideal, CameraModel)
    assert_array_equal(
        ideal.render((0.3, 0.0, 1.6), 7),
        CameraModel(IDEAL, Circle(0.3), Scene.from_params(P)).render((0.3, 0.0, 1.6), 7))
    usb = camera_model(USB, Circle(0.3))
    assert isinstance(usb, ProjectedCamera)
    assert usb.grid.metres_per_pixel == USB['camera.render_resolution']
    assert usb.render((0.3, 0.0, 1.6), 7).shape == (480, 640)


@pytest.mark.parametrize('field, value, words', [
    ('camera.render_range', 0.001, 'no pixel sees the floor within 0.001 m'),
    ('camera.render_resolution', 1e-5, 'over 4096 a side'),
])
def test_a_floor_grid_it_cannot_render_is_refused_naming_the_field(
        field, value, words, tmp_path):
    camera = CAMERAS['horizon']  # its floor from 7 cm ahead
    with pytest.raises(ConfigError, match=words) as refused:
        floor_grid(camera, value if 'resolution' in field else 0.0005,
                   value if 'range' in field else 0.5)
    assert refused.value.field == field
    out = tmp_path / 'run'
    (tmp_path / 'bad.yaml').write_text(
        f'/**:\n  ros__parameters:\n    {field}: {value}\n'
        f'    camera.mount_pose: {list(camera.mount_pose)}\n', encoding='utf-8')
    code, stdout, err = run(sim_main, [
        '--config', str(PAPER), '--config', str(EXPERIMENT), '--config', str(TILTED),
        '--config', str(tmp_path / 'bad.yaml'), '--mode', 'components', '--duration', '1',
        '--out', str(out)])
    assert code == 2 and err.count('\n') == 1 and f'omp-sim: error: {field}: ' in err, err
    assert not out.exists()
