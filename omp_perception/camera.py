"""
Camera calibration: how image pixels map to the floor under the platform (eqs 24-25).

The paper does not state it. The model is a pinhole camera: intrinsics K (fx, fy, cx, cy)
[px], distortion D (plumb_bob: k1, k2, p1, p2, k3; rational_polynomial: k4, k5, k6 besides) and
the mount pose (x, y, z [m], roll, pitch, yaw [rad]) of the camera's REP 103 ``camera_link``
frame in base_link: x along the optical axis, y to the left, z up, rotated by yaw about z,
then pitch about y, then roll about x (fixed axes, as tf does), z its height above the floor.
The optical frame is the fixed rotation of it: z_opt = x_link, x_opt = -y_link, y_opt =
-z_link, so that K maps it to the sensor's columns (growing along x_opt) and rows (along
y_opt). A ``mirrored`` camera reads the sensor's columns out in reverse: image column u is
sensor column (width - 1 - u), as the OV7620 can be set to.

A camera straight down has pitch = +pi/2: the sensor's rows grow towards the platform's back
and its columns towards its right (-y); read out mirrored, the image's columns grow towards
the left (+y). That is the paper's camera (``model`` 'ideal', the default): the floor point
under the image centre is the platform-frame point ``mount_offset``, image rows grow towards
the platform's back (row 0 is the far edge) and columns towards its left, ``metres_per_pixel``
apart. With this orientation eq 24's e3 = arctan((x_A - x_B) / (y_A - y_B)) is the heading
error theta - theta_r and eq 25 holds as printed. As a pinhole camera it is K = (h /
metres_per_pixel, h / metres_per_pixel, image centre) at a height h = IDEAL_HEIGHT (only the
ratio is known; its CameraInfo says so), D = 0, pose (mount_offset, h, 0, pi/2, 0), mirrored;
its pixels map to the floor by that model's exact linear formula.

With ``model`` 'pinhole' the parameters camera.K, camera.D, camera.mount_pose and
camera.mirrored are the camera (their defaults: the ideal camera's, as a pinhole).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
import numpy as np
from omp_control.errors import ConfigError

IDEAL_HEIGHT = 1.0  # [m] the ideal camera's height above the floor (K's focal length over it)
#: the optical frame's axes x_opt, y_opt, z_opt (columns) in camera_link
OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: the distortion models of a CameraInfo the model takes, by their number of coefficients D
DISTORTION_MODELS = {5: 'plumb_bob', 8: 'rational_polynomial'}
#: cv2.undistortPoints's stop: its iterations [1] (a wide lens' corners: 1e-9 px back)
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT, 20, 0.0)
FOOTPRINT_SAMPLES = 16  # [1] points along each side of the image traced on the floor (footprint)


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the rotation matrix [1] of fixed-axis roll, pitch, yaw [rad]: Rz Ry Rx."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class CameraParams:
    """
    The camera's calibration: the image's size, the model and its parameters.

    For ``model`` 'ideal' the fields K, D, mount_pose and mirrored are not read (the
    properties ``intrinsics``, ``distortion``, ``pose`` and ``flipped`` give the ideal
    camera's); for 'pinhole' metres_per_pixel and mount_offset are not the camera's (the
    line detector's floor grid keeps metres_per_pixel as its resolution).
    """

    width: int  # [px]
    height: int  # [px]
    metres_per_pixel: float  # [m/px]
    mount_offset: tuple[float, float]  # [m] platform-frame floor point under the image centre
    line_width: float  # [m]
    model: str = 'ideal'  # 'ideal' or 'pinhole'
    K: tuple[float, ...] = ()  # [px] fx, fy, cx, cy (pinhole)
    D: tuple[float, ...] = ()  # [1] k1, k2, p1, p2, k3 (plumb_bob) or 8 (rational_polynomial)
    mount_pose: tuple[float, ...] = ()  # [m, m, m, rad, rad, rad] camera_link in base_link
    mirrored: bool = False  # columns read out in reverse (pinhole)

    def __post_init__(self):
        if self.model != 'pinhole':
            return
        if len(self.K) != 4 or not all(math.isfinite(v) for v in self.K):
            raise ConfigError('camera.K', f'must be 4 finite numbers fx, fy, cx, cy, got {self.K}')
        fx, fy, cx, cy = self.K
        if fx <= 0.0 or fy <= 0.0:
            raise ConfigError('camera.K', f'focal lengths fx = {fx}, fy = {fy} must be > 0 px')
        if not (0.0 <= cx <= self.width and 0.0 <= cy <= self.height):
            raise ConfigError(
                'camera.K', f'principal point ({cx}, {cy}) px is off the '
                f'{self.width}x{self.height} image')
        if len(self.D) not in DISTORTION_MODELS or not all(math.isfinite(v) for v in self.D):
            raise ConfigError('camera.D', f'must be 5 or 8 finite numbers, got {self.D}')
        if len(self.mount_pose) != 6 or not all(math.isfinite(v) for v in self.mount_pose):
            raise ConfigError('camera.mount_pose', 'must be 6 finite numbers x, y, z, roll, '
                              f'pitch, yaw, got {self.mount_pose}')
        if self.mount_pose[2] <= 0.0:
            raise ConfigError(
                'camera.mount_pose', f'z = {self.mount_pose[2]} m: the camera must be above '
                'the floor')
        w, h = self.width - 1, self.height - 1
        x, _ = self.pixel_to_body(np.array([0, w, w, 0, w / 2]), np.array([0, 0, h, h, h / 2]))
        if np.isnan(x).all():
            raise ConfigError('camera.mount_pose', 'the camera does not see the floor (the '
                              "image's corners and centre look at or above the horizon)")

    @classmethod
    def from_params(cls, p: dict) -> 'CameraParams':
        """Return the calibration of the parameters camera.* (ConfigError: one at fault)."""
        return cls(
            p['camera.width'], p['camera.height'], p['camera.metres_per_pixel'],
            tuple(p['camera.mount_offset']), p['camera.line_width'], p['camera.model'],
            tuple(p['camera.K']), tuple(p['camera.D']), tuple(p['camera.mount_pose']),
            p['camera.mirrored'])

    def with_intrinsics(self, k, d) -> 'CameraParams':
        """
        Return this camera with a CameraInfo's K (9 numbers, row by row) [px] and D [1].

        It is a pinhole camera at this one's pose (the ideal camera's: straight down,
        IDEAL_HEIGHT up, mirrored); this one itself if K and D are its own.
        ConfigError (camera.K, camera.D) for intrinsics the model refuses.
        """
        k = tuple(float(v) for v in k)
        intrinsics, d = (k[0], k[4], k[2], k[5]), tuple(float(v) for v in d)
        if intrinsics == self.intrinsics and (d == self.distortion or not any(d) and not any(
                self.distortion)):
            return self
        return replace(self, model='pinhole', K=intrinsics, D=d, mount_pose=self.pose,
                       mirrored=self.flipped)

    @property
    def ideal(self) -> bool:
        """Whether this is the ideal camera (the paper's: its exact linear formula)."""
        return self.model == 'ideal'

    @property
    def center(self) -> tuple[float, float]:
        """(column, row) of the image centre [px]."""
        return (self.width - 1) / 2.0, (self.height - 1) / 2.0

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """Return K's fx, fy, cx, cy [px] (the ideal camera's: IDEAL_HEIGHT up)."""
        if not self.ideal:
            return self.K
        f = IDEAL_HEIGHT / self.metres_per_pixel  # [px]
        return (f, f, *self.center)

    @property
    def distortion(self) -> tuple[float, ...]:
        """Return D [1] (the ideal camera's: plumb_bob, none)."""
        return self.D if not self.ideal else (0.0,) * 5

    @property
    def pose(self) -> tuple[float, ...]:
        """Return camera_link's pose in base_link x, y, z [m], roll, pitch, yaw [rad]."""
        if not self.ideal:
            return self.mount_pose
        return (*self.mount_offset, IDEAL_HEIGHT, 0.0, math.pi / 2, 0.0)

    @property
    def flipped(self) -> bool:
        """Whether the image's columns are the sensor's in reverse (the ideal camera's are)."""
        return self.mirrored if not self.ideal else True

    def _optical(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return K (3x3) [px], D [1], the optical frame's rotation in base_link and origin [m]."""
        fx, fy, cx, cy = self.intrinsics
        k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        pose = self.pose
        return (k, np.array(self.distortion, dtype=float), rotation(*pose[3:]) @ OPTICAL,
                np.array(pose[:3], dtype=float))

    def pixel_to_body(self, u, v):
        """
        Return the platform-frame floor point (x, y) [m] that pixel (u, v) sees (arrays).

        Column u, row v [px] of the image; NaN where the pixel's ray does not meet the floor
        (at or above the horizon). The ideal camera by its exact linear formula.
        """
        u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
        if self.ideal:
            uc, vc = self.center
            ox, oy = self.mount_offset
            mpp = self.metres_per_pixel
            return ox + (vc - v) * mpp, oy + (u - uc) * mpp
        k, d, r, t = self._optical()
        sensor_u = self.width - 1 - u if self.flipped else u
        pixels = np.stack(np.broadcast_arrays(sensor_u, v), axis=-1).reshape(-1, 1, 2)
        normal = cv2.undistortPoints(pixels, k, d, None, None, None, UNDISTORT_CRITERIA)
        rays = np.concatenate([normal.reshape(-1, 2), np.ones((len(pixels), 1))], axis=1) @ r.T
        down = rays[:, 2] < 0.0
        s = np.where(down, -t[2] / np.where(down, rays[:, 2], -1.0), np.nan)  # [m] along a ray
        shape = np.broadcast_shapes(u.shape, v.shape)
        return ((t[0] + s * rays[:, 0]).reshape(shape), (t[1] + s * rays[:, 1]).reshape(shape))

    def footprint(self, per_side: int = FOOTPRINT_SAMPLES) -> np.ndarray:
        """
        Return the floor outline the image's border sees, (n, 2) platform-frame x, y [m].

        Round the border from pixel (0, 0) by the first row, ``per_side`` points a side from
        each corner on: a tilted or distorted camera's edges are curves on the floor. Border
        pixels whose rays miss the floor (above the horizon) are left out. The ideal camera's
        footprint is its four corners' rectangle.
        """
        w, h = self.width - 1, self.height - 1
        n = 1 if self.ideal else per_side
        s = np.arange(n) / n  # [1] along a side, from its corner
        u = np.concatenate([s * w, np.full(n, w), (1.0 - s) * w, np.zeros(n)])
        v = np.concatenate([np.zeros(n), s * h, np.full(n, h), (1.0 - s) * h])
        x, y = self.pixel_to_body(u, v)
        seen = np.isfinite(x) & np.isfinite(y)
        return np.column_stack([x[seen], y[seen]])

    def body_to_pixel(self, x, y):
        """
        Return the pixel (u, v) [px] that sees the platform-frame floor point (x, y) [m].

        Arrays; NaN for a point behind the camera (or in its plane). It may lie off the image.
        """
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape)
        if self.ideal:
            uc, vc = self.center
            ox, oy = self.mount_offset
            mpp = self.metres_per_pixel
            return (np.broadcast_to(uc + (y - oy) / mpp, shape),
                    np.broadcast_to(vc - (x - ox) / mpp, shape))
        k, d, r, t = self._optical()
        floor = np.stack(np.broadcast_arrays(x, y, np.zeros(shape)), axis=-1).reshape(-1, 3)
        optical = (floor - t) @ r  # each point in the optical frame [m]
        ahead = optical[:, 2] > 0.0
        uv = np.full((len(floor), 2), np.nan)
        if ahead.any():
            projected, _ = cv2.projectPoints(optical[ahead], np.zeros(3), np.zeros(3), k, d)
            uv[ahead] = projected.reshape(-1, 2)
        u = self.width - 1 - uv[:, 0] if self.flipped else uv[:, 0]
        return u.reshape(shape), uv[:, 1].reshape(shape)
