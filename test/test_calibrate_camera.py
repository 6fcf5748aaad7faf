"""
omp-calibrate-camera: the mount pose, K and D from rendered images of a chessboard.

The images are rendered through the camera model: each sub-pixel's floor point
(pixel_to_body) or, for a board held off the floor, the point where the sub-pixel's ray (from
the camera's centre through that floor point) meets the board's plane, shaded by the board's
square there, SUPERSAMPLE x SUPERSAMPLE sub-pixels a pixel (anti-aliased as a lens and a
sensor's pixel are), with a little sensor noise.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
import math

import cv2
from helpers import EXPERIMENT, PAPER, REPO, run
import numpy as np
from numpy.testing import assert_allclose
from omp_cli.calibrate_camera import main
from omp_control.config import load_config, read_parameters
from omp_perception.calibration import Board, find_corners, roll_pitch_yaw
from omp_perception.camera import CameraParams, OPTICAL, rotation
import pytest
from test_graph import run_graph
import yaml

SUPERSAMPLE = 3  # [1] sub-pixels a pixel, each way
NOISE = 2.0  # [grey] standard deviation of the sensor noise
BLACK, WHITE, FLOOR = 30.0, 220.0, 120.0  # [grey] the board's squares, its margin, the floor
BOARD = Board(9, 6, 0.02)
#: a 640x480 USB camera with barrel distortion (k1 < 0), fx and fy apart, off-centre
LENS = replace(
    CameraParams.from_params({**load_config(PAPER).params, 'camera.model': 'pinhole'}),
    width=640, height=480, K=(500.0, 505.0, 322.0, 236.5),
    D=(-0.25, 0.08, 0.0005, -0.0003, -0.01), mirrored=False)
#: mounts (x, y, z [m], roll, pitch, yaw [rad]), mirrored, the yaw [rad] of the board under
#: each and the image file it is written to
MOUNTS = {
    'straight down': ((0.10, 0.0, 0.25, 0.0, math.pi / 2, 0.0), False, 0.3, 'floor.png'),
    'straight down, mirrored': (
        (0.08, 0.01, 0.22, 0.0, math.pi / 2, 0.0), True, 2.6, 'floor.png'),
    'tilted 30 deg': ((0.05, 0.02, 0.20, 0.0, math.pi / 3, 0.1), False, -2.0, 'floor.png'),
    'tilted 30 deg, rolled, JPEG': (
        (0.06, -0.03, 0.18, 0.03, 1.05, -0.05), False, math.pi / 2, 'floor.jpg'),
}


def camera_of(mount, mirrored=False) -> CameraParams:
    """Return the LENS at ``mount`` (x, y, z [m], roll, pitch, yaw [rad])."""
    return replace(LENS, mount_pose=mount, mirrored=mirrored)


@lru_cache(maxsize=4)
def _floor_points(camera: CameraParams) -> np.ndarray:
    """
    Return each sub-pixel's floor point (height x width x ss^2 x 3) [m] (NaN: none).

    Each pixel's by pixel_to_body; its sub-pixels' by the map's slope there (central
    differences to the next pixels: the map bends by far less than a micrometre over a pixel).
    """
    v, u = np.mgrid[0:camera.height, 0:camera.width]
    centres = np.stack([*camera.pixel_to_body(u, v), np.zeros(u.shape)], axis=-1)
    along_v, along_u = np.gradient(centres, axis=(0, 1))  # [m/px]
    offsets = (np.arange(SUPERSAMPLE) + 0.5) / SUPERSAMPLE - 0.5  # [px] from a pixel's centre
    du, dv = (o.ravel()[:, None] for o in np.meshgrid(offsets, offsets))
    return centres[:, :, None] + du * along_u[:, :, None] + dv * along_v[:, :, None]


def shade(points: np.ndarray, board_rotation, board_origin, board: Board = BOARD, seed: int = 7
          ) -> np.ndarray:
    """Return the grey image of sub-pixels seeing ``points`` [m] (base_link), a board there."""
    q = (points - board_origin) @ board_rotation  # [m] in the board frame
    a = np.floor(q[..., 0] / board.square) + 1  # the square's column, 0 .. cols
    b = np.floor(q[..., 1] / board.square) + 1
    on_board = (a >= 0) & (a <= board.cols) & (b >= 0) & (b <= board.rows)
    on_paper = (a >= -1) & (a <= board.cols + 1) & (b >= -1) & (b <= board.rows + 1)
    grey = np.where(on_paper, WHITE, FLOOR)
    grey = np.where(on_board & ((a + b) % 2 == 0), BLACK, grey)
    grey = np.where(np.isnan(q[..., 0]), FLOOR, grey)
    noise = np.random.default_rng(seed).normal(0.0, NOISE, grey.shape[:2])
    return np.clip(np.rint(grey.mean(axis=-1) + noise), 0, 255).astype(np.uint8)


def render_flat(camera: CameraParams, pose, board: Board = BOARD, seed: int = 7) -> np.ndarray:
    """Return the image of the board flat on the floor, its origin at x, y [m], yaw [rad]."""
    x, y, yaw = pose
    return shade(
        _floor_points(camera), rotation(0.0, 0.0, yaw), np.array([x, y, 0.0]), board, seed)


def render_held(camera: CameraParams, board_rotation, board_origin) -> np.ndarray:
    """Return the image of the board anywhere (its rotation and origin [m] in base_link)."""
    centre = np.array(camera.pose[:3])
    rays = _floor_points(camera) - centre
    normal = board_rotation[:, 2]
    s = ((board_origin - centre) @ normal) / (rays @ normal)  # [1] along each ray
    s = np.where(s > 0, s, np.nan)
    return shade(centre + s[..., None] * rays, board_rotation, board_origin)


def board_under(camera: CameraParams, yaw: float, board: Board = BOARD
                ) -> tuple[float, float, float]:
    """Return the pose (x, y [m], yaw [rad]) of a board centred on the optical axis."""
    centre = np.array(camera.pose[:3])
    axis = rotation(*camera.pose[3:])[:, 0]
    middle = centre - centre[2] / axis[2] * axis
    half = np.array([board.cols - 1, board.rows - 1, 0.0]) * board.square / 2
    origin = middle - rotation(0.0, 0.0, yaw) @ half
    return float(origin[0]), float(origin[1]), yaw


def write_camera_info(path, camera: CameraParams) -> None:
    """Write camera_calibration's YAML of ``camera``'s K and D."""
    fx, fy, cx, cy = camera.intrinsics
    path.write_text(yaml.safe_dump({
        'image_width': camera.width, 'image_height': camera.height, 'camera_name': 'usb_cam',
        'camera_matrix': {'rows': 3, 'cols': 3, 'data': [fx, 0.0, cx, 0.0, fy, cy, 0, 0, 1]},
        'distortion_model': 'plumb_bob',
        'distortion_coefficients': {'rows': 1, 'cols': 5, 'data': list(camera.distortion)},
        'rectification_matrix': {'rows': 3, 'cols': 3, 'data': [1, 0, 0, 0, 1, 0, 0, 0, 1]},
        'projection_matrix': {'rows': 3, 'cols': 4,
                              'data': [fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0]}}))


def calibrated(path) -> CameraParams:
    """Return the camera of a written calibration file, on the paper's other parameters."""
    return CameraParams.from_params(load_config([PAPER, path]).params)


def assert_same_mount(found: CameraParams, true: CameraParams) -> None:
    """
    Assert the mount within 1 mm and 0.2 deg.

    The rotation by the angle between the two (roll and yaw alone are ill-conditioned near a
    straight-down pitch, where they turn about nearly the same axis).
    """
    assert_allclose(found.pose[:3], true.pose[:3], rtol=0, atol=1e-3)
    between = rotation(*found.pose[3:]).T @ rotation(*true.pose[3:])
    angle = math.acos(np.clip((np.trace(between) - 1) / 2, -1.0, 1.0))
    assert angle <= math.radians(0.2), math.degrees(angle)


@pytest.mark.parametrize('name', MOUNTS)
def test_the_mount_from_one_image_of_the_board_on_the_floor(name, tmp_path):
    mount, mirrored, yaw, image = MOUNTS[name]
    camera = camera_of(mount, mirrored)
    pose = board_under(camera, yaw)
    cv2.imwrite(str(tmp_path / image), render_flat(camera, pose))
    write_camera_info(tmp_path / 'ost.yaml', camera)
    out = tmp_path / 'camera.yaml'
    code, printed, err = run(main, [
        str(tmp_path / image), '--board', '9x6', '--square', '0.02',
        '--board-pose', *map(str, pose), '--camera-info', str(tmp_path / 'ost.yaml'),
        '--out', str(out)] + (['--mirrored'] if mirrored else []))
    assert code == 0, err
    found = calibrated(out)
    assert_same_mount(found, camera)
    assert found.intrinsics == camera.intrinsics and found.distortion == camera.distortion
    assert found.flipped == mirrored and (found.width, found.height) == (640, 480)
    rms = float(printed.split('floor reprojection error: ')[1].split(' mm RMS')[0])
    assert 0.0 < rms <= 0.1  # [mm] the corner finder's sub-pixel error, on the floor
    assert set(read_parameters(out)) == {
        'camera.model', 'camera.width', 'camera.height', 'camera.K', 'camera.D',
        'camera.mount_pose', 'camera.mirrored'}


@pytest.mark.parametrize('name', MOUNTS)
def test_a_speck_on_the_origins_square_does_not_turn_the_board(name):
    """2 x 2 glaring pixels where the black corner square at the origin is read: the same order."""
    mount, mirrored, yaw, _ = MOUNTS[name]
    camera = camera_of(mount, mirrored)
    image = render_flat(camera, board_under(camera, yaw))
    clean = find_corners(image, BOARD, mirrored)
    grid = clean.reshape(BOARD.rows, BOARD.cols, 2)
    u, v = np.rint(grid[0, 0] - 0.5 * (grid[1, 1] - grid[0, 0])).astype(int)
    image[v:v + 2, u:u + 2] = 255
    assert_allclose(find_corners(image, BOARD, mirrored), clean, rtol=0, atol=0.05)


def test_roll_pitch_yaw_inverts_the_models_rotation():
    for angles in [(0.1, 0.2, 0.3), (-2.0, 1.0, 3.0), (0.0, math.pi / 2, 0.4), (0.3, -0.7, -2.9)]:
        assert_allclose(rotation(*roll_pitch_yaw(rotation(*angles))), rotation(*angles),
                        rtol=0, atol=1e-12)
    assert_allclose(roll_pitch_yaw(rotation(0.1, 0.2, 0.3)), (0.1, 0.2, 0.3), atol=1e-12)


def test_the_mount_again_with_k_and_d_of_an_earlier_calibration(tmp_path):
    """
    The board moved, two images of it: the mount with --config (the first calibration's file).

    The images differ in their noise alone and are fitted together (twice the corners).
    """
    mount, _, yaw, _ = MOUNTS['tilted 30 deg']
    camera = camera_of(mount)
    first = board_under(camera, yaw)
    cv2.imwrite(str(tmp_path / 'first.png'), render_flat(camera, first))
    write_camera_info(tmp_path / 'ost.yaml', camera)
    common = ['--board', '9x6', '--square', '0.02']
    assert run(main, [str(tmp_path / 'first.png'), *common, '--board-pose', *map(str, first),
                      '--camera-info', str(tmp_path / 'ost.yaml'),
                      '--out', str(tmp_path / 'first.yaml')])[0] == 0
    x, y, _ = first
    moved = (x + 0.01, y - 0.005, yaw + 0.2)
    again = []
    for seed in (8, 9):
        again.append(str(tmp_path / f'moved_{seed}.png'))
        cv2.imwrite(again[-1], render_flat(camera, moved, seed=seed))
    code, printed, err = run(main, [*again, *common, '--board-pose', *map(str, moved),
                                    '--config', str(tmp_path / 'first.yaml'),
                                    '--out', str(tmp_path / 'again.yaml')])
    assert code == 0, err
    assert f'max over {2 * BOARD.cols * BOARD.rows} corners' in printed
    found = calibrated(tmp_path / 'again.yaml')
    assert_same_mount(found, camera)
    assert (found.intrinsics, found.distortion) == (camera.intrinsics, camera.distortion)


#: a camera higher up, so that boards can be held between it and the floor
HIGH = camera_of((0.05, 0.0, 0.35, 0.0, math.pi / 3, 0.0))
#: boards held in front of it: distance along the optical axis [m], the board's roll, pitch,
#: yaw [rad] facing the camera, and its centre's offset across the axis x, y [m] (optical)
HELD = [(0.25, 0.35, 0.0, 0.0, 0.02, 0.0), (0.25, -0.35, 0.1, 0.1, -0.03, 0.01),
        (0.22, 0.0, 0.35, -0.2, 0.0, -0.03), (0.28, 0.1, -0.35, 0.5, 0.04, 0.03),
        (0.24, -0.2, -0.2, 1.2, -0.02, -0.02), (0.28, 0.25, 0.25, -0.8, 0.0, 0.04),
        (0.2, 0.0, 0.0, 0.3, 0.0, 0.0), (0.26, -0.35, 0.2, 2.0, 0.03, -0.03)]


def held_board(camera: CameraParams, held) -> tuple[np.ndarray, np.ndarray]:
    """Return a held board's rotation and origin [m] in base_link."""
    distance, roll, pitch, yaw, across_x, across_y = held
    facing = rotation(roll, pitch, yaw) @ np.diag([1.0, -1.0, -1.0])  # its face to the lens
    half = np.array([BOARD.cols - 1, BOARD.rows - 1, 0.0]) * BOARD.square / 2
    in_optical = np.array([across_x, across_y, distance]) - facing @ half
    optical = rotation(*camera.pose[3:]) @ OPTICAL
    return optical @ facing, optical @ in_optical + np.array(camera.pose[:3])


def test_k_and_d_from_boards_held_in_front_of_the_camera_then_the_mount(tmp_path):
    """
    K, D by calibrateCamera from 8 held boards and the floor's, then the mount through them.

    The corner finder's error on these images is about 0.03 px RMS; over 9 views of 54
    corners the fit puts fx, fy, cx and cy within 0.4 px of the truth (measured). D's five
    coefficients trade off against each other (k1, k2, k3 above all), so each alone is not
    the measure: what they do is, the pixel that sees each corner's floor point, which is
    within 0.5 px over every corner the views held (measured 0.46). The bounds are those
    figures with a margin, and tight enough that the mount from them is within 1 mm and
    0.2 deg (measured 0.2 mm, 0.04 deg).
    """
    held = []
    for k, pose in enumerate(HELD):
        held.append(tmp_path / f'held_{k}.png')
        cv2.imwrite(str(held[-1]), render_held(HIGH, *held_board(HIGH, pose)))
    pose = board_under(HIGH, 0.7)
    cv2.imwrite(str(tmp_path / 'floor.png'), render_flat(HIGH, pose))
    out = tmp_path / 'camera.yaml'
    code, printed, err = run(main, [
        str(tmp_path / 'floor.png'), '--board', '9x6', '--square', '0.02',
        '--board-pose', *map(str, pose), '--intrinsics', *map(str, held), '--out', str(out)])
    assert code == 0, err
    assert '(9 images, ' in printed
    found = calibrated(out)
    assert_allclose(found.intrinsics, HIGH.intrinsics, rtol=0, atol=0.75)
    seen = np.concatenate([find_corners(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), BOARD)
                           for p in held + [tmp_path / 'floor.png']])
    true = replace(HIGH, mount_pose=found.pose)  # the found mount, the true K and D
    u, v = found.body_to_pixel(*true.pixel_to_body(seen[:, 0], seen[:, 1]))
    assert_allclose(np.column_stack([u, v]), seen, rtol=0, atol=0.75)
    assert_same_mount(found, HIGH)


@pytest.fixture(scope='module')
def inputs(tmp_path_factory):
    """Return a folder of a floor image, its camera_info and files to refuse, and its pose."""
    folder = tmp_path_factory.mktemp('inputs')
    mount, _, yaw, _ = MOUNTS['straight down']
    camera = camera_of(mount)
    pose = board_under(camera, yaw)
    cv2.imwrite(str(folder / 'floor.png'), render_flat(camera, pose))
    cv2.imwrite(str(folder / 'blank.png'), np.full((480, 640), FLOOR, np.uint8))
    cv2.imwrite(str(folder / 'small.png'), np.full((240, 320), FLOOR, np.uint8))
    (folder / 'notes.png').write_text('not an image')
    write_camera_info(folder / 'ost.yaml', camera)
    write_camera_info(folder / 'other.yaml', replace(camera, width=320, height=240, K=(
        250.0, 250.0, 160.0, 120.0)))
    (folder / 'rational.yaml').write_text((folder / 'ost.yaml').read_text().replace(
        'plumb_bob', 'rational_polynomial'))
    (folder / 'taken.yaml').write_text('# an earlier calibration\n')
    return folder, [str(v) for v in pose]


#: each case: the images, the options that replace the valid ones (None: left out; a file
#: name: one in the inputs' folder) and the error line
REFUSED = {
    'no board': (['blank.png'], {}, 'IMAGE: no 9x6 chessboard found in {}/blank.png'),
    'no such image': (['missing.png'], {}, 'IMAGE: cannot read {}/missing.png as an image'),
    'not an image': (['notes.png'], {}, 'IMAGE: cannot read {}/notes.png as an image'),
    'images of two sizes': (['floor.png', 'small.png'], {},
                            'IMAGE: {}/small.png is 320x240 px, the camera 640x480'),
    'a board that reads the same turned round': (
        ['floor.png'], {'--board': ['9x7']},
        'argument --board: 9x7: needs at least 2 inner corners each way, one count even and '
        'the other odd (else the board looks the same turned round)'),
    'a board that is no size': (
        ['floor.png'], {'--board': ['nine']},
        "argument --board: must be COLSxROWS (inner corners, 9x6), got 'nine'"),
    'a square of no size': (['floor.png'], {'--square': ['0']},
                            "argument --square: must be > 0, got '0'"),
    'two held images': (['floor.png'], {'--camera-info': None,
                                        '--intrinsics': ['floor.png', 'floor.png']},
                        '--intrinsics: needs 3 images or more, got 2'),
    'one view held thrice': (['floor.png'], {'--camera-info': None,
                                             '--intrinsics': ['floor.png'] * 3},
                             '--intrinsics: the boards lie within 10 deg of parallel in every '
                             'image: hold them tilted different ways'),
    'camera_info of another camera': (
        ['floor.png'], {'--camera-info': ['other.yaml']},
        '--camera-info: {}/other.yaml is of a 320x240 px camera, the images 640x480'),
    'camera_info of another distortion model': (
        ['floor.png'], {'--camera-info': ['rational.yaml']},
        '--camera-info: {}/rational.yaml: distortion_model must be plumb_bob with 5 '
        "coefficients, got 'rational_polynomial' with 5"),
    'the ideal camera': (['floor.png'], {'--camera-info': None, '--config': [str(PAPER)]},
                         "--config: not a pinhole camera of the images' 640x480 px"),
    'no K and D': (['floor.png'], {'--camera-info': []},
                   'argument --camera-info: expected one argument'),
    'an existing file': (['floor.png'], {'--out': ['taken.yaml']},
                         '--out: {}/taken.yaml exists (--overwrite replaces it)'),
}


@pytest.mark.parametrize('case', REFUSED)
def test_bad_input_is_one_line_exit_2_and_nothing_written(case, inputs, tmp_path):
    folder, pose = inputs
    images, changes, message = REFUSED[case]
    out = tmp_path / 'camera.yaml'
    options = {'--board': ['9x6'], '--square': ['0.02'], '--board-pose': pose,
               '--camera-info': [str(folder / 'ost.yaml')], '--out': [str(out)], **changes}
    argv = [str(folder / i) for i in images]
    for option, values in options.items():
        if values is not None:
            argv += [option] + [str(folder / v) if (folder / v).is_file() else v for v in values]
    code, printed, err = run(main, argv)
    assert (code, printed) == (2, '')
    assert err.endswith(f'error: {message.format(folder)}\n') and err.count('\n') == 1, err
    assert not out.exists()
    assert (folder / 'taken.yaml').read_text() == '# an earlier calibration\n'


TILTED = REPO / 'config' / 'camera_usb_tilted.yaml'  # a tilted USB camera with a JPEG
SMALL = Board(9, 6, 0.008)  # a board of 8 mm squares, in that camera's view whole


@pytest.mark.nodes
@pytest.mark.slow
@pytest.mark.long
def test_the_calibration_file_runs_the_graph(tmp_path):
    """
    The tilted USB camera calibrated: its file, given after the camera's, runs the graph.

    The board is rendered through config/camera_usb_tilted.yaml's camera; the file written
    replaces that camera's mount by the calibrated one, with which plant_sim renders and the
    line detector measures: every node exits 0 and the camera's e_p is the true e_p.
    """
    files = [PAPER, EXPERIMENT, TILTED]
    usb = CameraParams.from_params(load_config(files).params)
    pose = board_under(usb, 0.2, SMALL)
    cv2.imwrite(str(tmp_path / 'floor.png'), render_flat(usb, pose, SMALL))
    write_camera_info(tmp_path / 'ost.yaml', usb)
    out = tmp_path / 'camera.yaml'
    code, _, err = run(main, [
        str(tmp_path / 'floor.png'), '--board', '9x6', '--square', '0.008',
        '--board-pose', *map(str, pose), '--camera-info', str(tmp_path / 'ost.yaml'),
        '--out', str(out)])
    assert code == 0, err
    assert_same_mount(calibrated(out), usb)
    cfg, codes, r, _ = run_graph(
        tmp_path, *files, out, composed=True, **{'simulation.duration': 12.0})
    assert all(c == 0 for c in codes.values()), codes
    assert cfg.params['camera.mount_pose'] == read_parameters(out)['camera.mount_pose']
    assert cfg.params['camera.mount_pose'] != list(usb.pose)
    after = (r.t >= 5.0) & (r.t <= cfg.duration - cfg.period)  # the last frame may race the end
    diff = np.abs(
        r.array('e_x_meas', 'e_y_meas', 'e_theta_meas') - r.array('e_x', 'e_y', 'e_theta'))[after]
    assert after.any() and np.all(np.isfinite(diff))
    assert diff[:, :2].max() <= 1e-3 and diff[:, 2].max() <= math.radians(1.0)
