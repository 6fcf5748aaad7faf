"""
CMPS03-like compass: heading from the magnetic field, with bias, noise, resolution.

The frame convention (the paper's Sec. 4, eq 25): theta is the platform's heading, the angle
from the global +x axis to the platform's x axis, counter-clockwise, and north is the global
+y. The global frame is thus East-North-Up (REP 103) and the platform frame base_link (x
ahead, y left, z up). The platform-frame field of a level platform at heading theta is
B_h (sin theta, cos theta) (north = global +y), so theta = atan2(b_x, b_y). The module adds a
constant bias and Gaussian noise, rounds to its resolution (0.1 deg for the CMPS03) and wraps
to (-pi, pi].

Before that, as a calibrated eCompass does (Ozyagcilar, "Implementing a Tilt-Compensated
eCompass using Accelerometer and Magnetometer Sensors", Freescale AN4248, 2015):

* the hard-iron offset (a field fixed to the platform, x, y, z) is subtracted;
* with the gravity an accelerometer reads (the specific force: +g up when level, as REP 145
  has it), the field is de-rotated to the level frame of the same heading: roll
  phi = atan2(a_y, a_z) (AN4248 eq 13), pitch = atan2(-a_x, a_y sin phi + a_z cos phi)
  (eq 15), then the field rotated back by the roll about x and the pitch about y (eq 22;
  AN4248's frame has y right and z down, this one y left and z up, whence the signs);
* the magnetic declination (east of true north positive, as charts give it: the true bearing
  is the magnetic one plus the declination) turns magnetic north into true north. A bearing
  is clockwise, theta counter-clockwise: theta = atan2(b_x, b_y) - declination.

An IMU that reports its orientation in ENU (REP 103, REP 145: yaw 0 with x pointing east,
counter-clockwise positive) and is mounted along base_link reports theta as its yaw: the
z-y-x (yaw, pitch, roll) Euler yaw of its orientation is theta itself, tilted or not.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from omp_control.errors import BadMessage
from omp_control.model import wrap_angle
from omp_control.parameters import default_of


@dataclass(frozen=True)
class CompassParams:
    noise_std: float  # [deg]
    bias: float  # [deg]
    resolution: float  # [deg]
    declination: float = default_of('compass.declination')  # [rad] east of true north
    hard_iron: tuple[float, float, float] = default_of('compass.hard_iron')  # [T] x, y, z

    @classmethod
    def from_params(cls, p: dict) -> 'CompassParams':
        return cls(p['compass.noise_std'], p['compass.bias'], p['compass.resolution'],
                   p['compass.declination'], tuple(p['compass.hard_iron']))


def roll_pitch(gravity: tuple[float, float, float]) -> tuple[float, float]:
    """
    Return the roll and pitch [rad] of a platform from the gravity [m/s^2] it reads.

    AN4248 eqs 13 and 15: the specific force (a_x, a_y, a_z), +g on z when level. BadMessage
    if there is none (free fall, or no accelerometer).
    """
    a_x, a_y, a_z = gravity
    if a_y == 0.0 and a_z == 0.0 and a_x == 0.0:
        raise BadMessage('no gravity (all three accelerations 0)')
    phi = math.atan2(a_y, a_z)
    return phi, math.atan2(-a_x, a_y * math.sin(phi) + a_z * math.cos(phi))


def level_field(field: tuple[float, float, float], params: CompassParams,
                gravity: tuple[float, float, float] | None = None) -> tuple[float, float]:
    """
    Return the horizontal field (b_x, b_y) [T] in the level frame of the platform's heading.

    ``field``: the platform-frame field [T]; the hard-iron offset is subtracted, then, with
    ``gravity`` [m/s^2], the field is de-rotated by the roll and pitch (AN4248 eq 22).
    Without gravity the platform is taken to be level.
    """
    b_x, b_y, b_z = (f - h for f, h in zip(field, params.hard_iron))
    if gravity is None:
        return b_x, b_y
    phi, pitch = roll_pitch(gravity)
    b_yz = b_y * math.sin(phi) + b_z * math.cos(phi)  # b_z after the roll about x
    return (b_x * math.cos(pitch) + b_yz * math.sin(pitch),
            b_y * math.cos(phi) - b_z * math.sin(phi))


def true_heading(field: tuple[float, float, float], params: CompassParams,
                 gravity: tuple[float, float, float] | None = None) -> float:
    """
    Return theta [rad] from the platform-frame field [T]: true north, no noise, no rounding.

    BadMessage if the level field has no horizontal part, or is not finite (a field so large
    that its de-rotation overflows).
    """
    b_x, b_y = level_field(field, params, gravity)
    if not (math.isfinite(b_x) and math.isfinite(b_y)):
        raise BadMessage(f'the level field ({b_x}, {b_y}) is not finite')
    if b_x == 0.0 and b_y == 0.0:
        raise BadMessage('no horizontal field')
    return math.atan2(b_x, b_y) - params.declination


def heading(
    field_x: float, field_y: float, params: CompassParams, rng: np.random.Generator | None,
    field_z: float = 0.0, gravity: tuple[float, float, float] | None = None,
    noise: float | None = None,
) -> float:
    """
    Return the measured heading [rad] from the platform-frame field components [T].

    ``gravity`` [m/s^2]: tilt compensation (``field_z`` then counts); without it, a level
    platform. ``noise`` [deg]: the reading's noise drawn already (``heading_noise``), in place
    of a draw from ``rng``.
    """
    degrees = math.degrees(true_heading((field_x, field_y, field_z), params, gravity))
    degrees += params.bias
    if noise is None:
        noise = heading_noise(params, rng)
    if noise is not None:
        degrees += noise
    degrees = round(degrees / params.resolution) * params.resolution
    return wrap_angle(math.radians(degrees))


def heading_noise(params: CompassParams, rng: np.random.Generator | None) -> float | None:
    """Return a reading's heading noise [deg] drawn from ``rng`` (None: without one or noise)."""
    if rng is not None and params.noise_std > 0:
        return float(rng.normal(0.0, params.noise_std))
    return None
