"""
Paths handed over at runtime (a planner's nav_msgs/Path on /plan), and the switch to them.

``plan_path`` turns the poses' positions into a ``Waypoints`` spline (by chord length, then
re-parameterised by arc length as every ReferencePath is), closed when the last pose is back
on the first, or raises ``PlanRefused`` naming why it cannot be followed: no poses, too short,
non-finite, a frame other than the one the master works in, or crossing itself where
crossings are not allowed.

``BlendedReference`` switches the reference from the old path to the new one without a jump:
the new reference starts from the new path's point nearest the old reference, at the same
speed, and over ``duration`` [s] the reference moves from the old to the new one along the
quintic smoothstep sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, whose first two derivatives
vanish at both ends. x_r, x_r' and x_r'' therefore stay continuous, and so does eq 20's u.
"""

from __future__ import annotations

import math

import numpy as np
from omp_control.errors import ConfigError, PlanRefused
from omp_control.paths import Reference, ReferenceGenerator, ReferencePath, Waypoints

MIN_LENGTH = 0.01  # [m] the shortest path worth following
CLOSE_GAP = 1e-3  # [m] a path whose last pose is this near its first is closed
CROSSING_SAMPLES = 400  # chords the spline is checked on for crossings


def _chords_cross(xy: np.ndarray, closed: bool) -> bool:
    """Whether two chords of the polyline xy (n, 2) that do not share an end cross."""
    a, b = xy[:-1], xy[1:]
    n = len(a)

    def side(p, q, r):  # sign of the cross product (q - p) x (r - p), all pairs
        return np.sign((q[:, None, 0] - p[:, None, 0]) * (r[None, :, 1] - p[:, None, 1])
                       - (q[:, None, 1] - p[:, None, 1]) * (r[None, :, 0] - p[:, None, 0]))
    s1, s2 = side(a, b, a), side(a, b, b)  # chord j's ends against chord i
    crossing = (s1 * s2 < 0) & (s1.T * s2.T < 0)
    i, j = np.indices((n, n))
    near = np.abs(i - j) <= 1
    if closed:
        near |= np.abs(i - j) == n - 1
    return bool(np.any(crossing & ~near))


def plan_path(points, frame_id: str, frame: str, allow_crossing: bool) -> ReferencePath:
    """
    Return the path through ``points`` [(x, y) m], given in ``frame_id``, or raise PlanRefused.

    ``frame`` is the frame the master works in; ``allow_crossing`` lets the path cross
    itself (a figure-eight).
    """
    if frame_id != frame:
        raise PlanRefused(f'frame {frame_id!r}: the master follows paths in {frame!r}')
    P = np.array(points, dtype=float).reshape(-1, 2)
    if not len(P):
        raise PlanRefused('empty: no poses')
    if not np.all(np.isfinite(P)):
        raise PlanRefused('non-finite position in the poses')
    keep = np.concatenate([[True], np.hypot(*np.diff(P, axis=0).T) > 1e-9])
    P = P[keep]  # a pose repeated is one way-point
    closed = len(P) >= 4 and math.hypot(*(P[-1] - P[0])) <= CLOSE_GAP
    if closed:
        P = P[:-1]
    chords = float(np.sum(np.hypot(*np.diff(P, axis=0).T))) if len(P) > 1 else 0.0
    if len(P) < 2 or chords < MIN_LENGTH:
        raise PlanRefused(f'too short: {chords:.3g} m through {len(P)} distinct poses '
                          f'(at least {MIN_LENGTH:g} m)')
    try:
        path = Waypoints(P, closed=closed)
    except ConfigError as err:
        raise PlanRefused(err.message) from None
    if not allow_crossing:
        g = path.sample(np.linspace(0.0, path.length, CROSSING_SAMPLES + 1))
        if _chords_cross(np.column_stack([g.x, g.y]), path.closed):
            raise PlanRefused('self-intersecting (master.plan_crossings is false)')
    return path


def smoothstep(tau: float) -> tuple[float, float, float]:
    """Return the quintic smoothstep sigma and its first two derivatives in tau, held in [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


class BlendedReference:
    """The reference moving from ``old`` (anything with ``at(t)``) onto a new path from t0 [s]."""

    def __init__(self, old, path: ReferencePath, t0: float, duration: float):
        self.old, self.t0, self.duration = old, float(t0), float(duration)
        here = old.at(t0).x_r
        s = path.closest(float(here[0]), float(here[1]))
        v_R = old.v_R
        self.new = ReferenceGenerator(path, v_R, s - v_R * t0)
        self.path, self.v_R = path, v_R

    def settled(self, t: float):
        """Return the reference from t [s] on: this one while it blends, the new one after."""
        return self if t < self.t0 + self.duration else self.new

    def at(self, t: float) -> Reference:
        """Return the reference at time t [s] (a scalar; later calls for later times)."""
        new = self.new.at(t)
        if self.duration <= 0.0 or t >= self.t0 + self.duration:
            return new
        if isinstance(self.old, BlendedReference):  # a blend cut short by this one, ended
            self.old = self.old.settled(t)
        old = self.old.at(t)
        sigma, d1, d2 = smoothstep((t - self.t0) / self.duration)
        d1, d2 = d1 / self.duration, d2 / self.duration ** 2  # [1/s], [1/s^2]
        gap = new.x_r - old.x_r
        gap[2] = math.remainder(gap[2], 2.0 * math.pi)  # the short way round
        gap_dot, gap_ddot = new.x_r_dot - old.x_r_dot, new.x_r_ddot - old.x_r_ddot
        return Reference(
            x_r=old.x_r + sigma * gap,
            x_r_dot=old.x_r_dot + sigma * gap_dot + d1 * gap,
            x_r_ddot=old.x_r_ddot + sigma * gap_ddot + 2.0 * d1 * gap_dot + d2 * gap)
