"""
Reference paths by arc length, and the reference generator that moves along them.

Every path is a smooth plane curve c(u) with its first three derivatives in closed form. An
arc-length table (built once, on a fine grid of u) turns arc length s [m] into u, and the
derivatives give, at any s,

    position (x, y) [m], tangent heading psi [rad], curvature kappa [1/m], d kappa / ds [1/m^2].

Closed paths wrap s modulo their length; open ones clamp it to [0, length]. ``closest`` finds
the arc length of the point nearest a position (a table search refined by Newton steps).

The platform's reference heading is the tangent (docs/paper.md: the body moves along its own x
axis), so a ``ReferenceGenerator`` moving at speed v_R gives (Sec. 3)

    x_r   = [x, y, psi]
    x_r'  = v_R [cos psi, sin psi, kappa]
    x_r'' = v_R^2 [-kappa sin psi, kappa cos psi, d kappa / ds].
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import bisect
from dataclasses import dataclass
import math
from typing import Callable, NamedTuple, Sequence

import numpy as np
from omp_control.errors import ConfigError
from omp_control.validation import choice, finite_number, positive, vector

_TABLE_POINTS = 20001  # samples of the arc-length table per path
_NEWTON_STEPS = 8  # refinement steps of ``closest``
_POINTS_KEPT = 4  # points sample_at remembers


@dataclass(frozen=True)
class PathSample:
    """Path geometry at one or many arc lengths (arrays of the shape of s)."""

    s: np.ndarray  # [m] arc length (wrapped or clamped)
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    heading: np.ndarray  # [rad] tangent direction psi, in (-pi, pi]
    curvature: np.ndarray  # [1/m] kappa, positive when turning left
    dcurvature: np.ndarray  # [1/m^2] d kappa / d s


class PathPoint(NamedTuple):
    """Path geometry at one arc length, as floats (PathSample's fields)."""

    s: float  # [m] arc length (wrapped or clamped)
    x: float  # [m]
    y: float  # [m]
    heading: float  # [rad] tangent direction psi, in (-pi, pi]
    curvature: float  # [1/m] kappa, positive when turning left
    dcurvature: float  # [1/m^2] d kappa / d s


class ReferencePath(ABC):
    """
    A reference path.

    A smooth parametric curve c(u), u in [0, u_end], with an arc-length parameterisation.
    """

    closed: bool
    #: whether _curve of many u is that of each u alone, to the last bit (no matrix product)
    elementwise = True

    def __init__(self, u_end: float):
        self._u_end = float(u_end)
        u = np.linspace(0.0, self._u_end, _TABLE_POINTS)
        speed = np.hypot(*self._curve(u)[1])
        # cumulative arc length by the trapezoid rule; O(h^2) accurate on this grid
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
        self._u_table, self._s_table, self._du_ds_table = u, s, 1.0 / speed
        self._xy_table = self._curve(u)[0]
        self.length = float(s[-1])  # [m]
        # the tables as lists, for sample_at on floats
        self._s_list, self._u_list = s.tolist(), u.tolist()
        self._du_ds_list = self._du_ds_table.tolist()
        self._points: dict[float, PathPoint] = {}  # sample_at's last points, by arc length
        # closest_along's last trajectory (its key: closest_along's) and the arc lengths found
        self._along: tuple[tuple, np.ndarray] | None = None

    @abstractmethod
    def _curve(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """c(u) and its first three derivatives in u, each of shape (2, *u.shape)."""

    def _u_of_s(self, s: np.ndarray) -> np.ndarray:
        """
        Inverse of the arc-length table.

        Cubic Hermite in s with du/ds = 1/|c'(u)| at the nodes.
        """
        S, U, D = self._s_table, self._u_table, self._du_ds_table
        # np.clip's bounds on the index as two ufuncs: the same, without its dispatch
        j = np.minimum(np.maximum(np.searchsorted(S, s, side='right') - 1, 0), len(S) - 2)
        h = S[j + 1] - S[j]
        t = (s - S[j]) / h
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * U[j] + (t3 - 2 * t2 + t) * h * D[j]
                + (-2 * t3 + 3 * t2) * U[j + 1] + (t3 - t2) * h * D[j + 1])

    def normalize(self, s):
        """Arc length wrapped into [0, length) for a closed path, clamped to [0, length] else."""
        s = np.asarray(s, dtype=float)
        return np.mod(s, self.length) if self.closed else np.clip(s, 0.0, self.length)

    def sample(self, s) -> PathSample:
        """Position, heading, curvature and its derivative at arc length(s) s [m]."""
        s = self.normalize(s)
        return PathSample(s, *self._geometry(*self._curve(self._u_of_s(s))))

    def sample_at(self, s: float) -> PathPoint:
        """
        Return ``sample`` at one arc length s [m], as floats (the same bits).

        On floats but for the curve, and the last few arc lengths' points remembered: a
        control period asks a few times for the same one.
        """
        # normalize on a float: % and min/max round and treat NaN, inf and -0.0 as np.mod
        # and np.clip do
        s = float(s)
        s = s % self.length if self.closed else min(max(s, 0.0), self.length)
        if s == 0.0:  # 0.0 and -0.0 are one key, and their headings' signs may differ
            return self._point(s)
        point = self._points.get(s)
        if point is None:
            if len(self._points) >= _POINTS_KEPT:
                self._points.clear()
            point = self._points[s] = self._point(s)
        return point

    def _point(self, s: float) -> PathPoint:
        """Return the path's point at a normalized arc length s [m] (``sample_at``)."""
        # _u_of_s on floats: the table's interval by bisection, the same Hermite cubic
        S, U, D = self._s_list, self._u_list, self._du_ds_list
        j = min(max(bisect.bisect_right(S, s) - 1, 0), len(S) - 2)
        h = S[j + 1] - S[j]
        t = (s - S[j]) / h
        t2, t3 = t * t, t * t * t
        u = ((2 * t3 - 3 * t2 + 1) * U[j] + (t3 - 2 * t2 + t) * h * D[j]
             + (-2 * t3 + 3 * t2) * U[j + 1] + (t3 - t2) * h * D[j + 1])
        # the curve's derivatives as floats: the geometry's products and sums on them
        c, c1, c2, c3 = (d.tolist() for d in self._curve(np.float64(u)))
        return PathPoint(s, *map(float, self._geometry(c, c1, c2, c3)))

    @staticmethod
    def _geometry(c, c1, c2, c3) -> tuple:
        """
        Return x, y, psi, kappa and d kappa / ds from c(u) and its first three derivatives.

        Each of the derivatives a pair (x, y) of arrays or of floats.
        """
        speed = np.hypot(c1[0], c1[1])
        cross12 = c1[0] * c2[1] - c1[1] * c2[0]
        cross13 = c1[0] * c3[1] - c1[1] * c3[0]
        dot12 = c1[0] * c2[0] + c1[1] * c2[1]
        kappa = cross12 / speed**3
        dkappa_du = cross13 / speed**3 - 3.0 * cross12 * dot12 / speed**5
        return c[0], c[1], np.arctan2(c1[1], c1[0]), kappa, dkappa_du / speed

    def closest(self, x: float, y: float, near: float | None = None,
                reach: float = 0.05) -> float:
        """
        Arc length [m] of the point of the path nearest (x, y) [m].

        With ``near`` [m], of the points within ``reach`` [m] of arc of it (the branch a
        platform is on where the path crosses itself): only the table's points in that window
        are searched (``_window``), the nearest of them the first of a tie, as over the whole
        table with the others out of reach.
        """
        p = np.array([x, y], dtype=float)
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            raise ValueError(f'closest: position must be finite, got {(x, y)}')
        if near is None:
            k = int(np.argmin(np.sum((self._xy_table - p[:, None]) ** 2, axis=0)))
        else:
            k = self._nearest_in_reach(p, near, reach)
        return float(self._refine(p[None, :], np.array([k]))[0])

    def _nearest_in_reach(self, p: np.ndarray, near: float, reach: float) -> int:
        """Return the table index of the point nearest p [m] of those within reach of near."""
        window = self._window(near, reach)
        gap = np.abs(self._s_table[window] - near)
        if self.closed:
            gap = np.minimum(gap, self.length - gap)
        # |table point - p|^2 as the sum over x and y of the squares, a row at a time
        dx, dy = self._xy_table[0][window] - p[0], self._xy_table[1][window] - p[1]
        d2 = np.where(gap <= reach, dx * dx + dy * dy, np.inf)
        j = int(np.argmin(d2)) if d2.size else 0
        if not (d2.size and d2[j] < np.inf):
            return 0  # none in reach: the table's first, as the argmin of nothing but inf
        return window.start + j if isinstance(window, slice) else int(window[j])

    def _refine(self, p: np.ndarray, k: np.ndarray) -> np.ndarray:
        """
        Return the arc lengths [m] of the points nearest p (n, 2) [m] from table indices k (n).

        Newton steps on g(u) = c'(u) . (c(u) - p), the derivative of |c - p|^2 / 2, from each
        table point, each kept between the table's points either side; a point's steps stop
        where g' <= 0. A step depends on u alone, so once a point's u repeats (a fixed point,
        or two values in turn) the steps left are known without taking them.
        """
        U = self._u_table
        u = U[k]
        lo, hi = U[np.maximum(k - 1, 0)], U[np.minimum(k + 1, _TABLE_POINTS - 1)]
        earlier = np.full(u.shape, np.nan)  # u two steps ago
        going = np.arange(u.size)  # the points still stepping
        for step in range(_NEWTON_STEPS):
            if not going.size:
                break
            c, c1, c2 = self._curve_at(u[going])
            dx, dy = c[0] - p[going, 0], c[1] - p[going, 1]
            g = c1[0] * dx + c1[1] * dy
            dg = (c1[0] * c1[0] + c1[1] * c1[1]) + (c2[0] * dx + c2[1] * dy)
            on = ~(dg <= 0.0)  # NaN steps on, as a NaN fails the test of a stop
            going, g, dg = going[on], g[on], dg[on]
            before = u[going]
            new = np.minimum(np.maximum(before - g / dg, lo[going]), hi[going])
            fixed, turn = new == before, new == earlier[going]
            parity = (_NEWTON_STEPS - 1 - step) % 2 == 0  # two values in turn: the last's
            u[going] = np.where(turn & ~fixed & ~parity, before, new)
            earlier[going] = before
            going = going[~(fixed | turn)]
        return np.interp(u, U, self._s_table)

    def _curve_at(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return c(u) and its first two derivatives at each u (n,), as at that u alone."""
        if self.elementwise:
            return self._curve(u)[:3]
        each = [self._curve(np.array(v)) for v in u]
        return tuple(np.stack([d[i] for d in each], axis=1) for i in range(3))

    def _window(self, near: float, reach: float) -> slice | np.ndarray:
        """
        Return indices (ascending) of the table that hold every point within ``reach`` [m] of s.

        Of arc from ``near`` [m]; on a closed path the shorter way round, that is near it or
        near its images a length away. Found by bisection, two points' margin either side (the
        bisection's bounds and the caller's check of each point round alike); a few more than
        in reach, which the caller leaves out. A slice where they are one range.
        """
        # np.searchsorted's left side on the table's list (where NaN orders otherwise, every
        # gap is NaN and the caller finds none in reach wherever the window is)
        S, n = self._s_list, _TABLE_POINTS
        lo, hi = float(near - reach), float(near + reach)  # [m] floats compare faster
        a, b = bisect.bisect_left(S, lo), bisect.bisect_left(S, hi)
        if not self.closed or 4 <= a and b <= n - 4:  # no image of near a length away in reach
            return slice(max(a - 2, 0), max(min(b + 2, n), a - 2, 0))
        if not 0.0 <= near <= self.length:  # every point may then be the shorter way round
            spans = [(0.0, self.length)]
        else:
            spans = [(near - reach, near + reach),
                     (near - self.length - reach, near - self.length + reach),
                     (near + self.length - reach, near + self.length + reach)]
        ranges = []
        for a, b in sorted((bisect.bisect_left(S, a), bisect.bisect_left(S, b)) for a, b in spans):
            a, b = max(a - 2, 0), min(b + 2, n)
            if a >= b:
                continue
            if ranges and a <= ranges[-1][1]:  # overlapping: one range
                ranges[-1][1] = max(ranges[-1][1], b)
            else:
                ranges.append([a, b])
        return np.concatenate([np.arange(a, b) for a, b in ranges] or [np.arange(0)])


#: points whose table indices closest_along guesses at once, then checks
_CHAIN = 256


def closest_along(path: ReferencePath, x, y, theta=None, reach: float = 0.05) -> np.ndarray:
    """
    Return the arc lengths [m] of the nearest points of a path to a trajectory x, y [m].

    Each within ``reach`` [m] of arc of the one before, so that through a crossing they stay
    on the branch the trajectory is on; the first, given the headings ``theta`` [rad], near
    the one of the points within a centimetre as near as the nearest that the path heads most
    as the first heading (started on a crossing: the branch it heads along). A row that is no
    position (NaN: a gap in a record) has none. The same as ``closest`` point after point
    (to the last bit), in chunks: each point's table index found from the table point of the
    one before, the Newton steps of the chunk at once, then each index checked against the
    arc length found for the point before; from the first that differs, the chunk again.
    The path remembers the last trajectory's: a run's true errors, its summary and its figure
    ask for the same.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    key = (x.shape, x.tobytes(), y.shape, y.tobytes(), reach,
           None if theta is None else np.asarray(theta, dtype=float).tobytes())
    if path._along is not None and path._along[0] == key:
        return path._along[1].copy()
    near = None
    if theta is not None and len(x):
        grid = path.sample(np.linspace(0.0, path.length, 4000))
        d = np.hypot(grid.x - x[0], grid.y - y[0])  # [m]
        along = np.where(d <= d.min() + 0.01, np.cos(grid.heading - theta[0]), -np.inf)
        near = float(grid.s[int(np.argmax(along))])
    s = np.full(x.shape, np.nan)
    rows = np.flatnonzero(np.isfinite(x) & np.isfinite(y))  # a gap in the record: none there
    p = np.stack([x[rows], y[rows]], axis=1)
    found, i = np.empty(rows.size), 0
    while i < rows.size:
        if near is None:  # the first point: anywhere on the path
            near = found[i] = path.closest(*p[i])
            i += 1
            continue
        chunk = p[i:i + _CHAIN]
        k, guess = np.empty(len(chunk), dtype=int), near
        for j, q in enumerate(chunk):
            k[j] = path._nearest_in_reach(q, guess, reach)
            guess = path._s_table[k[j]]
        tried = path._refine(chunk, k)
        nears = np.concatenate([[near], tried[:-1]])
        good = next((j for j, q in enumerate(chunk)
                     if path._nearest_in_reach(q, nears[j], reach) != k[j]), len(chunk))
        found[i:i + good] = tried[:good]
        i += good
        if good < len(chunk):  # the index of point i from the exact arc length before it
            found[i] = path._refine(chunk[good:good + 1], np.array(
                [path._nearest_in_reach(chunk[good], nears[good], reach)]))[0]
            i += 1
        near = found[i - 1]
    s[rows] = found
    path._along = (key, s.copy())
    return s


class Circle(ReferencePath):
    """The paper's path (Sec. 6): radius R [m] about a centre, travelled ccw or cw."""

    closed = True

    def __init__(self, radius: float = 0.3, center: Sequence[float] = (0.0, 0.0),
                 direction: str = 'ccw', start_angle: float = 0.0):
        positive('radius', radius)
        choice('direction', direction, ('ccw', 'cw'))
        self.radius, self.center = float(radius), np.array(vector('center', center, 2))
        self._sign = 1.0 if direction == 'ccw' else -1.0
        self._phi0 = finite_number('start_angle', start_angle)  # [rad] polar angle of s = 0
        super().__init__(2.0 * math.pi * self.radius)

    def _curve(self, u):
        R, k = self.radius, self._sign / self.radius  # unit speed: u is arc length
        phi = self._phi0 + k * u
        c, s = np.cos(phi), np.sin(phi)
        return (
            np.array([self.center[0] + R * c, self.center[1] + R * s]),
            np.array([-R * k * s, R * k * c]),
            np.array([-R * k**2 * c, -R * k**2 * s]),
            np.array([R * k**3 * s, -R * k**3 * c]),
        )


class Line(ReferencePath):
    """A straight segment from ``start`` to ``end`` [m]."""

    closed = False

    def __init__(self, start: Sequence[float] = (0.0, 0.0), end: Sequence[float] = (1.0, 0.0)):
        self.start, end = np.array(vector('start', start, 2)), np.array(vector('end', end, 2))
        length = float(np.hypot(*(end - self.start)))
        if length <= 0.0:
            raise ConfigError('end', 'must differ from start')
        self._dir = (end - self.start) / length
        super().__init__(length)

    def _curve(self, u):
        zero = np.zeros((2,) + np.shape(u))
        return (
            _col(self.start, u) + _col(self._dir, u) * u,
            _col(self._dir, u) * np.ones_like(u),
            zero,
            zero,
        )


class Sinusoid(ReferencePath):
    """y = amplitude * sin(2 pi x / wavelength) for x in [0, length], rotated and shifted."""

    closed = False
    elementwise = False  # the rotation a matrix product, rounded by the shape of u

    def __init__(self, amplitude: float = 0.1, wavelength: float = 1.0, length: float = 2.0,
                 origin: Sequence[float] = (0.0, 0.0), heading: float = 0.0):
        positive('amplitude', amplitude)
        positive('wavelength', wavelength)
        positive('length', length)
        self.amplitude, self._k = float(amplitude), 2.0 * math.pi / float(wavelength)
        self.origin = np.array(vector('origin', origin, 2))
        heading = finite_number('heading', heading)
        self._rot = np.array(
            [[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
        super().__init__(float(length))

    def _curve(self, u):
        A, k = self.amplitude, self._k
        one, zero = np.ones_like(u), np.zeros_like(u)
        local = (
            np.array([u, A * np.sin(k * u)]),
            np.array([one, A * k * np.cos(k * u)]),
            np.array([zero, -A * k**2 * np.sin(k * u)]),
            np.array([zero, -A * k**3 * np.cos(k * u)]),
        )
        rotated = tuple(np.tensordot(self._rot, d, axes=1) for d in local)
        return (rotated[0] + _col(self.origin, u),) + rotated[1:]


class FigureEight(ReferencePath):
    """Lemniscate of Gerono: (a sin u, a sin u cos u) about a centre; ``size`` a [m]."""

    closed = True

    def __init__(self, size: float = 0.5, center: Sequence[float] = (0.0, 0.0)):
        positive('size', size)
        self.size, self.center = float(size), np.array(vector('center', center, 2))
        super().__init__(2.0 * math.pi)

    def _curve(self, u):
        a = self.size
        s1, c1, s2, c2 = np.sin(u), np.cos(u), np.sin(2 * u), np.cos(2 * u)
        return (
            np.array([self.center[0] + a * s1, self.center[1] + 0.5 * a * s2]),
            np.array([a * c1, a * c2]),
            np.array([-a * s1, -2 * a * s2]),
            np.array([-a * c1, -4 * a * c2]),
        )


class Waypoints(ReferencePath):
    """
    A cubic spline through way-points [m], by chord length; periodic if ``closed``.

    ``points`` is a list of [x, y] pairs or a flat list x0, y0, x1, y1, ... (as a ROS
    parameter holds it).

    An open spline is natural (zero second derivative at both ends); a closed one joins its
    last way-point back to the first with continuous curvature.
    """

    def __init__(self, points: Sequence[Sequence[float]], closed: bool = False):
        try:
            P = np.array(points, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError('points', 'must be a list of [x, y] pairs') from None
        if P.ndim == 1 and len(P) % 2 == 0:
            P = P.reshape(-1, 2)
        if P.ndim != 2 or P.shape[1] != 2 or len(P) < (3 if closed else 2):
            raise ConfigError('points', f'must be at least {3 if closed else 2} [x, y] pairs')
        if not np.all(np.isfinite(P)):
            raise ConfigError('points', 'must be finite (no NaN or inf)')
        if not isinstance(closed, bool):
            raise ConfigError('closed', f'must be true or false, got {closed!r}')
        self.closed = closed
        if closed and np.allclose(P[0], P[-1]):
            P = P[:-1]
        knots = np.vstack([P, P[:1]]) if closed else P
        h = np.hypot(*np.diff(knots, axis=0).T)
        if np.any(h <= 1e-9):
            raise ConfigError('points', 'consecutive way-points must differ')
        self._knots, self._h = knots, h
        self._t = np.concatenate([[0.0], np.cumsum(h)])
        self._M = _spline_second_derivatives(knots, h, closed)
        super().__init__(self._t[-1])

    def _curve(self, u):
        u = np.asarray(u, dtype=float)
        i = np.minimum(np.maximum(np.searchsorted(self._t, u, side='right') - 1, 0),
                       len(self._h) - 1)
        h, M0, M1 = self._h[i], self._M[i].T, self._M[i + 1].T
        P0, P1 = self._knots[i].T, self._knots[i + 1].T
        a = u - self._t[i]  # distance into the segment
        b = h - a
        # powers as products: numpy's power of an array may round apart from that of one value
        # (its vectorised loops), and elementwise promises each u's curve as alone
        a2, b2 = a * a, b * b
        pos = (M0 * (b2 * b) / (6 * h) + M1 * (a2 * a) / (6 * h)
               + (P0 / h - M0 * h / 6) * b + (P1 / h - M1 * h / 6) * a)
        d1 = -M0 * b2 / (2 * h) + M1 * a2 / (2 * h) + (P1 - P0) / h - (M1 - M0) * h / 6
        d2 = M0 * b / h + M1 * a / h
        d3 = (M1 - M0) / h
        return pos, d1, d2, d3


def _spline_second_derivatives(knots: np.ndarray, h: np.ndarray, closed: bool) -> np.ndarray:
    """Return M_i, the second derivatives at the knots of a natural or periodic cubic spline."""
    n = len(knots)  # closed: knots[-1] == knots[0]
    slope = np.diff(knots, axis=0) / h[:, None]
    if closed:
        m = n - 1  # unknowns M_0..M_{m-1}, M_m = M_0
        T, rhs = np.zeros((m, m)), np.zeros((m, 2))
        for i in range(m):
            prev = (i - 1) % m
            T[i, prev] += h[prev] / 6
            T[i, i] += (h[prev] + h[i]) / 3
            T[i, (i + 1) % m] += h[i] / 6
            rhs[i] = slope[i] - slope[prev]
        M = np.linalg.solve(T, rhs)
        return np.vstack([M, M[:1]])
    M = np.zeros((n, 2))
    if n > 2:
        T, rhs = np.zeros((n - 2, n - 2)), np.zeros((n - 2, 2))
        for j, i in enumerate(range(1, n - 1)):
            if j > 0:
                T[j, j - 1] = h[i - 1] / 6
            T[j, j] = (h[i - 1] + h[i]) / 3
            if j < n - 3:
                T[j, j + 1] = h[i] / 6
            rhs[j] = slope[i] - slope[i - 1]
        M[1:-1] = np.linalg.solve(T, rhs)
    return M


# --- reference generator -----------------------------------------------------------------


@dataclass(frozen=True)
class Reference:
    """x_r, x_r', x_r'' for the controller; each of shape (..., 3) in (x, y, theta) order."""

    x_r: np.ndarray  # [m, m, rad]; heading unwrapped along a time series
    x_r_dot: np.ndarray  # [m/s, m/s, rad/s]
    x_r_ddot: np.ndarray  # [m/s^2, m/s^2, rad/s^2]


class ReferenceGenerator:
    """
    Moves along ``path`` at constant speed v_R [m/s] from arc length s0 [m] at t = 0.

    On an open path the reference stops at the end (x_r' = x_r'' = 0 from then on).
    """

    def __init__(self, path: ReferencePath, v_R: float, s0: float = 0.0):
        positive('v_R', v_R)
        self.path, self.v_R, self.s0 = path, float(v_R), finite_number('s0', s0)

    def at(self, t) -> Reference:
        """
        Return the reference at time(s) t [s].

        For an array of times the heading is unwrapped.
        """
        t = np.asarray(t, dtype=float)
        s = self.s0 + self.v_R * t
        moving = (
            np.ones_like(s)
            if self.path.closed
            else ((s >= 0.0) & (s < self.path.length)).astype(float)
        )
        g = self.path.sample(s)
        v, v2 = self.v_R * moving, self.v_R**2 * moving
        heading = np.unwrap(g.heading) if g.heading.ndim else g.heading
        cos, sin = np.cos(heading), np.sin(heading)
        return Reference(
            x_r=np.stack([g.x, g.y, heading], -1),
            x_r_dot=np.stack([v * cos, v * sin, v * g.curvature], -1),
            x_r_ddot=np.stack(
                [-v2 * g.curvature * sin, v2 * g.curvature * cos, v2 * g.dcurvature], -1),
        )


# --- construction from configuration -----------------------------------------------------

PATH_TYPES: dict[str, Callable[..., ReferencePath]] = {
    'circle': Circle,
    'line': Line,
    'sinusoid': Sinusoid,
    'figure_eight': FigureEight,
    'waypoints': Waypoints,
}


def _col(v: np.ndarray, u) -> np.ndarray:
    """Return a 2-vector shaped to broadcast against curve arrays of shape (2, *u.shape)."""
    return v.reshape((2,) + (1,) * np.ndim(u))
