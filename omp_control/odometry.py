"""
Wheel odometry: the platform's pose by dead reckoning from its encoders (eqs 4-6).

Between two encoder readings each wheel turned by its angle's change d_phi_i [rad]; over the
interval h [s] the wheels' speeds are z = d_phi / h and, by eq 6, q_C' = r H(theta) z. The
heading advances by theta' h; the position by q_C' taken at the interval's middle heading
(second order: exact on a straight line, and on an arc to O(h^3)). Nothing corrects it, so it
drifts as a real robot's does: with the encoders' whole counts, the rollers' ripple, the
gears' backlash, a slipping wheel and any error of the model's r and L. The twist is eq 6's
velocity of the interval's wheel speeds at its end's heading, in the global frame.
"""

from __future__ import annotations

from omp_control.model import platform_rates, PlatformParams, wrap_angle


class WheelOdometry:
    """Dead reckoning from the encoder angles, in the frame of the pose it starts from."""

    def __init__(self, platform: PlatformParams, pose, angles=(0.0, 0.0, 0.0)):
        self.platform = platform
        self.pose = tuple(float(v) for v in pose)  # [m, m, rad]
        self.twist = (0.0, 0.0, 0.0)  # [m/s, m/s, rad/s] global frame
        self.angles = tuple(float(a) for a in angles)  # [rad] the last encoder reading

    def update(self, angles, h: float):
        """Advance by the encoder angles [rad] read h [s] after the last; return (pose, twist)."""
        angles = tuple(float(a) for a in angles)
        if h <= 0.0:
            raise ValueError(f'odometry interval h = {h} s must be positive')
        z = [(a - b) / h for a, b in zip(angles, self.angles)]  # [rad/s] eq 4's z
        x, y, theta = self.pose
        omega = platform_rates(theta, *z, self.platform)[2]  # [rad/s] independent of theta
        vx, vy, _ = platform_rates(theta + 0.5 * omega * h, *z, self.platform)  # eq 6
        self.pose = (x + vx * h, y + vy * h, float(wrap_angle(theta + omega * h)))
        self.twist = tuple(float(v) for v in platform_rates(self.pose[2], *z, self.platform))
        self.angles = angles
        return self.pose, self.twist
