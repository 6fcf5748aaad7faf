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
from omp_control.parameters import own_spec

PARAMETERS = (
    own_spec('computed_torque', 'kp', 'double_array', '1/s^2', 'proportional gain on e_p, '
             'diagonal (the error poles of eq 23 for K1, K2 of Table 1: -1.56 and -3.97 /s on '
             'x, y; -2.27 and -4.59 /s on theta)', 'kp', low=0.0, high=1e6,
             default=(6.2, 6.2, 10.43)),
    own_spec('computed_torque', 'kd', 'double_array', '1/s', 'derivative gain on e_p, diagonal',
             'kd', low=0.0, high=1e4, default=(5.53, 5.53, 6.86)),
)
#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.computed_torque.kp', 'controller.computed_torque.kd')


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
    """Return the law with controller.computed_torque.kp [1/s^2] and kd [1/s] (diagonals)."""
    return ComputedTorque(platform, diagonal(params, 'controller.computed_torque.kp'),
                          diagonal(params, 'controller.computed_torque.kd'))
