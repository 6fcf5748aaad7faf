"""
The camera's calibration from a printed chessboard: its mount pose in base_link, K and D.

The board has ``cols`` x ``rows`` inner corners, one count even and the other odd (then the
board shows which way round it lies), ``square`` [m] apart. Its frame: the origin is an inner
corner next to a black corner square of the board, x runs along a side of ``cols`` corners,
y along one of ``rows`` corners, z out of the printed face; of the board's two black corner
squares the origin is at the one from which, seen from above the print, y is x turned a
quarter turn anticlockwise (the board lies to the left of x)::

    +----+----+----+----+
    |####|    |####|    |    a board of 3 x 2 inner corners, seen from above:
    +----+----+----+----+    o its origin, x to the right along the 3 (COLS),
    |    |####|    |####|    y up along the 2 (ROWS); its other black corner
    +----o----+----+----+    square (top left) is not the origin's: from
    |####|    |####|    |    there y would be x turned clockwise
    +----+----+----+----+

The corners are found by cv2.findChessboardCornersSB (its own sub-pixel fit): on the
boards rendered as test/test_calibrate_camera.py renders them its corners were within 0.03 px
RMS of the truth (measured), where cv2.findChessboardCorners and cv2.cornerSubPix gave 0.05 px.

The mount (``mount_pose``): the board lies flat on the floor, its origin at a known
base_link point (x, y) with its x axis at a known yaw; one image of it, with K and D known,
gives the board's pose in the camera's optical frame (cv2.solvePnP); inverted and chained
with the board's pose on the floor it is the optical frame's pose in base_link, and turned by
omp_perception.camera.OPTICAL the pose of camera_link (x, y, z, roll, pitch, yaw). The floor
reprojection error checks it: each corner found in the image, back-projected onto the floor
through the calibrated camera (pixel_to_body), against the corner's true floor point [m].

K and D (``calibrate_intrinsics``): several images of the board in any poses (held up in
front of the camera, tilted different ways) and cv2.calibrateCamera (plumb_bob: k1, k2, p1,
p2, k3).

A camera that reads its columns out in reverse (camera.mirrored) is calibrated on its sensor
columns: image column u is sensor column width - 1 - u, as in the model.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
import numpy as np
from omp_control.config import read_yaml
from omp_control.errors import ConfigError
from omp_perception.camera import CameraParams, OPTICAL, rotation

#: cv2.findChessboardCornersSB's flags: the slower, more accurate corner fit [1]
CORNER_FLAGS = cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE


@dataclass(frozen=True)
class Board:
    """A printed chessboard: its inner corners along x (cols) and y (rows), square [m]."""

    cols: int  # [1] inner corners along the board's x
    rows: int  # [1] inner corners along its y
    square: float  # [m] side of a square

    def __post_init__(self):
        if self.cols < 2 or self.rows < 2 or (self.cols + self.rows) % 2 == 0:
            raise ValueError(
                f'{self.cols}x{self.rows}: needs at least 2 inner corners each way, one count '
                'even and the other odd (else the board looks the same turned round)')
        if not (math.isfinite(self.square) and self.square > 0.0):
            raise ValueError(f'square {self.square} m must be > 0')

    @property
    def points(self) -> np.ndarray:
        """Return the inner corners in the board frame (N x 3) [m], row by row along x."""
        i, j = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.column_stack(
            [i.ravel() * self.square, j.ravel() * self.square, np.zeros(i.size)])


def find_corners(image: np.ndarray, board: Board, mirrored: bool = False) -> np.ndarray | None:
    """
    Return the board's inner corners in a grey image (N x 2 column, row [px]), else None.

    In the order of ``board.points``: the corner finder's order (which may start at any
    corner of the board) is turned to the board frame's, by the handedness of the grid in the
    sensor's image (``mirrored``: the columns read out in reverse) and the black corner square
    at the origin.
    """
    found, corners = cv2.findChessboardCornersSB(image, (board.cols, board.rows), CORNER_FLAGS)
    if not found:
        return None
    grid = corners.reshape(board.rows, board.cols, 2).astype(float)
    sign = -1.0 if mirrored else 1.0
    right_handed = []
    for candidate in (grid, grid[::-1, ::-1], grid[::-1, :], grid[:, ::-1]):
        along_x, along_y = candidate[0, 1] - candidate[0, 0], candidate[1, 0] - candidate[0, 0]
        # seen from the printed side, y is x turned anticlockwise: rows grow downwards
        if sign * (along_x[0] * along_y[1] - along_x[1] * along_y[0]) < 0.0:
            right_handed.append(candidate)
    return min(right_handed, key=lambda c: _corner_square_grey(image, c)).reshape(-1, 2)


def _corner_square_grey(image: np.ndarray, grid: np.ndarray) -> float:
    """
    Return the grey level [grey] at the centre of the square diagonally off grid[0, 0].

    That centre is extrapolated from the nearest inner square, half its diagonal on (within a
    pixel or two under a lens' distortion); the median of the 3 x 3 pixels there (a speck of
    dust or glare does not turn the board).
    """
    u, v = grid[0, 0] - 0.5 * (grid[1, 1] - grid[0, 0])  # [px]
    row = int(np.clip(round(v), 1, image.shape[0] - 2))
    col = int(np.clip(round(u), 1, image.shape[1] - 2))
    return float(np.median(image[row - 1:row + 2, col - 1:col + 2]))


def read_image(path, field: str) -> np.ndarray:
    """Return the image file ``path`` (PNG, JPEG) in grey levels (ConfigError naming ``field``)."""
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ConfigError(field, f'cannot read {path} as an image')
    return image


def floor_pose(x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the rotation [1] and origin [m] in base_link of a board flat on the floor."""
    return rotation(0.0, 0.0, yaw), np.array([x, y, 0.0])


def roll_pitch_yaw(r: np.ndarray) -> tuple[float, float, float]:
    """
    Return the fixed-axis roll, pitch, yaw [rad] of a rotation (omp_perception.camera.rotation's).

    At pitch = +-pi/2 exactly (roll and yaw turn about the same axis) roll is 0.
    """
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if math.hypot(r[2, 1], r[2, 2]) < 1e-12:
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def _sensor(corners: np.ndarray, camera: CameraParams) -> np.ndarray:
    """Return image corners (N x 2) [px] in the sensor's columns (the model's K sees these)."""
    if not camera.flipped:
        return corners
    return np.column_stack([camera.width - 1 - corners[:, 0], corners[:, 1]])


def _k(camera: CameraParams) -> np.ndarray:
    fx, fy, cx, cy = camera.intrinsics
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Intrinsics:
    """
    K's fx, fy, cx, cy [px] and plumb_bob D [1] fitted; the fit's RMS reprojection error [px].

    ``spread``: the largest angle between two views' boards [rad]. Boards all parallel to
    each other (a board never tilted, the same view again) leave K open: the focal length
    trades off against the distance.
    """

    K: tuple[float, float, float, float]
    D: tuple[float, float, float, float, float]
    rms: float  # [px]
    spread: float  # [rad]


def calibrate_intrinsics(views: list[np.ndarray], board: Board, camera: CameraParams
                         ) -> Intrinsics:
    """
    Return K and D from several views of the board (each ``find_corners``'s, N x 2 [px]).

    ``camera`` gives the image's size and read-out (mirrored); the views should hold the
    board in different poses (tilted towards and away from the camera, across the image).
    """
    objects = [board.points.astype(np.float32)] * len(views)
    images = [_sensor(v, camera).astype(np.float32).reshape(-1, 1, 2) for v in views]
    rms, k, d, rvecs, _ = cv2.calibrateCamera(
        objects, images, (camera.width, camera.height), None, None)
    normals = np.array([cv2.Rodrigues(r)[0][:, 2] for r in rvecs])  # each board's z, optical
    cosines = np.clip(normals @ normals.T, -1.0, 1.0)
    d = d.ravel()
    return Intrinsics((k[0, 0], k[1, 1], k[0, 2], k[1, 2]), tuple(float(x) for x in d[:5]),
                      float(rms), float(np.arccos(cosines.min())))


@dataclass(frozen=True)
class MountFit:
    """The calibrated camera and each corner's floor reprojection error [m] (NaN: no floor)."""

    camera: CameraParams
    floor_errors: np.ndarray  # [m]

    @property
    def rms_mm(self) -> float:
        """Return the floor reprojection error's root mean square [mm]."""
        return 1e3 * float(np.sqrt(np.mean(self.floor_errors ** 2)))

    @property
    def max_mm(self) -> float:
        """Return the largest floor reprojection error [mm]."""
        return 1e3 * float(np.max(self.floor_errors))

    @property
    def tilt(self) -> float:
        """Return the optical axis's angle from straight down [rad]."""
        axis = rotation(*self.camera.pose[3:])[:, 0]  # camera_link's x: the optical axis
        return math.acos(float(np.clip(-axis[2], -1.0, 1.0)))


def calibrate_mount(views: list[np.ndarray], board: Board, pose: tuple[float, float, float],
                    camera: CameraParams) -> MountFit:
    """
    Return the camera with its mount pose from views of the board flat on the floor.

    ``pose``: the board origin's base_link x, y [m] and its x axis's yaw [rad]; ``views``:
    ``find_corners`` of one or more images of it lying there (the same place); ``camera``: a
    pinhole camera with the K, D, size and read-out to use (its mount pose is replaced).
    ConfigError (camera.mount_pose) if the pose found is one the model refuses.
    """
    objects = np.concatenate([board.points] * len(views))
    images = np.concatenate([_sensor(v, camera) for v in views])
    k, d = _k(camera), np.array(camera.distortion, dtype=float)
    _, rvec, tvec = cv2.solvePnP(objects, images, k, d, flags=cv2.SOLVEPNP_IPPE)
    rvec, tvec = cv2.solvePnPRefineLM(objects, images, k, d, rvec, tvec)
    board_in_optical = cv2.Rodrigues(rvec)[0]
    board_rotation, board_origin = floor_pose(*pose)
    optical = board_rotation @ board_in_optical.T  # the optical frame's rotation in base_link
    origin = board_origin - optical @ tvec.ravel()  # [m] the camera's centre in base_link
    link = optical @ OPTICAL.T  # camera_link's rotation in base_link
    calibrated = replace(camera, model='pinhole', mount_pose=(
        *(float(c) for c in origin), *roll_pitch_yaw(link)))
    floor = board.points @ board_rotation.T + board_origin
    errors = []
    for view in views:
        x, y = calibrated.pixel_to_body(view[:, 0], view[:, 1])
        errors.append(np.hypot(x - floor[:, 0], y - floor[:, 1]))
    return MountFit(calibrated, np.concatenate(errors))


def read_camera_info(path, field: str) -> tuple[int, int, tuple, tuple]:
    """
    Return a camera_info YAML's image width, height [px], K (fx, fy, cx, cy) [px] and D [1].

    The file camera_calibration writes (image_width, image_height, camera_matrix.data,
    distortion_model plumb_bob, distortion_coefficients.data); ConfigError naming ``field``.
    """
    info = read_yaml(path, field)
    try:
        width, height = int(info['image_width']), int(info['image_height'])
        k = [float(v) for v in info['camera_matrix']['data']]
        model = info['distortion_model']
        d = [float(v) for v in info['distortion_coefficients']['data']]
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(field, f'{path} is not a camera_info file ({err})') from None
    if model != 'plumb_bob' or len(d) != 5:
        raise ConfigError(field, f'{path}: distortion_model must be plumb_bob with 5 '
                                 f'coefficients, got {model!r} with {len(d)}')
    if len(k) != 9 or not all(math.isfinite(v) for v in k + d):
        raise ConfigError(field, f'{path}: camera_matrix must be 9 finite numbers and the '
                                 'coefficients finite')
    return width, height, (k[0], k[4], k[2], k[5]), tuple(d)


def parameters(camera: CameraParams) -> dict:
    """Return the dotted parameters a calibration sets, which make ``camera`` the model's."""
    return {
        'camera.model': 'pinhole', 'camera.width': camera.width, 'camera.height': camera.height,
        'camera.K': [float(v) for v in camera.intrinsics],
        'camera.D': [float(v) for v in camera.distortion],
        'camera.mount_pose': [float(v) for v in camera.pose], 'camera.mirrored': camera.flipped}
