"""
Camera line detector (paper Sec. 4, eq 24): the line's points A and B, m_x, e3 and e1, e2.

For each of two image rows (A far, B near) the darkness below ``threshold`` of a few rows
around it is summed per column; the largest dark run is the line if its width is that of
the line on the floor (within ``width_tolerance``; an all-dark frame, a shadow or scattered
noise is not; a run cut by the image's edge may be narrower), and its darkness-weighted
centroid is the point, to a fraction of a pixel. Then, as in eq 24,

    e3 = arctan((x_A - x_B) / (y_A - y_B)).

Afresh, it takes in rows A and B the runs of the line's width most in line with the platform
(two branches of a crossing in view: the one it heads along), if the middle row agrees.
Once it has the line, the detector tracks it: in each row it takes the run of the line's
width nearest the column the line had there in the last frame (within a line's width), so
that a second line in view (a junction, the other branch of a crossing) is not taken for it;
and a row where it does not see the line (something wider than the line over that column: a
crossing line, a shadow band; or nothing: a gap of a dashed line) is held: its column is the
last one, moved as the rows that do see the line moved (the line goes straight through). A
frame needs one row that sees the line (an all-dark frame, a blank floor have none); a frame
without the line ends the track, and the next one starts afresh.

The midpoint column m_x is measured on the row half-way between A and B rather than averaged
from x_A and x_B: on a curved line the chord AB misses the line at the midpoint by the
sagitta (1.2 mm for the paper's 0.3 m circle and rows 2.7 cm either side), on the row it
does not. The camera calibration (omp_perception.camera.CameraParams) turns the midpoint
and the direction of AB into platform-frame terms: (e1, e2) is the vector from the line's
point nearest the platform centre to the centre, in the platform frame [m]. For a camera
centred on the platform this is eq 24's (c - m_x)(sin e3, cos e3) times metres per pixel, up
to a factor cos e3 that the paper drops (1 - 1.4e-3 at 3 deg); the exact form also holds
with a mount offset.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np
from omp_perception.camera import CameraParams


@dataclass(frozen=True)
class DetectorParams:
    rows: tuple[float, float]  # [1] rows of A and B as fractions of the height
    band: int  # [px] rows averaged either side
    threshold: int  # [grey]
    min_pixels: int  # [px]
    # [1] the line's run is within this factor of its expected width
    width_tolerance: float = math.inf
    lost_frames: int = 1  # [1] frames without the line before it is reported lost
    curvature_rows: int = 0  # [1] rows from A to B fitted for the line's curvature (0: none)

    @classmethod
    def from_params(cls, p: dict) -> 'DetectorParams':
        return cls(
            tuple(p['line_detector.rows']), p['line_detector.band'], p['line_detector.threshold'],
            p['line_detector.min_pixels'], p['line_detector.width_tolerance'],
            p['line_detector.lost_frames'], p['line_detector.curvature_rows'])


@dataclass(frozen=True)
class Detection:
    """One frame's result. When ``found`` is False the other fields are NaN."""

    found: bool
    A: tuple[float, float]  # [px] (column, row) of point A
    B: tuple[float, float]  # [px] (column, row) of point B
    m_x: float  # [px] midpoint column
    e1: float  # [m] platform-frame x of the error vector
    e2: float  # [m] platform-frame y of the error vector
    e3: float  # [rad] heading error theta - theta_r
    held: int = 0  # rows held at the tracked line's column (a crossing line covers them)
    kappa: float = math.nan  # [1/m] the line's curvature under the platform (NaN: not measured)
    fitted: int = 0  # [1] rows that saw the line, fitted for kappa


MIN_FILL = 0.8  # [1] the least share of dark pixels in a run of the line (noise: specks;
#                 a dash end across a row's band: part of it)

NOT_FOUND = Detection(
    False, (math.nan, math.nan), (math.nan, math.nan), math.nan, math.nan, math.nan, math.nan)


class LineDetector:
    """Eq 24 on mono8 frames of one camera, with the count of frames without the line."""

    def __init__(self, detector: DetectorParams, camera: CameraParams):
        self.params, self.camera = detector, camera
        h = camera.height
        self._columns_px = np.arange(camera.width)  # [px]
        self._threshold = np.full((h, camera.width), detector.threshold, dtype=np.uint8)
        self._rows = tuple(int(round(f * (h - 1))) for f in detector.rows)
        if self._rows[1] - self._rows[0] < 2:
            raise ValueError('line_detector.rows: row A must be at least 2 rows above row B')
        self._mid_row = 0.5 * (self._rows[0] + self._rows[1])
        width = camera.line_width / camera.metres_per_pixel  # [px] expected run width
        self._widths = (width / detector.width_tolerance, width * detector.width_tolerance)
        self._gate = width  # [px] how far from its last column a tracked line's run may be
        y_m = self._mid_row
        rows = [self._rows[0], self._rows[1]] + (
            [int(y_m)] if y_m.is_integer() else [int(y_m), int(y_m) + 1])
        n = detector.curvature_rows
        if n and n < 3:
            raise ValueError('line_detector.curvature_rows: a curvature needs 3 rows or more')
        spread = np.rint(np.linspace(self._rows[0], self._rows[1], n)).astype(int).tolist()
        self._measured_rows = tuple(rows + sorted(set(spread) - set(rows)))
        self._fit_rows = self._measured_rows if n else ()
        b = detector.band
        self._bands = (  # [px] each measured row's band: image rows lo to hi - 1
            np.array([max(0, r - b) for r in self._measured_rows]),
            np.array([min(h, r + b + 1) for r in self._measured_rows]))
        self._track: dict[int, float] | None = None  # row -> the line's last column [px]
        self.missing = 0  # frames in a row without the line
        self._last_stamp: int | None = None

    @property
    def lost(self) -> bool:
        """Return the detector's flag: the line missing for ``lost_frames`` frames in a row."""
        return self.missing >= self.params.lost_frames

    def track(self, image: np.ndarray, stamp: int | None = None) -> Detection:
        """
        Detect the line, counting the frames in a row without it (for ``lost``).

        A frame sent again with the stamp it had (a lockstep resend) is not counted twice.
        """
        d, self._track = self._detect(image, self._track)
        if stamp is None or stamp != self._last_stamp:
            self.missing = 0 if d.found else self.missing + 1
        self._last_stamp = stamp
        return d

    def detect(self, image: np.ndarray) -> Detection:
        """Find the line in a mono8 image of the camera's size, afresh (no track)."""
        return self._detect(image, None)[0]

    def _detect(self, image: np.ndarray, track: dict[int, float] | None):
        """Return the frame's Detection and the track it leaves (row -> column, or None)."""
        (y_A, y_B), y_m = self._rows, self._mid_row
        cols = self._columns(image, track)
        if cols is None:
            return NOT_FOUND, None
        held = sum(1 for c in cols.values() if c is None)
        fit = [(r, cols[r]) for r in self._fit_rows if cols[r] is not None]
        if held:  # where a crossing line covers a row: the last column, moved as the rest moved
            seen = {r: c for r, c in cols.items() if c is not None}
            shift = sum(c - track[r] for r, c in seen.items()) / len(seen)
            cols = {r: (track[r] + shift if c is None else c) for r, c in cols.items()}
        x_A, x_B = cols[y_A], cols[y_B]
        m_x = cols[int(y_m)] if y_m.is_integer() else 0.5 * (cols[int(y_m)] + cols[int(y_m) + 1])
        e3 = math.atan((x_A - x_B) / (y_A - y_B))  # eq 24
        # in platform-frame metres: the line through the midpoint along AB, and its point
        # nearest the centre
        ax, ay = self.camera.pixel_to_body(x_A, y_A)
        bx, by = self.camera.pixel_to_body(x_B, y_B)
        mx, my = self.camera.pixel_to_body(m_x, y_m)
        dx, dy = ax - bx, ay - by
        norm = math.hypot(dx, dy)
        dx, dy = dx / norm, dy / norm
        along = -(mx * dx + my * dy)
        foot_x, foot_y = mx + along * dx, my + along * dy
        kappa = self._curvature(fit, foot_x) if len(fit) >= 3 else math.nan
        return Detection(
            True, (x_A, float(y_A)), (x_B, float(y_B)), m_x, float(-foot_x), float(-foot_y), e3,
            held, kappa, len(fit) if math.isfinite(kappa) else 0), cols

    def _curvature(self, seen: list[tuple[int, float]], x0: float) -> float:
        """
        Return the curvature [1/m] at platform-frame x0 [m] of the line through the rows seen.

        A parabola y = p0 + p1 u + p2 u^2, u = x - x0, fitted by least squares to the rows'
        points on the floor (x ahead, y to the left), has at u = 0 the curvature
        2 p2 / (1 + p1^2)^(3/2); positive where the line bends left, as the path's does.
        """
        rows, cols = np.array(seen, dtype=float).T
        x, y = self.camera.pixel_to_body(cols, rows)
        u = x - x0
        powers = u[:, None] ** np.arange(5)  # u^0 .. u^4
        S = powers.sum(axis=0)
        normal = np.array([S[0:3], S[1:4], S[2:5]])  # the normal equations' matrix
        _, p1, p2 = np.linalg.solve(normal, powers[:, :3].T @ y)
        return float(2.0 * p2 / (1.0 + p1 * p1)**1.5)

    def _columns(self, image: np.ndarray, track) -> dict[int, float | None] | None:
        """
        Return the line's column in each measured row (None: held), or None without the line.

        Tracking: the run nearest the track's column; afresh: the largest run of the line's width.
        """
        runs_of = self._runs(image)
        if track is None:
            return self._fresh(runs_of)
        cols = {}
        for row, runs in runs_of.items():
            col, _ = self._nearest(runs, track[row])
            cols[row] = col  # None: held
        if all(c is None for c in cols.values()):
            return None  # every row covered: an all-dark floor, not a crossing
        return cols

    def _fresh(self, runs_of: dict) -> dict[int, float | None] | None:
        """
        Find the line afresh: two rows' runs of its width most in line with the platform.

        In each row the candidates are the runs of the line's width with at least half the
        darkness of the row's darkest run (a branch of a crossing, not a speck; none where a
        wider run is the darkest: noise, a dark floor). Of two rows, A and B if
        both have some (else a mid row and one of them), the pair of candidates closest to the
        platform's heading is the line, if every other row agrees: a run of its width within a
        line's width of the line through the pair, a wider run over it (held), or nothing of
        the line's width in that row (the gap of a dashed line). Two lines in
        view that cross under the camera give the branch the platform heads along.
        """
        candidates = {}
        for row, runs in runs_of.items():
            top = max((r[2] for r in runs), default=0.0)
            candidates[row] = [r[3] for r in runs if self._fits(r) and r[2] >= 0.5 * top]
        y_A, y_B = self._rows
        middle = [r for r in self._measured_rows if r not in (y_A, y_B)]
        for r1, r2 in ((y_A, y_B), *((m, y_B) for m in middle), *((y_A, m) for m in middle)):
            pairs = [(a, b) for a in candidates[r1] for b in candidates[r2]]
            if not pairs:
                continue
            c1, c2 = min(pairs, key=lambda p: abs(p[0] - p[1]))
            cols = {r1: c1, r2: c2}
            for row in self._measured_rows:
                if row not in cols:
                    expected = c2 + (c1 - c2) * (row - r2) / (r1 - r2)
                    col, kind = self._nearest(runs_of[row], expected)
                    if kind == 'elsewhere':
                        return None  # the rows do not agree: no line
                    cols[row] = expected if col is None else col  # covered, or a dash's gap
            return cols
        return None

    def _runs(self, image: np.ndarray) -> dict[int, list[tuple[int, int, float, float, float]]]:
        """
        Return the dark runs of each measured row's band, by row.

        Each is (start, end, weight, centroid column, fill): columns [px], its summed darkness,
        and the share of its pixels that are dark. Every band at once: its column sums, then
        running sums along each band for its runs.
        """
        w = image.shape[1]
        darkness = cv2.subtract(self._threshold, image)  # saturates at 0
        # per pixel its darkness and whether it is dark (0 or 1)
        both = cv2.merge([darkness, cv2.compare(darkness, 0, cv2.CMP_GT) // 255])
        lo, hi = self._bands
        sums = np.concatenate([cv2.reduce(both[a:b], 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S)
                               for a, b in zip(lo, hi)])  # (rows, w, 2)
        profile, count = sums[:, :, 0], sums[:, :, 1]
        dark = np.zeros((len(lo), w + 2), dtype=np.int8)
        dark[:, 1:-1] = profile > 0
        step = np.diff(dark, axis=1)
        row_of, starts = np.nonzero(step == 1)
        _, ends = np.nonzero(step == -1)  # in the same order as the starts
        along = np.zeros((3, len(lo), w + 1))
        np.cumsum(np.stack([profile, profile * self._columns_px, count]), axis=2,
                  out=along[:, :, 1:])
        weight, moment, pixels = along[:, row_of, ends] - along[:, row_of, starts]
        fill = pixels / ((ends - starts) * (hi - lo)[row_of])
        enough = count.sum(axis=1) >= self.params.min_pixels
        runs = {row: [] for row in self._measured_rows}
        for k, i in enumerate(row_of.tolist()):
            if enough[i]:
                runs[self._measured_rows[i]].append((
                    int(starts[k]), int(ends[k]), float(weight[k]),
                    float(moment[k] / weight[k]), float(fill[k])))
        return runs

    def _fits(self, run) -> bool:
        """
        Whether a run is the line's: its width, and solid (not the specks of noise).

        A run the image's edge cuts may be narrower.
        """
        start, end = run[0], run[1]
        lo, hi = self._widths
        cut = start == 0 or end == self.camera.width
        return (end - start) <= hi and ((end - start) >= lo or cut) and run[4] >= MIN_FILL

    def _nearest(self, runs, last: float) -> tuple[float | None, str]:
        """
        Return the line in a row, tracked from its last column ``last`` [px].

        (column, 'seen') for the run of the line's width nearest it (within a line's width);
        else (None, 'covered'): a wider run over it (a crossing line, a shadow band);
        (None, 'elsewhere'): a run of the line's width, but not there (another line); or
        (None, 'gap'): nothing of the line's width in the row (a dashed line's gap, its end).
        """
        fitting = [r for r in runs if self._fits(r)]
        if fitting:
            run = min(fitting, key=lambda r: abs(r[3] - last))
            if abs(run[3] - last) <= self._gate:
                return run[3], 'seen'
        if any(r[0] <= last < r[1] and not self._fits(r) for r in runs):
            return None, 'covered'
        return None, 'elsewhere' if fitting else 'gap'
