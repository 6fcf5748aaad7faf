"""Camera rendering, the line detector (eq 24) and the compass, against known geometry."""

import dataclasses
import functools
import math

from helpers import PAPER as PAPER_CONFIG
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import load_config
from omp_control.errors import ConfigError
from omp_control.paths import Circle, FigureEight, Line
from omp_perception.camera import CameraParams
from omp_perception.compass import CompassParams, heading
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_perception.noise import rng_for, seed_for
from omp_sim.sensors import CameraModel, encoder_angle, magnetic_field, Scene, TrackFeatures
import pytest

P = load_config(PAPER_CONFIG).params
CAM = CameraParams.from_params(P)
SCENE = Scene.from_params(P)
DETECTOR = LineDetector(DetectorParams.from_params(P), CAM)


def on_circle(phi, radial, heading_error, R=0.3):
    """Return a pose `radial` outside the ccw circle at polar angle phi, `heading_error` off."""
    return (
        (R + radial) * math.cos(phi), (R + radial) * math.sin(phi),
        phi + math.pi / 2 + heading_error)


def measured_error(detection, theta):
    """e_p from the detection by eq 25."""
    c, s = math.cos(theta), math.sin(theta)
    return (c * detection.e1 - s * detection.e2, s * detection.e1 + c * detection.e2, detection.e3)


CASES = [
    (0.3, 0.0, 0.0), (1.0, 0.01, 0.0), (2.0, -0.02, 0.05), (4.0, 0.005, -0.1), (5.5, -0.015, 0.08)]


@pytest.mark.parametrize('noisy', [False, True])
@pytest.mark.parametrize('phi, radial, dtheta', CASES)
def test_camera_e_p_matches_the_true_error_on_the_circle(phi, radial, dtheta, noisy):
    pose = on_circle(phi, radial, dtheta)
    image = CameraModel(CAM, Circle(0.3), SCENE).render(pose, seed_for(3, 1, 7) if noisy else None)
    d = DETECTOR.detect(image)
    assert d.found
    true = (radial * math.cos(phi), radial * math.sin(phi), dtheta)
    got = measured_error(d, pose[2])
    assert_allclose(got[:2], true[:2], atol=1e-4)  # 0.1 mm
    # eq 24's e3 is the chord's direction: on the 0.3 m arc it differs from the tangent at the
    # nearest point by up to 0.22 deg at 4.6 deg and 1.5 cm off (vanishing on the path), and
    # the pixel noise adds some 0.04 deg
    assert got[2] == pytest.approx(true[2], abs=math.radians(0.3))


@pytest.mark.parametrize('offset', [(0.0, 0.0), (0.02, 0.0), (0.01, -0.015)])
@pytest.mark.parametrize('lateral, dtheta', [(0.0, 0.0), (0.012, 0.0), (-0.008, 0.04)])
def test_straight_line_with_mount_offset(offset, lateral, dtheta):
    """
    On a straight line the geometry is exact.

    e_x, e_y to 0.05 mm, e3 to 0.06 deg (sub-pixel bias).
    """
    cam = CameraParams(**{**CAM.__dict__, 'mount_offset': offset})
    det = LineDetector(DetectorParams.from_params(P), cam)
    pose = (0.5, lateral, dtheta)  # line along +x through the origin
    scene = Scene(**{**SCENE.__dict__, 'noise_std': 0.0})
    d = det.detect(CameraModel(cam, Line((-1.0, 0.0), (2.0, 0.0)), scene).render(pose, None))
    assert d.found
    got = measured_error(d, dtheta)
    assert_allclose(got[:2], (0.0, lateral), atol=5e-5)
    assert got[2] == pytest.approx(dtheta, abs=1e-3)


def test_detection_reduces_to_eq24_for_a_centred_camera():
    pose = on_circle(1.2, 0.01, 0.03)
    d = DETECTOR.detect(CameraModel(CAM, Circle(0.3), SCENE).render(pose, None))
    (x_A, y_A), (x_B, y_B) = d.A, d.B
    e3 = math.atan((x_A - x_B) / (y_A - y_B))
    center = (CAM.width - 1) / 2  # 117, as in the paper
    assert center == 117
    e1, e2 = (center - d.m_x) * math.sin(e3), (center - d.m_x) * math.cos(e3)  # eq 24 [px]
    assert d.e3 == e3
    mpp = CAM.metres_per_pixel
    assert_allclose((d.e1, d.e2), (e1 * mpp * math.cos(e3), e2 * mpp * math.cos(e3)), atol=1e-6)


@pytest.mark.parametrize(
    'name, image',
    [
        ('blank floor', np.full((CAM.height, CAM.width), 200, np.uint8)),
        (
            'noise only',
            np.clip(
                np.random.default_rng(0).normal(200, 6, (CAM.height, CAM.width)), 0, 255
            ).astype(np.uint8),
        ),
    ],
)
def test_no_line_is_reported(name, image):
    d = DETECTOR.detect(image)
    assert not d.found and math.isnan(d.e1)


def test_platform_off_the_line_loses_it():
    model = CameraModel(CAM, Circle(0.3), SCENE)
    d = DETECTOR.detect(model.render(on_circle(0.0, 0.2, 0.0), None))
    assert not d.found


def test_rendered_frames_are_a_function_of_their_period():
    model, pose = CameraModel(CAM, Circle(0.3), SCENE), on_circle(0.5, 0.0, 0.0)
    a, b, c = (model.render(pose, seed_for(1, 1, s)) for s in (4, 4, 5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.std(a[:, :60].astype(float)) == pytest.approx(SCENE.noise_std, rel=0.1)  # floor only
    assert a.shape == (CAM.height, CAM.width) and a.dtype == np.uint8


@pytest.mark.parametrize('theta', [0.0, 0.5, -2.0, 3.1, math.pi])
def test_compass_reads_the_heading_to_its_resolution(theta):
    bx, by, _ = magnetic_field(theta, 2e-5, -4e-5)
    exact = CompassParams(noise_std=0.0, bias=0.0, resolution=0.1)
    got = heading(bx, by, exact, None)
    assert abs(math.remainder(got - theta, 2 * math.pi)) <= math.radians(0.05) + 1e-12
    assert round(math.degrees(got) / 0.1, 6) == pytest.approx(
        round(math.degrees(got) / 0.1), abs=1e-6)


def test_compass_bias_and_noise():
    bx, by, _ = magnetic_field(0.3, 2e-5, -4e-5)
    biased = CompassParams(noise_std=0.0, bias=2.0, resolution=0.1)
    assert heading(bx, by, biased, None) == pytest.approx(
        0.3 + math.radians(2.0), abs=math.radians(0.05))
    noisy = CompassParams(noise_std=1.0, bias=0.0, resolution=0.1)
    errors = [math.degrees(heading(bx, by, noisy, rng_for(1, 2, k)) - 0.3) for k in range(2000)]
    assert np.std(errors) == pytest.approx(1.0, rel=0.1)
    assert abs(np.mean(errors)) < 0.1


@pytest.mark.parametrize('angle', [0.0, 1e-4, 0.5, -0.7, 123.4])
def test_encoder_reports_whole_counts(angle):
    cpr = 20000
    reported = encoder_angle(angle, cpr)
    counts = reported * cpr / (2 * math.pi)
    assert counts == pytest.approx(round(counts), abs=1e-6)
    assert 0.0 <= angle - reported < 2 * math.pi / cpr


def synthetic(kind):
    """Return a frame of the line 4 mm left of the centre, changed as ``kind`` says."""
    import cv2

    pose = on_circle(1.0, -0.004, 0.0)
    image = CameraModel(CAM, Circle(0.3), SCENE).render(pose, seed_for(5, 1, 1))
    rng = np.random.default_rng(3)
    if kind == 'blank floor':
        return np.full_like(image, 200), None
    if kind == 'all dark':
        return np.full_like(image, 30), None
    if kind == 'noise':
        return np.clip(rng.normal(160, 60, image.shape), 0, 255).astype(np.uint8), None
    if kind == 'glare spots':  # saturated reflections on the floor, off the line
        for c in ((20, 30), (200, 90), (215, 20)):
            cv2.circle(image, c, 12, 255, -1)
    elif kind == 'gamma 0.5':
        image = (255 * (image / 255.0) ** 0.5).astype(np.uint8)
    elif kind == 'gamma 2':
        image = (255 * (image / 255.0) ** 2.0).astype(np.uint8)
    elif kind == 'blurred':
        image = cv2.GaussianBlur(image, (9, 9), 3.0)
    return image, pose


@pytest.mark.parametrize(
    'kind', ['blank floor', 'all dark', 'noise', 'glare spots', 'gamma 0.5', 'gamma 2', 'blurred'])
def test_synthetic_frames_give_the_line_or_nothing(kind):
    image, pose = synthetic(kind)
    d = DETECTOR.detect(image)
    if pose is None:
        assert not d.found, kind  # never a line where there is none
    else:
        assert d.found, kind
        true = (-0.004 * math.cos(1.0), -0.004 * math.sin(1.0))
        assert_allclose(measured_error(d, pose[2])[:2], true, atol=2e-4)


def test_the_detector_flags_the_line_lost_after_n_frames():
    det = LineDetector(DetectorParams.from_params(P), CAM)  # lost_frames: 2
    line, _ = synthetic('blurred')
    blank, _ = synthetic('blank floor')
    flags = []
    for stamp, image in enumerate((line, blank, blank, blank, line)):
        det.track(image, stamp)
        flags.append(det.lost)
    assert flags == [False, False, True, True, False]
    det.track(blank, 10)
    det.track(blank, 10)  # the same frame sent again: still one frame without the line
    assert not det.lost


def through(path, s_values, lateral=0.001, dtheta=0.02, seed=None):
    """Return (pose, image) along a path at arc lengths s, `lateral` left of it, `dtheta` off."""
    model = CameraModel(CAM, path, SCENE)
    g = path.sample(np.asarray(s_values))
    for k, (x, y, h) in enumerate(zip(g.x, g.y, g.heading)):
        pose = (x - lateral * math.sin(h), y + lateral * math.cos(h), h + dtheta)
        yield pose, model.render(pose, None if seed is None else seed_for(seed, 1, k))


@pytest.mark.parametrize('noisy', [False, True])
@pytest.mark.parametrize('branch', [0.0, 0.5])  # the crossing on the way out and on the way back
def test_the_tracked_line_goes_straight_through_a_crossing(noisy, branch):
    """Every 1 mm from 6 cm before the figure-eight's crossing to 6 cm after it."""
    path = FigureEight(0.4)
    s_c = branch * path.length  # the crossing, at the centre
    det = LineDetector(DetectorParams.from_params(P), CAM)
    held = 0
    s = s_c + np.arange(-0.06, 0.0605, 0.001)
    for pose, image in through(path, s, seed=9 if noisy else None):
        d = det.track(image)
        assert d.found
        held += d.held > 0
        e = measured_error(d, pose[2])
        h = pose[2] - 0.02
        assert_allclose(e[:2], (-0.001 * math.sin(h), 0.001 * math.cos(h)), atol=3e-4)
        assert e[2] == pytest.approx(0.02, abs=math.radians(0.6))
    assert held >= 20  # the other branch covered a row for part of the way
    for s in s_c + np.array([-0.03, -0.01, 0.0, 0.01, 0.03]):  # afresh: the branch it heads along
        pose, image = next(through(path, [s]))
        d = DETECTOR.detect(image)
        assert d.found and measured_error(d, pose[2])[2] == pytest.approx(0.02, abs=0.01)


def test_a_second_line_in_view_does_not_pull_the_tracked_one():
    """Two parallel lines 3 cm apart (a junction's branch): the track stays on its own."""
    ours, other = Line((0.0, 0.0), (1.0, 0.0)), Line((0.0, 0.03), (1.0, 0.03))
    det = LineDetector(DetectorParams.from_params(P), CAM)
    first = CameraModel(CAM, ours, SCENE).render((0.2, 0.004, 0.0), None)
    assert det.track(first).found
    for x in np.arange(0.2, 0.3, 0.005):
        pose = (x, 0.004, 0.0)
        both = np.minimum(CameraModel(CAM, ours, SCENE).render(pose, None),
                          CameraModel(CAM, other, SCENE).render(pose, None))
        d = det.track(both)
        assert d.found and measured_error(d, 0.0)[1] == pytest.approx(0.004, abs=2e-4)


def test_a_track_does_not_turn_an_all_dark_frame_into_a_line():
    det = LineDetector(DetectorParams.from_params(P), CAM)
    line, _ = synthetic('blurred')
    dark, _ = synthetic('all dark')
    assert det.track(line).found
    assert not det.track(dark).found
    assert det.track(line).found  # afresh again


@pytest.mark.parametrize('noisy', [False, True])
@pytest.mark.parametrize('dash, gap', [(0.05, 0.02), (0.03, 0.03), (0.1, 0.04)])
def test_a_dashed_line_is_tracked_across_its_gaps(dash, gap, noisy):
    """Every 2 mm over 30 cm of a dashed circle: found in every frame, gaps held."""
    circle = Circle(0.3)
    model = CameraModel(CAM, circle, SCENE, TrackFeatures(dash_length=dash, gap_length=gap))
    det = LineDetector(DetectorParams.from_params(P), CAM)
    held = 0
    for k, s in enumerate(np.arange(0.0, 0.3, 0.002)):
        pose = on_circle(s / 0.3, 0.002, 0.01)
        image = model.render(pose, seed_for(4, 1, k) if noisy else None)
        d = det.track(image)
        assert d.found, s
        held += d.held > 0
        e = measured_error(d, pose[2])
        assert_allclose(e[:2], (0.002 * math.cos(s / 0.3), 0.002 * math.sin(s / 0.3)), atol=4e-4)
    assert held > 10  # its gaps passed under the rows


def test_a_gap_longer_than_the_view_is_no_line():
    """Dashes 6 cm long 10 cm apart: in the middle of a gap no row sees the line."""
    model = CameraModel(CAM, Line((0.0, 0.0), (1.0, 0.0)), SCENE,
                        TrackFeatures(dash_length=0.06, gap_length=0.10))
    det = LineDetector(DetectorParams.from_params(P), CAM)
    assert det.track(model.render((0.03, 0.0, 0.0), None)).found  # on a dash
    assert not det.track(model.render((0.11, 0.0, 0.0), None)).found  # 5 cm into the gap


def test_the_end_of_a_line_is_where_the_line_is_lost():
    """Driving off the end of a line: found while a row still sees it, then lost."""
    model = CameraModel(CAM, Line((0.0, 0.0), (0.5, 0.0)), SCENE)
    det = LineDetector(DetectorParams.from_params(P), CAM)
    found = [det.track(model.render((x, 0.0, 0.0), None)).found
             for x in np.arange(0.4, 0.6, 0.005)]
    last = np.flatnonzero(found).max()
    assert all(found[:last + 1]) and not any(found[last + 1:])
    view = CAM.height * CAM.metres_per_pixel / 2  # [m] the image reaches this far either side
    assert 0.5 + 0.3 * view <= 0.4 + last * 0.005 <= 0.5 + view  # to the far rows' last sight


@pytest.mark.parametrize('noisy', [False, True])
@pytest.mark.parametrize('path', [Circle(0.15), Circle(0.3), Circle(0.6),
                                  Circle(0.3, direction='cw'), Line((0.0, 0.0), (1.0, 0.2))],
                         ids=['circle 0.15', 'circle 0.3', 'circle 0.6', 'circle 0.3 cw', 'line'])
def test_the_detector_measures_the_lines_curvature(path, noisy):
    """
    Over rows across the frame: the path's curvature, its sign (left is +) included.

    The rows see a thick line, whose cuts centre slightly off its middle curve: 1.2 % sharper
    at 0.15 m.
    """
    det = LineDetector(DetectorParams.from_params(P), CAM)
    s = np.linspace(0.05, min(path.length, 1.0) - 0.05, 40)
    got = np.array([det.track(image).kappa for _, image in
                    through(path, s, lateral=0.002, dtheta=0.03, seed=2 if noisy else None)])
    kappa = path.sample(s).curvature
    assert_allclose(got, kappa, rtol=0.015, atol=0.3 if noisy else 0.03)
    assert_allclose(np.mean(got), np.mean(kappa), rtol=0.015, atol=0.03)


def test_no_curvature_without_its_rows():
    """curvature_rows 0: none measured; fewer than 3 rows cannot give one."""
    import dataclasses

    params = DetectorParams.from_params(P)
    image = next(through(Circle(0.3), [0.5]))[1]
    d = LineDetector(dataclasses.replace(params, curvature_rows=0), CAM).detect(image)
    assert d.found and math.isnan(d.kappa) and d.fitted == 0
    assert DETECTOR.detect(image).fitted == 7
    with pytest.raises(ValueError, match='line_detector.curvature_rows'):
        LineDetector(dataclasses.replace(params, curvature_rows=2), CAM)


@pytest.mark.parametrize('path', [Circle(0.3), FigureEight(0.5), Line((0.0, 0.0), (1.0, 0.2))],
                         ids=['circle', 'figure eight', 'line'])
def test_a_detector_without_the_curvature_fit_finds_the_same_line(path):
    """Its rows measured and tracked alike, frame after frame: only kappa and fitted differ."""
    fitting, plain = LineDetector(DetectorParams.from_params(P), CAM), LineDetector(
        DetectorParams.from_params(P), CAM, curvature=False)
    s = np.linspace(0.05, min(path.length, 1.5) - 0.05, 30)
    for _, image in through(path, s, lateral=0.003, dtheta=0.05, seed=4):
        a, b = fitting.track(image), plain.track(image)
        assert a.found and a.fitted == 7 and math.isfinite(a.kappa)
        assert b.fitted == 0 and math.isnan(b.kappa)
        assert dataclasses.replace(a, kappa=b.kappa, fitted=0) == b
    assert fitting.missing == plain.missing == 0


@pytest.mark.parametrize('name, value', [('line_detector.curvature_rows', 2),
                                         ('line_detector.rows', [0.5, 0.505])])
def test_detector_rows_that_cannot_work_are_refused_with_the_configuration(name, value):
    """Before any node starts: one ConfigError naming the field."""
    from omp_control.errors import ConfigError
    from omp_sim.components import graph_config

    with pytest.raises(ConfigError) as err:
        graph_config({**P, name: value})
    assert err.value.field == name


# --- a pinhole camera: the floor grid -----------------------------------------------------------

PINHOLE = CameraParams.from_params({**P, 'camera.model': 'pinhole'})
#: a 320x240 camera with a wide lens, 12 cm up, tilted forward (a little rolled and yawed)
TILTED = dataclasses.replace(
    PINHOLE, width=320, height=240, K=(300.0, 305.0, 161.0, 119.5),
    D=(-0.3, 0.1, 0.001, -0.002, -0.02), mount_pose=(0.05, 0.01, 0.12, 0.02, 0.9, 0.03),
    mirrored=False)
TILTED_DETECTOR = dataclasses.replace(DetectorParams.from_params(P), ahead=(0.24, 0.12))
_SUB = (0.25, 0.75)  # [px] the sub-pixel samples of a rendered pixel, along each axis


@functools.lru_cache(maxsize=None)
def floor_of_pixels(camera):
    """Return the floor points (x, y) [m] of each pixel's 2x2 samples (NaN: above the horizon)."""
    u, v = np.meshgrid(np.arange(camera.width) - 0.5, np.arange(camera.height) - 0.5)
    return [camera.pixel_to_body(u + du, v + dv) for du in _SUB for dv in _SUB]


def render_floor(camera, distance, line_width=CAM.line_width):
    """Return a camera's image of the floor: 40 grey within half the line's width, else 200."""
    grey = [np.where(distance(x, y) <= 0.5 * line_width, 40.0, 200.0)
            for x, y in floor_of_pixels(camera)]
    return np.rint(np.mean(grey, axis=0)).astype(np.uint8)  # above the horizon: floor (NaN > w)


def straight(lateral, angle):
    """Return the distance [m] to a straight line through (0, lateral) along ``angle`` [rad]."""
    return lambda x, y: np.abs(-x * math.sin(angle) + (y - lateral) * math.cos(angle))


def test_a_pinhole_camera_of_the_ideal_cameras_figures_measures_as_it():
    """The table's pinhole defaults: the floor grid is the image, the detections the same."""
    ideal, pinhole = DETECTOR, LineDetector(DetectorParams.from_params(P), PINHOLE)
    for phi in (0.3, 2.0, 4.0):
        image = CameraModel(CAM, Circle(0.3), SCENE).render(
            on_circle(phi, 0.01, 0.05), seed_for(3, 1, 7))
        a, b = ideal.detect(image), pinhole.detect(image)
        assert a.found and b.found
        assert_allclose((b.e1, b.e2, b.e3, b.kappa), (a.e1, a.e2, a.e3, a.kappa), atol=1e-12)
        assert_allclose(pinhole.image_points(b), ideal.image_points(a), atol=1e-9)


@pytest.mark.parametrize('lateral, angle', [
    (0.0, 0.0), (0.01, 0.1), (-0.02, -0.2), (0.03, 0.3), (-0.005, 0.45)])
def test_a_tilted_distorted_camera_measures_the_line_on_the_floor(lateral, angle):
    """e1, e2 to 1 mm, e3 to 0.5 deg: the error vector from the line's nearest point."""
    det = LineDetector(TILTED_DETECTOR, TILTED)
    d = det.detect(render_floor(TILTED, straight(lateral, angle)))
    assert d.found
    foot = lateral * math.cos(angle) * np.array([-math.sin(angle), math.cos(angle)])  # [m]
    assert_allclose((d.e1, d.e2), -foot, atol=1e-3)
    assert d.e3 == pytest.approx(-angle, abs=math.radians(0.5))
    assert d.kappa == pytest.approx(0.0, abs=0.1)
    # the points it reports are the camera image's, on the line
    u, v = np.array(det.image_points(d)).T
    x, y = TILTED.pixel_to_body(u, v)
    assert_allclose(straight(lateral, angle)(x, y), 0.0, atol=1e-3)


@pytest.mark.parametrize('radius', [0.3, -0.4])
def test_a_tilted_camera_measures_the_curvature_on_the_floor(radius):
    """A circle through (0.18, 0) heading along x, to the left (+) or right (-): 1 / R."""
    centre = (0.18, radius)
    det = LineDetector(TILTED_DETECTOR, TILTED)
    d = det.detect(render_floor(
        TILTED, lambda x, y: np.abs(np.hypot(x - centre[0], y - centre[1]) - abs(radius))))
    assert d.found
    assert d.kappa == pytest.approx(1.0 / radius, rel=0.05)


@pytest.mark.parametrize('ahead, reason', [
    ((0.24, 0.2395), 'at least 2 grid rows'),
    ((0.9, 0.6), 'no pixel of the camera sees the floor from 0.5970 to 0.9030 m ahead'),
    ((0.24, 0.0), "row B at x = .* out of the camera's view"),
])
def test_rows_a_pinhole_camera_does_not_see_are_refused(ahead, reason):
    with pytest.raises(ConfigError, match=reason) as err:
        LineDetector(dataclasses.replace(TILTED_DETECTOR, ahead=ahead), TILTED)
    assert err.value.field == 'line_detector.ahead'
