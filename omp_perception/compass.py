"""
CMPS03-like compass: heading from the horizontal magnetic field, with bias, noise, resolution.

The platform-frame field of a platform at heading theta (north = global +y) is
B_h (sin theta, cos theta), so theta = atan2(b_x, b_y). The module adds a constant bias and
Gaussian noise, rounds to its resolution (0.1 deg for the CMPS03) and wraps to (-pi, pi].
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from omp_control.model import wrap_angle


@dataclass(frozen=True)
class CompassParams:
    noise_std: float  # [deg]
    bias: float  # [deg]
    resolution: float  # [deg]

    @classmethod
    def from_params(cls, p: dict) -> 'CompassParams':
        return cls(p['compass.noise_std'], p['compass.bias'], p['compass.resolution'])


def heading(
    field_x: float, field_y: float, params: CompassParams, rng: np.random.Generator | None
) -> float:
    """Measured heading [rad] from the platform-frame field components [T]."""
    degrees = math.degrees(math.atan2(field_x, field_y)) + params.bias
    if rng is not None and params.noise_std > 0:
        degrees += float(rng.normal(0.0, params.noise_std))
    degrees = round(degrees / params.resolution) * params.resolution
    return wrap_angle(math.radians(degrees))
