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

#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.smc_lambda', 'controller.smc_gain', 'controller.smc_boundary')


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
    """Return the law with controller.smc_lambda, smc_gain and smc_boundary (diagonals)."""
    return SlidingMode(
        platform, diagonal(params, 'controller.smc_lambda'),
        diagonal(params, 'controller.smc_gain'), diagonal(params, 'controller.smc_boundary'))
