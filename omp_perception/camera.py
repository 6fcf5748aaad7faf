"""
Camera calibration: how image pixels map to the floor under the platform (eqs 24-25).

The paper does not state it. Here the camera looks straight down; the floor point under the
image centre is the platform-frame point ``mount_offset``; image rows grow towards the
platform's back (row 0 is the far edge) and columns grow towards its left (+y),
``metres_per_pixel`` apart. With this orientation eq 24's e3 = arctan((x_A - x_B) / (y_A -
y_B)) is the heading error theta - theta_r and eq 25 holds as printed (a camera read out
mirrored, as the OV7620 can be set to).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraParams:
    width: int  # [px]
    height: int  # [px]
    metres_per_pixel: float  # [m/px]
    mount_offset: tuple[float, float]  # [m] platform-frame floor point under the image centre
    line_width: float  # [m]

    @classmethod
    def from_params(cls, p: dict) -> 'CameraParams':
        return cls(
            p['camera.width'], p['camera.height'], p['camera.metres_per_pixel'],
            tuple(p['camera.mount_offset']), p['camera.line_width'])

    @property
    def center(self) -> tuple[float, float]:
        """(column, row) of the image centre [px]."""
        return (self.width - 1) / 2.0, (self.height - 1) / 2.0

    def pixel_to_body(self, col, row):
        """Platform-frame floor coordinates (x, y) [m] of pixel (col, row)."""
        uc, vc = self.center
        ox, oy = self.mount_offset
        mpp = self.metres_per_pixel
        return ox + (vc - np.asarray(row)) * mpp, oy + (np.asarray(col) - uc) * mpp
