"""
``kinematic_p``: the reference velocity fed forward plus P on x, y and heading.

alpha = x_r' - Kp e_p, the shape of WPILib's HolonomicDriveController; the wheel speeds of
alpha are what servos in velocity mode track (servo.mode velocity). In voltage mode the
voltages bring the velocity to alpha at the rate Kv, u = B^-1 (Kv (alpha - x2) - A x2);
e_b = x2 - alpha.
"""

from __future__ import annotations

from omp_control.controller import ControlStep
from omp_control.laws.common import accelerating, diagonal, errors
from omp_control.model import PlatformParams

#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.kin_kp', 'controller.kin_kv')


class KinematicP:
    """Feed-forward plus P on the posture (gain Kp [1/s]), a velocity loop Kv [1/s] in volts."""

    def __init__(self, platform: PlatformParams, kp, kv):
        self.platform, self.kp, self.kv = platform, kp, kv

    def compute(self, x1, x2, x_r, x_r_dot, x_r_ddot) -> ControlStep:
        ep, _ = errors(x1, x2, x_r, x_r_dot)
        alpha = tuple(x_r_dot[i] - self.kp[i] * ep[i] for i in range(3))
        e_b = tuple(x2[i] - alpha[i] for i in range(3))
        accel = tuple(-self.kv[i] * e_b[i] for i in range(3))
        return accelerating(self.platform, x1, x2, ep, accel, alpha, e_b)


def make(platform: PlatformParams, params: dict) -> KinematicP:
    """Return the law with controller.kin_kp and controller.kin_kv [1/s] (diagonals)."""
    return KinematicP(
        platform, diagonal(params, 'controller.kin_kp'), diagonal(params, 'controller.kin_kv'))
