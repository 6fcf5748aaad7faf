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
from omp_control.parameters import own_spec

PARAMETERS = (
    own_spec('kinematic_p', 'kp', 'double_array', '1/s', "P gain on e_p, diagonal (K1's)",
             'kin_kp', low=0.0, high=1e4, default=(1.2, 1.2, 1.9)),
    own_spec('kinematic_p', 'kv', 'double_array', '1/s', 'voltage mode, rate at which the '
             "velocity is brought to the commanded one, diagonal (K2's)", 'kin_kv', low=0.0,
             high=1e4, default=(4.3346, 4.3346, 4.9617)),
)
#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.kinematic_p.kp', 'controller.kinematic_p.kv')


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
    """Return the law with controller.kinematic_p.kp and kv [1/s] (diagonals)."""
    return KinematicP(platform, diagonal(params, 'controller.kinematic_p.kp'),
                      diagonal(params, 'controller.kinematic_p.kv'))
