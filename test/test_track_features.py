"""
What real tracks and cameras add to the line: rendered where they are, and the detector's answer.

Each feature on synthetic frames (the camera model drawing it from the whole track): it is
where its parameters put it; the tracked line is found in every frame along it, close to the
truth; a frame without the line gives no line. Then the camera loop with every feature of
config/camera_features.yaml on, and a spur leaving the track.
"""

import dataclasses
import math

import cv2

from helpers import EXPERIMENT, late_errors, PAPER
import numpy as np
from numpy.testing import assert_allclose
from omp_control.config import config_from_parameters, load_config
from omp_control.paths import Circle, closest_along, Line
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
from omp_perception.noise import seed_for
from omp_sim.components import simulate_components
from omp_sim.metrics import BAND
from omp_sim.sensors import CameraModel, Scene, TrackFeatures
import pytest

P = load_config(PAPER).params
CAM = CameraParams.from_params(P)
# the config's grey levels and pixel noise; no shadow, glare, vignetting or blur
SCENE = Scene(P['camera.floor_level'], P['camera.line_level'], P['camera.noise_std'])
FEATURES = PAPER.parent / 'camera_features.yaml'
LIGHT = load_config([PAPER, EXPERIMENT, FEATURES]).params  # the light-following detector's
CONTRAST = LIGHT['line_detector.contrast']
CIRCLE = Circle(0.3)


def detector(contrast: float = CONTRAST) -> LineDetector:
    return LineDetector(dataclasses.replace(DetectorParams.from_params(P), contrast=contrast),
                        CAM)


def scene_with(**effects) -> Scene:
    """Return SCENE with these light and optics effects on."""
    return dataclasses.replace(SCENE, **effects)


def on_circle(s: float, lateral: float = 0.002, dtheta: float = 0.01):
    """Return a pose ``lateral`` outside the paper's circle at arc length s, ``dtheta`` off."""
    phi = s / 0.3
    r = 0.3 + lateral
    return r * math.cos(phi), r * math.sin(phi), phi + math.pi / 2 + dtheta


def cols(image, row):
    """Return the columns of a row darker than half-way between floor and line."""
    return np.flatnonzero(image[row] < 0.5 * (SCENE.floor_level + SCENE.line_level))


# --- the camera model ---------------------------------------------------------------------

def every_stroke_in_view(model: CameraModel, pose) -> np.ndarray:
    """Return the model's plain image of ``pose`` with every stroke of its points in view."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    rel = model._points - np.array([x, y])  # the mount offset is 0
    near = np.flatnonzero((np.einsum('ij,ij->i', rel, rel) <= model._view_radius**2)
                          & model._drawn)
    image = np.full((CAM.height, CAM.width), SCENE.floor_level, dtype=np.uint8)
    bx = c * rel[near, 0] + s * rel[near, 1]
    by = -s * rel[near, 0] + c * rel[near, 1]
    uc, vc = CAM.center
    pix = np.stack([uc + by / CAM.metres_per_pixel, vc - bx / CAM.metres_per_pixel], axis=1)
    fixed = np.round(pix * 16).astype(np.int32)
    thickness = model._thickness[near]
    # a new piece where the points stop being neighbours, the polyline or the width changes
    breaks = np.flatnonzero((np.diff(near) != 1) | ~model._joined[near[:-1]]) + 1
    starts = np.concatenate([[0], breaks])
    for t in np.unique(thickness):
        runs = [r for r, k in zip(np.split(fixed, breaks), starts) if thickness[k] == t]
        cv2.polylines(image, [r.reshape(-1, 1, 2) for r in runs], False, SCENE.line_level,
                      int(t), cv2.LINE_AA, 4)
    return image


@pytest.mark.parametrize('track', [
    {}, {'dash_length': 0.03, 'gap_length': 0.01},
    {'section_width': 0.025, 'section_length': 0.05},
    {'branch_at': 0.5, 'branch_angle': 0.4, 'branch_length': 0.15}])
def test_only_the_strokes_that_reach_the_image_are_drawn_and_it_is_the_same_image(track):
    """The line across the image, along its edges, leaving it and outside it: pixel for pixel."""
    model = CameraModel(CAM, CIRCLE, SCENE, TrackFeatures(**track))
    rng = np.random.default_rng(8)
    for s in np.linspace(0.0, CIRCLE.length, 150):
        lateral, dtheta = rng.uniform(-0.09, 0.09), rng.uniform(-math.pi, math.pi)
        pose = on_circle(float(s), lateral, dtheta)
        assert np.array_equal(model.render(pose, None), every_stroke_in_view(model, pose))


@pytest.mark.parametrize('effects', [{}, {'glare_level': 80.0, 'vignetting': 0.3}])
def test_the_pixel_noise_is_added_rounded_half_to_even_and_saturated(effects):
    """The noise of the frame's seed on the drawn image [grey] (uint8, or the effects' float)."""
    model = CameraModel(CAM, CIRCLE, scene_with(noise_std=60.0, **effects))  # both ends reached
    x, y, theta = pose = on_circle(0.4)
    c, s, centre = math.cos(theta), math.sin(theta), np.array([x, y])
    image = np.full((CAM.height, CAM.width), SCENE.floor_level, dtype=np.uint8)
    model._draw_line(image, centre, c, s)
    if effects:
        image = model._effects(image, centre, c, s, (0.0, 0.0, 0.0))
    noise = np.empty((CAM.height, CAM.width), dtype=np.float32)
    cv2.setRNGSeed(1234)
    cv2.randn(noise, 0.0, 60.0)
    expected = np.clip(np.rint(noise + image), 0, 255).astype(np.uint8)
    assert np.array_equal(model.render(pose, 1234), expected)
    assert (expected == 0).any() and (expected == 255).any()


def test_sections_of_wider_tape_are_drawn_that_wide():
    model = CameraModel(CAM, Line((0.0, 0.0), (1.0, 0.0)), SCENE,
                        TrackFeatures(section_width=0.028, section_length=0.2))
    narrow = cols(model.render((0.1, 0.0, 0.0), None), 60)
    wide = cols(model.render((0.3, 0.0, 0.0), None), 60)  # 0.2 to 0.4 m: the wider tape
    assert narrow.size * CAM.metres_per_pixel == pytest.approx(0.019, abs=0.001)
    assert wide.size * CAM.metres_per_pixel == pytest.approx(0.028, abs=0.001)


def test_a_spur_is_drawn_leaving_the_track_at_its_angle():
    model = CameraModel(CAM, Line((0.0, 0.0), (1.0, 0.0)), SCENE,
                        TrackFeatures(branch_at=0.2, branch_angle=0.5, branch_length=0.2))
    image = model.render((0.25, 0.0, 0.0), None)  # 5 cm past the junction
    runs = np.split(cols(image, 60), np.flatnonzero(np.diff(cols(image, 60)) > 1) + 1)
    assert len(runs) == 2  # the track and, to its left (higher columns), the spur
    offset = (runs[1].mean() - runs[0].mean()) * CAM.metres_per_pixel
    assert offset == pytest.approx(0.05 * math.tan(0.5), abs=0.002)


def test_the_floor_texture_is_seeded_fixed_to_the_floor_and_as_strong_as_set():
    track = TrackFeatures(texture_level=10.0, texture_scale=0.004)
    far = (5.0, 5.0, 0.3)  # nothing of the track in view
    a = CameraModel(CAM, CIRCLE, SCENE, track, seed=1).render(far, None)
    assert np.array_equal(a, CameraModel(CAM, CIRCLE, SCENE, track, seed=1).render(far, None))
    assert not np.array_equal(a, CameraModel(CAM, CIRCLE, SCENE, track, seed=2).render(far, None))
    assert np.std(a.astype(float)) == pytest.approx(10.0, rel=0.35)
    # driven 20 px ahead, the floor it sees has moved 20 rows down the image
    ahead = CameraModel(CAM, CIRCLE, SCENE, track, seed=1).render(
        (5.0 + 20 * CAM.metres_per_pixel * math.cos(0.3),
         5.0 + 20 * CAM.metres_per_pixel * math.sin(0.3), 0.3), None)
    assert np.abs(ahead[30:].astype(int) - a[10:-20].astype(int)).mean() < 1.0


def test_shadow_glare_and_vignetting_light_the_floor_as_set():
    far = (5.0, 5.0, 0.0)
    floor = SCENE.floor_level
    shadow = CameraModel(CAM, CIRCLE, scene_with(shadow_depth=0.5, shadow_angle=math.pi / 2,
                                                 shadow_offset=0.0)).render(far, None)
    assert shadow[60, -5] == pytest.approx(0.5 * floor, abs=1)  # the left (high columns)
    assert shadow[60, 5] == floor
    glare = CameraModel(CAM, CIRCLE, scene_with(glare_level=40.0, glare_radius=0.005,
                                                glare_offset=(0.0, 0.02))).render(far, None)
    v, u = np.unravel_index(np.argmax(glare), glare.shape)
    assert glare[v, u] == pytest.approx(floor + 40, abs=1)
    assert_allclose(CAM.pixel_to_body(u, v), (0.0, 0.02), atol=CAM.metres_per_pixel)
    vignetted = CameraModel(CAM, CIRCLE, scene_with(vignetting=0.3)).render(far, None)
    assert vignetted[0, 0] == pytest.approx(0.7 * floor, abs=1)
    assert vignetted[60, 117] == floor


@pytest.mark.parametrize('speed', [0.0, 0.05, 0.1])  # [m/s] sideways, to the platform's left
def test_motion_blur_smears_the_line_by_the_distance_driven_in_the_exposure(speed):
    model = CameraModel(CAM, Line((0.0, 0.0), (1.0, 0.0)), scene_with(exposure=0.02))
    image = model.render((0.5, 0.0, 0.0), None, (0.0, speed, 0.0))
    row = image[60].astype(float)
    edge = np.flatnonzero((row > SCENE.line_level + 10) & (row < SCENE.floor_level - 10))
    smear = speed * 0.02 / CAM.metres_per_pixel  # [px]
    assert len(edge) == pytest.approx(2 * (smear + 1), abs=2.5)  # two edges, each smeared


# --- the detector on them -------------------------------------------------------------------

#: each feature as a real floor has it, and how close to the truth the tracked line stays
#: (e_p [m], e3 [rad]) on 30 cm of the noisy circle, 2 mm a frame
CASES = {
    # a joint between widths passes askew through a row's band: a frame or two off
    'sections': (TrackFeatures(section_width=0.025, section_length=0.05), SCENE,
                 (1e-3, math.radians(2.0))),
    'texture': (TrackFeatures(texture_level=10.0, texture_scale=0.004), SCENE,
                (3e-4, math.radians(0.5))),
    'shadow beside': (TrackFeatures(), scene_with(shadow_depth=0.5, shadow_angle=math.pi / 2,
                                                  shadow_offset=0.02), (3e-4, math.radians(0.5))),
    'shadow across': (TrackFeatures(), scene_with(shadow_depth=0.5, shadow_angle=0.0,
                                                  shadow_offset=0.0),
                      (3e-4, math.radians(0.5))),
    'shadow along': (TrackFeatures(), scene_with(shadow_depth=0.5, shadow_angle=0.8,
                                                 shadow_offset=0.005),
                     (2.5e-3, math.radians(0.6))),
    'glare': (TrackFeatures(), scene_with(glare_level=60.0, glare_radius=0.006,
                                          glare_offset=(0.015, -0.035)),
              (3e-4, math.radians(0.5))),
    'vignetting': (TrackFeatures(), scene_with(vignetting=0.3), (3e-4, math.radians(0.5))),
    'motion blur': (TrackFeatures(), scene_with(exposure=0.02), (3e-4, math.radians(0.5))),
}


@pytest.mark.parametrize('name', CASES)
def test_the_line_is_found_in_every_frame_with_each_feature(name):
    track, scene, (e_p, e3) = CASES[name]
    model = CameraModel(CAM, CIRCLE, scene, track, seed=3)
    det = detector()
    for k, s in enumerate(np.arange(0.0, 0.3, 0.002)):
        pose = on_circle(s)
        twist = (-0.1 * math.sin(s / 0.3), 0.1 * math.cos(s / 0.3), 0.1 / 0.3)  # 0.1 m/s
        d = det.track(model.render(pose, seed_for(4, 1, k), twist))
        assert d.found, (name, s)
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        phi = s / 0.3
        err = (c * d.e1 - sn * d.e2 - 0.002 * math.cos(phi), sn * d.e1 + c * d.e2
               - 0.002 * math.sin(phi))
        assert math.hypot(*err) <= e_p, (name, s, err)
        assert abs(d.e3 - 0.01) <= e3, (name, s, d.e3)


def test_a_shadow_deeper_than_the_threshold_allows_needs_the_light_following_one():
    """Half the light gone over the line's left half: 100 grey, below the fixed 120."""
    scene = scene_with(shadow_depth=0.5, shadow_angle=math.pi / 2, shadow_offset=-0.004)
    model = CameraModel(CAM, Line((-1.0, 0.0), (2.0, 0.0)), scene)
    image = model.render((0.5, 0.0, 0.0), seed_for(1, 1, 1))
    assert not detector(0.0).detect(image).found  # the shadowed floor is dark: no line
    d = detector().detect(image)
    assert d.found and abs(d.e2) <= 2.5e-3  # half the line in shadow: its centre off a little


@pytest.mark.parametrize('name', CASES)
def test_no_line_is_found_where_there_is_none_with_each_feature(name):
    """The platform 20 cm off the track, and a blank floor: never a line."""
    track, scene, _ = CASES[name]
    for path in (CIRCLE, Line((5.0, 5.0), (5.1, 5.0))):
        model = CameraModel(CAM, path, scene, track, seed=3)
        for k, s in enumerate(np.arange(0.0, 0.3, 0.03)):
            image = model.render(on_circle(s, lateral=0.2), seed_for(4, 1, k), (0.1, 0.0, 0.3))
            assert not detector().detect(image).found, (name, s)
            assert not detector(0.0).detect(image).found or name.startswith('shadow'), (name, s)


# --- the camera loop ------------------------------------------------------------------------

@pytest.mark.parametrize('track', [None, 'figure_eight'])
def test_the_camera_loop_with_every_feature_holds_the_papers_band(track):
    """config/camera_features.yaml: within the experiment's 2.96 mm, 2.17 mm, 2.89 deg."""
    files = [PAPER, EXPERIMENT, FEATURES]
    if track:
        files.append(PAPER.parent / f'track_{track}.yaml')
    cfg = config_from_parameters({**load_config(files).params, 'simulation.duration': 40.0})
    r = simulate_components(cfg)
    err = late_errors(r)
    assert err[0] <= 2.96e-3 and err[1] <= 2.17e-3 and err[2] <= math.radians(2.89), err
    assert r.columns['line_found'].min() == 1.0


@pytest.mark.parametrize('angle', [0.4, -0.4])  # [rad] to the left, to the right
def test_the_loop_drives_on_past_a_spur(angle):
    """A spur leaves the track 70 cm on: the platform stays on the track and settles again."""
    base = load_config([PAPER, EXPERIMENT]).params
    cfg = config_from_parameters({**base, 'track.branch_at': 0.7, 'track.branch_angle': angle,
                                  'track.branch_length': 0.15, 'simulation.duration': 85.0})
    r = simulate_components(cfg)
    assert r.columns['line_found'].min() == 1.0
    s = closest_along(cfg.path, r.columns['x'], r.columns['y'], r.columns['theta'])
    past = (r.t >= 10.0) & (s > 0.9)  # the spur behind it
    assert past.any()
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[past]).max(axis=0)
    assert np.all(err <= BAND), err
    after = r.t >= 10.0
    assert np.hypot(r.columns['e_x'], r.columns['e_y'])[after].max() <= 5e-3  # not the spur


def test_a_start_with_the_line_cut_by_the_image_edge_and_a_dash_end_finds_it():
    """
    The oval's start 5 cm off a dashed line (3 cm dashes, 3 cm gaps).

    Rows A and B see no run of the line's width (a dash's end, the image's edge): two middle
    rows find the line, and the loop follows the dashes.
    """
    base = load_config([PAPER, EXPERIMENT, PAPER.parent / 'track_waypoints.yaml']).params
    cfg = config_from_parameters({**base, 'track.dash_length': 0.03, 'track.gap_length': 0.03,
                                  'simulation.duration': 40.0})
    r = simulate_components(cfg)
    assert r.columns['line_found'].min() == 1.0  # from the first frame on
    err = late_errors(r)
    assert err[0] <= 2.96e-3 and err[1] <= 2.17e-3 and err[2] <= math.radians(2.89), err
