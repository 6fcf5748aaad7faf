"""
The camera's renderers pixel for pixel against a plain reference implementation of them.

The reference is the renderer in numpy as it was written first: every point of the track in
reach turned into pixels, the strokes that reach the image found array by array, the texture's
lattice coordinates and the light computed image-wide, the pinhole camera sampling a floor grid
drawn whole. The renderers must give every frame to the bit: ideal and pinhole cameras of
several sizes, every track, poses with the line across, at an angle, leaving the image and out
of view, with and without the pixel noise and each feature of the floor, the light and the
optics.
"""

import math

import cv2
from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_array_equal
from omp_control.config import config_from_parameters, load_config
from omp_perception.line_detector import ENCODINGS
from omp_perception.noise import seed_for
from omp_sim.sensors import (
    _AA_PX, _LATTICE, _noisy, _read_by, _SHIFT, _wrapped, camera_model, CameraModel, compressed,
    encoded,
    ProjectedCamera)
import pytest

CONFIG = REPO / 'config'
FEATURES = CONFIG / 'camera_features.yaml'
TILTED = CONFIG / 'camera_usb_tilted.yaml'
TRACKS = ['circle', 'line', 'sinusoid', 'figure_eight', 'waypoints_open']
#: each feature on its own, every one at once, and a dashed line
ALONE = {
    'plain': {},
    'sections': {'track.section_width': 0.025, 'track.section_length': 0.05},
    'dashes': {'track.dash_length': 0.02, 'track.gap_length': 0.01},
    'spur': {'track.branch_at': 0.3, 'track.branch_angle': -0.5, 'track.branch_length': 0.2},
    'texture': {'track.texture_level': 10.0, 'track.texture_scale': 0.004},
    'shadow': {'camera.shadow_depth': 0.35, 'camera.shadow_offset': 0.01},
    'glare': {'camera.glare_level': 60.0, 'camera.glare_radius': 0.006},
    'vignetting': {'camera.vignetting': 0.2},
    'blur': {'camera.exposure': 0.01},
}


def ref_draw_line(model: CameraModel, image, centre, c, s) -> None:
    """Draw the track as the reference does: every point in reach, the strokes array-wide."""
    p = model.params
    rel = model._points - np.asarray(centre)
    near = np.flatnonzero(
        (np.einsum('ij,ij->i', rel, rel) <= model._view_radius**2) & model._drawn)
    if near.size < 2:
        return
    bx = c * rel[near, 0] + s * rel[near, 1]
    by = -s * rel[near, 0] + c * rel[near, 1]
    uc, vc = p.center
    cols, rows = uc + by / p.metres_per_pixel, vc - bx / p.metres_per_pixel
    thickness = model._thickness[near]
    half = thickness[:-1] * 0.5 + _AA_PX
    stroke = ((np.diff(near) == 1) & model._joined[near[:-1]]
              & (np.maximum(cols[:-1], cols[1:]) >= -half)
              & (np.minimum(cols[:-1], cols[1:]) <= p.width - 1 + half)
              & (np.maximum(rows[:-1], rows[1:]) >= -half)
              & (np.minimum(rows[:-1], rows[1:]) <= p.height - 1 + half))
    edges = np.diff(np.concatenate([[0], stroke.astype(np.int8), [0]]))
    firsts, lasts = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if not firsts.size:
        return
    fixed = np.empty((near.size, 1, 2), dtype=np.int32)
    fixed[:, 0, 0] = np.round(cols * (1 << _SHIFT))
    fixed[:, 0, 1] = np.round(rows * (1 << _SHIFT))
    widths = thickness[firsts]
    for t in np.unique(widths):
        cv2.polylines(image, [fixed[a:b + 1] for a, b, w in zip(firsts, lasts, widths)
                              if w == t], False, int(model.scene.line_level), int(t),
                      cv2.LINE_AA, _SHIFT)


def ref_effects(model: CameraModel, image, centre, c, s, twist):
    """Return the texture, the light and the blur on the drawn image, numpy image-wide."""
    sc = model.scene
    centre = np.asarray(centre)
    out = image.astype(np.float32)
    if model._lattice is not None:
        span = float(sc.floor_level - sc.line_level) or 1.0
        cover = (sc.floor_level - out) / span
        scale = model.track.texture_scale
        wx = ((centre[0] + c * model._bx - s * model._by) / scale).astype(np.float32)
        wy = ((centre[1] + s * model._bx + c * model._by) / scale).astype(np.float32)
        texture = cv2.remap(model._lattice, np.mod(wx, _LATTICE), np.mod(wy, _LATTICE),
                            cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        out += texture * (1.0 - cover)
    if model._gain is not None:
        out *= model._gain
    if model._glare is not None:
        out += model._glare
    if sc.exposure > 0.0:
        out = model._blur(out, c, s, twist)
    return out


def ref_render(model: CameraModel, pose, noise_seed, twist=(0.0, 0.0, 0.0)):
    """Return the ideal camera's frame as the reference renders it."""
    p, sc = model.params, model.scene
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    ox, oy = p.mount_offset
    centre = np.array([x + c * ox - s * oy, y + s * ox + c * oy])
    image = np.full((p.height, p.width), sc.floor_level, dtype=np.uint8)
    ref_draw_line(model, image, centre, c, s)
    plain = (model._lattice is None and model._gain is None and model._glare is None
             and sc.exposure == 0.0)
    out = image if plain else ref_effects(model, image, centre, c, s, twist)
    return _noisy(image, out, np.empty(image.shape, dtype=np.float32), sc.noise_std, noise_seed)


def ref_projected(camera: ProjectedCamera, pose, noise_seed, twist=(0.0, 0.0, 0.0)):
    """Return a pinhole camera's frame as the reference renders it: the whole floor grid."""
    floor = ref_render(camera.floor, pose, None, twist)
    image = cv2.remap(floor, camera._map, camera._fraction, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=camera.scene.floor_level)
    out = image if camera._gain is None else image * camera._gain
    return _noisy(image, out, np.empty(image.shape, dtype=np.float32), camera.scene.noise_std,
                  noise_seed)


def reference(camera, pose, noise_seed, twist=(0.0, 0.0, 0.0)):
    """Return the reference's frame of either renderer."""
    if isinstance(camera, ProjectedCamera):
        return ref_projected(camera, pose, noise_seed, twist)
    return ref_render(camera, pose, noise_seed, twist)


def params(track: str = 'circle', tilted: bool = False, features: bool = False,
           **overrides) -> dict:
    """Return the parameters of ``track`` with the USB camera, every feature, overridden."""
    files = [PAPER if track == 'circle' else CONFIG / f'track_{track}.yaml', EXPERIMENT]
    files += ([FEATURES] if features else []) + ([TILTED] if tilted else [])
    return {**load_config(files).params, **overrides}


def model_of(p: dict):
    """Return the renderer of the parameters and the path it renders."""
    path = config_from_parameters(p).path
    return camera_model(p, path), path


def poses_along(path, n: int, beside: float = 0.0, turn: float = 0.0):
    """Return n poses along ``path``, ``beside`` [m] to its left, turned by ``turn`` [rad]."""
    s = np.linspace(0.0, path.length, n, endpoint=False)
    g = path.sample(s)
    return [(float(x) - beside * math.sin(h), float(y) + beside * math.cos(h), float(h) + turn)
            for x, y, h in zip(g.x, g.y, g.heading)]


#: poses relative to the track: on it, beside it (the line near an image border), across it,
#: leaving the image at a corner, out of view
OFFSETS = [(0.0, 0.0), (0.02, 0.1), (-0.05, 0.7), (0.001, math.pi / 2), (0.055, -0.4),
           (0.07, 1.2), (0.3, 0.0)]


def frames_equal(camera, path, noise: bool, twist=(0.01, -0.02, 0.3), n: int = 6) -> None:
    """Assert every frame of n poses along the path at each offset equals the reference's."""
    k = 0
    for beside, turn in OFFSETS:
        for pose in poses_along(path, n, beside, turn):
            seed = seed_for(3, 1, k) if noise else None
            expected = reference(camera, pose, seed, twist)
            assert_array_equal(camera.render(pose, seed, twist), expected)
            k += 1


@pytest.mark.parametrize('track', TRACKS)
@pytest.mark.parametrize('tilted', [False, True], ids=['ideal', 'tilted'])
def test_every_track_renders_as_the_reference(track, tilted):
    p = params(track, tilted, **{'camera.render_resolution': 0.001})
    camera, path = model_of(p)
    frames_equal(camera, path, noise=True, n=4 if tilted else 8)


@pytest.mark.parametrize('feature', ALONE)
@pytest.mark.parametrize('noise', [False, True], ids=['clean', 'noisy'])
def test_each_feature_renders_as_the_reference(feature, noise):
    p = params(**ALONE[feature])
    camera, path = model_of(p)
    frames_equal(camera, path, noise)


@pytest.mark.parametrize('tilted', [False, True], ids=['ideal', 'tilted'])
@pytest.mark.parametrize('track', ['circle', 'sinusoid'])
def test_every_feature_at_once_renders_as_the_reference(tilted, track):
    p = params(track, tilted, features=True, **{'camera.render_resolution': 0.001})
    camera, path = model_of(p)
    frames_equal(camera, path, noise=True, n=4)


@pytest.mark.parametrize('size', [(160, 90), (321, 199), (64, 480), (640, 48)])
@pytest.mark.parametrize('features', [False, True], ids=['plain', 'features'])
def test_other_image_sizes_render_as_the_reference(size, features):
    p = params(features=features, **{'camera.width': size[0], 'camera.height': size[1]})
    camera, path = model_of(p)
    frames_equal(camera, path, noise=True, n=4)


#: pinhole cameras straight down, rolled and mirrored, and seeing the horizon
PINHOLES = {
    'down': {'camera.width': 320, 'camera.height': 240,
             'camera.K': [300.0, 300.0, 159.5, 119.5], 'camera.D': [0.0] * 5,
             'camera.mount_pose': [0.0, 0.0, 0.1, 0.0, math.pi / 2, 0.0]},
    'askew': {'camera.width': 400, 'camera.height': 300,
              'camera.K': [380.0, 370.0, 190.0, 160.0],
              'camera.D': [-0.2, 0.05, 0.001, 0.001, 0.0],
              'camera.mount_pose': [0.05, 0.02, 0.15, 0.05, 0.9, 0.2], 'camera.mirrored': True},
    'horizon': {'camera.width': 320, 'camera.height': 240,
                'camera.K': [250.0, 250.0, 160.0, 120.0], 'camera.D': [-0.1, 0.0, 0.0, 0.0, 0.0],
                'camera.mount_pose': [-0.05, 0.0, 0.1, 0.0, 0.35, 0.0]},
}


@pytest.mark.parametrize('name', PINHOLES)
@pytest.mark.parametrize('features', [False, True], ids=['plain', 'features'])
def test_pinhole_cameras_render_as_the_reference(name, features):
    p = params(tilted=True, features=features,
               **{'camera.render_resolution': 0.001, **PINHOLES[name]})
    camera, path = model_of(p)
    assert isinstance(camera, ProjectedCamera)
    frames_equal(camera, path, noise=True, n=3)


def test_the_noise_is_a_function_of_the_stamp():
    """A frame rendered again, after others, is the same frame."""
    camera, path = model_of(params(features=True))
    pose = poses_along(path, 1)[0]
    first = camera.render(pose, seed_for(0, 1, 7), (0.01, 0.0, 0.1))
    camera.render(pose, seed_for(0, 1, 8), (0.01, 0.0, 0.1))
    assert_array_equal(camera.render(pose, seed_for(0, 1, 7), (0.01, 0.0, 0.1)), first)


@pytest.mark.parametrize('name', PINHOLES)
def test_the_remap_reads_no_floor_grid_pixel_outside_the_read_mask(name):
    """The strokes left out of the floor grid paint only pixels that no camera pixel reads."""
    camera, _ = model_of(params(tilted=True, **{'camera.render_resolution': 0.001,
                                                **PINHOLES[name]}))
    read = _read_by(camera._map, camera.grid)
    rng = np.random.default_rng(1)
    floor = rng.integers(0, 256, read.shape, dtype=np.uint8)
    other = np.where(read, floor, 255 - floor)
    seen = [cv2.remap(f, camera._map, camera._fraction, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=100) for f in (floor, other)]
    assert 0.2 < read.mean() < 1.0
    assert_array_equal(seen[0], seen[1])


def ref_encoded(image, encoding):
    """Return the grey image in ``encoding`` as the reference does: numpy, channel by channel."""
    if encoding == 'mono8':
        return image
    if encoding == 'mono16':
        return image.astype(np.uint16) * np.uint16(257)
    channels = ENCODINGS[encoding][0]
    out = np.empty((*image.shape, channels), dtype=np.uint8)
    out[...] = 128 if encoding == 'yuv422_yuy2' else image[..., None]
    if encoding == 'yuv422_yuy2':
        out[..., 0] = image
    elif channels == 4:
        out[..., 3] = 255
    return out


@pytest.mark.parametrize('encoding', ENCODINGS)
@pytest.mark.parametrize('size', [(235, 121), (640, 480), (64, 7)])
def test_every_encoding_is_the_references(encoding, size):
    """Every byte of the encoded frame and of its JPEG and PNG as the reference gives them."""
    image = np.random.default_rng(2).integers(0, 256, size[::-1], dtype=np.uint8)
    image[0, :3] = (0, 128, 255)  # the ends and the middle of the scale
    out, expected = encoded(image, encoding), ref_encoded(image, encoding)
    assert out.dtype == expected.dtype and out.flags.c_contiguous
    assert_array_equal(out, expected)
    plain = 'mono8' if ENCODINGS[encoding][0] == 1 else 'bgr8'
    for codec, flags in (('jpeg', [cv2.IMWRITE_JPEG_QUALITY, 75]), ('png', [])):
        data, form = compressed(image, encoding, codec, 75)
        assert data == cv2.imencode(f'.{codec}', ref_encoded(image, plain), flags)[1].tobytes()
        assert form == f'{encoding}; {codec} compressed {plain}'


@pytest.mark.parametrize('scale', [1e-3, 1.0, 300.0, 1e4, 1e7])
def test_the_lattice_wrap_is_np_mod_to_the_bit(scale):
    """Zeros of either sign, multiples of the lattice, remainders rounding up to it, tiny ones."""
    w = (np.random.default_rng(3).standard_normal(100000) * scale).astype(np.float32)
    w[:6] = [0.0, -0.0, -1e-6, 256.0, -256.0, -1e-44]
    assert_array_equal(_wrapped(w.copy()).view(np.uint32), np.mod(w, 256).view(np.uint32))
