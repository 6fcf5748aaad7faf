"""
Where along the track the platform is: its arc length s, from odometry and the line's heading.

In camera mode the master knows the line only as the camera sees it, relative to the platform;
to feed the path's curvature forward it needs the arc length of the line's point under the
platform (the nearest point). A one-state extended Kalman filter estimates it each period T:

predict, by odometry (the Frenet frame of the nearest point, d the platform's signed offset
to the left of the line, kappa the path's curvature there, v_t the measured velocity x2 along
the line's heading theta_r):

    s <- s + T v_t / (1 - kappa d)        P <- P + q T

correct, by the heading: the line under the camera heads theta_r = theta_C - e3 (compass and
camera, eq 25), which is the path's tangent heading psi(s) at the nearest point:

    nu = wrap(theta_r - psi(s)),  H = kappa(s),  K = P H / (H^2 P + R),
    s <- s + K nu,                P <- (1 - K H) P

On a straight stretch H = 0 and odometry alone carries s; on a curve the heading pins it down
(an error ds shows as kappa ds of heading), the more the sharper the curve. The camera reads
the line's heading where the line crosses its rows, which is the nearest point's only on the
line: off it the two differ by up to about kappa |d|, so R grows by (kappa d)^2. An innovation
beyond ``gate`` standard deviations is not taken (a heading that fits no nearby arc length);
``resets`` of them in a row mean the estimate has lost its way, and its variance opens to
P0 again, so that the heading takes it back.

q [m^2/s] is the rate at which odometry's error grows, R [rad^2] the variance of theta_r
(the compass's noise and the camera's e3 noise), P0 [m^2] the variance of the start s0.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from omp_control.model import wrap_angle
from omp_control.paths import ReferencePath


@dataclass(frozen=True)
class AlongTrackParams:
    q: float  # [m^2/s] growth of odometry's along-track error variance
    R: float  # [rad^2] variance of the measured line heading theta_r
    P0: float  # [m^2] variance of the start arc length
    gate: float = 5.0  # [1] innovations beyond this many standard deviations are not taken
    resets: int = 10  # [1] that many in a row open the variance to P0 again


class ArcLengthEstimator:
    """The arc length s [m] of the platform's nearest path point, and its variance P [m^2]."""

    def __init__(self, path: ReferencePath, s0: float, params: AlongTrackParams):
        self.path, self.params = path, params
        self.s, self.P = float(s0), float(params.P0)
        self.rejected = 0  # innovations beyond the gate, since the start
        self._in_a_row = 0  # of them, up to now
        self._offset = 0.0  # [m] the platform's offset from the line, from the last predict

    @property
    def std(self) -> float:
        """Return the estimate's standard deviation [m]."""
        return math.sqrt(self.P)

    def predict(self, v_t: float, offset: float, period: float) -> None:
        """
        Carry s one period on by odometry.

        v_t [m/s] along the line's heading, offset d [m] left of the line, period T [s].
        """
        kappa = self.path.sample_at(self.s).curvature
        self._offset = offset if math.isfinite(offset) else 0.0
        shrink = 1.0 - kappa * offset
        if shrink > 0.1 and math.isfinite(v_t):  # beyond: the platform far off a tight curve
            s = self.s + period * v_t / shrink
            self.s = self.path.sample_at(s).s  # wrapped (closed) or clamped (open)
        self.P += self.params.q * period

    def correct(self, theta_r: float) -> None:
        """Take the measured heading [rad] of the line under the platform."""
        g = self.path.sample_at(self.s)
        H = g.curvature  # d psi / d s [1/m]
        nu = wrap_angle(theta_r - g.heading)
        S = H * H * self.P + self.params.R + (H * self._offset)**2  # innovation variance [rad^2]
        if not math.isfinite(nu) or nu * nu > self.params.gate**2 * S:
            self.rejected += 1
            self._in_a_row += 1
            if self._in_a_row >= self.params.resets:
                self.P, self._in_a_row = self.params.P0, 0  # lost its way: start over
            return
        self._in_a_row = 0
        K = self.P * H / S
        self.s = self.path.sample_at(self.s + K * nu).s
        self.P = (1.0 - K * H) * self.P
