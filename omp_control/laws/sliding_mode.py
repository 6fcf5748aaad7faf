"""
``sliding_mode``: a sliding surface on e_p with a boundary layer against chattering.

The surface s = e_v + Lambda e_p (e_v = x2 - x_r') is reached by

    u = B^-1 (x_r'' - Lambda e_v - K sat(s / phi) - A x2),    sat(z) = clip(z, -1, 1),

(Slotine and Li, Applied Nonlinear Control, 1991, Sec. 7.2); inside the layer |s| < phi the
law is linear with slope K / phi. e_b is s, alpha = x_r' - Lambda e_p.
"""

from __future__ import annotations

from omp_control.controller import ControlStep
from omp_control.laws.common import accelerating, diagonal, errors
from omp_control.model import PlatformParams
from omp_control.parameters import own_spec

PARAMETERS = (
    own_spec('sliding_mode', 'lambda', 'double_array', '1/s', 'surface slope Lambda, diagonal '
             "(the slow poles of eq 23 for Table 1's K1, K2)", 'smc_lambda', low=0.0, high=1e4,
             default=(1.56, 1.56, 2.27)),
    own_spec('sliding_mode', 'gain', 'double_array', 'm/s^2, m/s^2, rad/s^2', 'reaching gain K, '
             'diagonal', 'smc_gain', low=0.0, high=1e4, default=(0.05, 0.05, 0.2)),
    own_spec('sliding_mode', 'boundary', 'double_array', 'm/s, m/s, rad/s', 'boundary layer phi '
             '(against chattering), diagonal (K / phi = 4 /s)', 'smc_boundary', low=0.0,
             high=100.0, default=(0.0125, 0.0125, 0.05)),
)
#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.sliding_mode.lambda', 'controller.sliding_mode.gain',
           'controller.sliding_mode.boundary')


class SlidingMode:
    """Sliding surface on e_p with a boundary layer: Lambda [1/s], K [m/s^2], phi [m/s]."""

    def __init__(self, platform: PlatformParams, lam, gain, boundary):
        self.platform, self.lam, self.gain, self.boundary = platform, lam, gain, boundary

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = errors(x1, x2, x_r, x_r_dot)
        s = tuple(ev[i] + self.lam[i] * ep[i] for i in range(3))
        accel = tuple(
            x_r_ddot[i] - self.lam[i] * ev[i]
            - self.gain[i] * max(-1.0, min(1.0, s[i] / self.boundary[i])) for i in range(3))
        alpha = tuple(x_r_dot[i] - self.lam[i] * ep[i] for i in range(3))
        return accelerating(self.platform, x1, x2, ep, accel, alpha, s)


def make(platform: PlatformParams, params: dict) -> SlidingMode:
    """Return the law with controller.sliding_mode.lambda, gain and boundary (diagonals)."""
    return SlidingMode(
        platform, diagonal(params, 'controller.sliding_mode.lambda'),
        diagonal(params, 'controller.sliding_mode.gain'),
        diagonal(params, 'controller.sliding_mode.boundary'))
