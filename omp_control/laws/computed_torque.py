"""
``computed_torque``: feedback linearisation of eq 9 with PD on e_p.

The model x2' = A x2 + B(theta) u (eq 9) is inverted,

    u = B^-1 (x_r'' - Kd e_v - Kp e_p - A x2),    e_v = x2 - x_r',

so that e_p'' + Kd e_p' + Kp e_p = 0 (Spong, Hutchinson and Vidyasagar, Robot Modeling and
Control, 2006, Sec. 8.3); alpha = x_r' - Kd^-1 Kp e_p, e_b = e_v.
"""

from __future__ import annotations

from omp_control.controller import ControlStep
from omp_control.laws.common import accelerating, diagonal, errors
from omp_control.model import PlatformParams

#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.kp', 'controller.kd')


class ComputedTorque:
    """Feedback linearisation of eq 9 with PD on e_p: gains Kp [1/s^2] and Kd [1/s]."""

    def __init__(self, platform: PlatformParams, kp, kd):
        self.platform, self.kp, self.kd = platform, kp, kd

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, ev = errors(x1, x2, x_r, x_r_dot)
        accel = tuple(x_r_ddot[i] - self.kd[i] * ev[i] - self.kp[i] * ep[i] for i in range(3))
        alpha = tuple(x_r_dot[i] - self.kp[i] / self.kd[i] * ep[i] for i in range(3))
        return accelerating(self.platform, x1, x2, ep, accel, alpha, ev)


def make(platform: PlatformParams, params: dict) -> ComputedTorque:
    """Return the law with controller.kp [1/s^2] and controller.kd [1/s] (diagonals)."""
    return ComputedTorque(
        platform, diagonal(params, 'controller.kp'), diagonal(params, 'controller.kd'))
