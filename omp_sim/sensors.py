"""
Sensor models of the simulated platform: downward camera, magnetometer, wheel encoders.

The camera's geometry is its calibration, omp_perception.camera.CameraParams, which the line
detector uses to read the image back. The pixel noise is a function of the frame's stamp
(omp_perception.noise), so a frame sent twice is the same frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from omp_control.paths import ReferencePath
from omp_perception.camera import CameraParams

_SHIFT = 4  # fractional bits of cv2's sub-pixel drawing
_SPACING_PX = 4  # [px] spacing of the drawn path points


class CameraModel:
    """
    Renders the mono8 image of the floor under the platform: the path as a dark line.

    Every part of the path in view is drawn (both branches of a crossing). With a
    ``dash_length`` [m] the line is dashes that long from arc length 0, ``gap_length`` [m]
    apart.
    """

    def __init__(self, params: CameraParams, path: ReferencePath, dash_length: float = 0.0,
                 gap_length: float = 0.0):
        self.params = params
        # the path every 4 pixels: on the paper's circle the chords then miss it by 0.003 px
        n = max(2, int(math.ceil(path.length / (_SPACING_PX * params.metres_per_pixel))) + 1)
        s = np.linspace(0.0, path.length, n)
        g = path.sample(s)
        self._points = np.stack([g.x, g.y], axis=1)  # [m]
        self._drawn = np.ones(n, dtype=bool)  # the points on the line (not in a gap)
        if dash_length > 0.0 and gap_length > 0.0:
            self._drawn = np.mod(s, dash_length + gap_length) < dash_length
        half_diag = 0.5 * math.hypot(params.width, params.height) * params.metres_per_pixel
        self._view_radius = half_diag + params.line_width  # [m] floor the image can show
        self._thickness = max(1, int(round(params.line_width / params.metres_per_pixel)))  # [px]

    def render(self, pose, noise_seed: int | None) -> np.ndarray:
        """
        Return the image for platform pose (x, y, theta) [m, m, rad].

        Pixel noise if a seed is given.
        """
        p = self.params
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        ox, oy = p.mount_offset
        # floor under the image centre
        centre = np.array([x + c * ox - s * oy, y + s * ox + c * oy])
        rel = self._points - centre
        near = np.flatnonzero(
            (np.einsum('ij,ij->i', rel, rel) <= self._view_radius**2) & self._drawn)
        image = np.full((p.height, p.width), p.floor_level, dtype=np.uint8)
        if near.size:
            # body-frame offsets from the image centre, then pixels (columns to +y, rows to -x)
            bx = c * rel[near, 0] + s * rel[near, 1]
            by = -s * rel[near, 0] + c * rel[near, 1]
            uc, vc = p.center
            pix = np.stack([uc + by / p.metres_per_pixel, vc - bx / p.metres_per_pixel], axis=1)
            fixed = np.round(pix * (1 << _SHIFT)).astype(np.int32)
            runs = np.split(fixed, np.flatnonzero(np.diff(near) != 1) + 1)  # contiguous pieces
            cv2.polylines(image, [r.reshape(-1, 1, 2) for r in runs], False, int(p.line_level),
                          self._thickness, cv2.LINE_AA, _SHIFT)
        if noise_seed is not None and p.noise_std > 0:
            noisy = np.empty(image.shape, dtype=np.float32)
            cv2.setRNGSeed(noise_seed)  # OpenCV's generator: 10x faster than numpy's normals here
            cv2.randn(noisy, 0.0, p.noise_std)
            noisy += image
            np.rint(noisy, out=noisy)
            image = np.clip(noisy, 0, 255).astype(np.uint8)
        return image


def magnetic_field(theta: float, horizontal: float, vertical: float) -> tuple[float, float, float]:
    """Earth's field [T] in the platform frame at heading theta; north is the global +y axis."""
    return horizontal * math.sin(theta), horizontal * math.cos(theta), vertical


def encoder_angle(angle: float, counts_per_rev: int) -> float:
    """
    Return the wheel angle [rad] an incremental encoder reports.

    Whole counts times 2 pi / counts.
    """
    return math.floor(angle * counts_per_rev / (2.0 * math.pi)) * (2.0 * math.pi / counts_per_rev)
