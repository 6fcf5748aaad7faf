"""
The line detector bit for bit as its plain reference: rendered frames of every kind of camera.

``Reference`` is the detector's algorithm as first written (per-frame numpy arrays, a
Python function per test of a run), kept here only; the detector computes the same with its
per-camera constants and the runs of all the bands at once. Every frame of each sequence,
tracked and afresh, must give the same Detection (each float the same bits), the same track
(columns, edges) and the same count of frames without the line.
"""

import dataclasses
import math

import cv2
from helpers import EXPERIMENT, PAPER
import numpy as np
from omp_control.config import config_from_parameters, load_config
from omp_control.paths import Circle, FigureEight, Line, Sinusoid
from omp_perception.camera import CameraParams
from omp_perception.line_detector import (
    _edges, _moved, _symmetric, Detection, DetectorParams, LineDetector, MERGED, MIN_FILL,
    NOT_FOUND, SETTLE, SPREAD, WIDENING)
from omp_perception.noise import seed_for
from omp_sim.sensors import CameraModel, Scene, TrackFeatures
import pytest


def _reference_beside(run, edges, sums) -> float | None:
    """
    Return the line's column [px] in a run that grew on one side, or None.

    The centroid of the line's width of the run from the edge that grew less (to a fraction
    of a pixel, as a whole run's), with the skew of the line's own centroid; None where that
    is more than half a line's width from where the line was.
    """
    start, end, centroid = edges[:3]
    width = int(round(end - start))
    a = run[0] if start - run[0] <= run[1] - end else run[1] - width
    a = min(max(a, 0), sums.shape[1] - 1 - width)  # within the image
    weight, moment = sums[:, a + width] - sums[:, a]
    if weight <= 0:
        return None
    col = float(moment / weight) + centroid - 0.5 * (start + end - 1)
    return col if abs(col - centroid) <= 0.5 * width else None


class Reference(LineDetector):
    """The detector as first written: the same algorithm, computed plainly frame by frame."""

    def __init__(self, detector: DetectorParams, camera: CameraParams):
        super().__init__(detector, camera)
        self._columns_px = np.arange(self.floor.width)  # [px]
        self._band_rows = np.arange(self.floor.height)[self._band_rows]

    def _detect(self, image: np.ndarray, track: tuple[dict, dict] | None):
        """Return the frame's Detection and the track it leaves (columns and edges, or None)."""
        (y_A, y_B), y_m = self._rows, self._mid_row
        if self._grid is not None:
            image = self._grid.rectify(image)
        found = self._columns(image, track)
        if found is None:
            return NOT_FOUND, None
        cols, edges = found
        held = sum(1 for c in cols.values() if c is None)
        fit = [(r, cols[r]) for r in self._fit_rows if cols[r] is not None]
        if held:  # where a crossing line covers a row: the last column, moved as the rest moved
            last = track[0]
            seen = {r: c for r, c in cols.items() if c is not None}
            shift = sum(c - last[r] for r, c in seen.items()) / len(seen) if seen else 0.0
            cols = {r: (last[r] + shift if c is None else c) for r, c in cols.items()}
        x_A, x_B = cols[y_A], cols[y_B]
        m_x = cols[int(y_m)] if y_m.is_integer() else 0.5 * (cols[int(y_m)] + cols[int(y_m) + 1])
        e3 = math.atan((x_A - x_B) / (y_A - y_B))  # eq 24
        # in platform-frame metres: the line through the midpoint along AB, and its point
        # nearest the centre
        ax, ay = self.floor.pixel_to_body(x_A, y_A)
        bx, by = self.floor.pixel_to_body(x_B, y_B)
        mx, my = self.floor.pixel_to_body(m_x, y_m)
        dx, dy = ax - bx, ay - by
        norm = math.hypot(dx, dy)
        dx, dy = dx / norm, dy / norm
        along = -(mx * dx + my * dy)
        foot_x, foot_y = mx + along * dx, my + along * dy
        x0 = min(max(foot_x, min(ax, bx)), max(ax, bx))  # [m] within the rows fitted
        kappa = self._curvature(fit, x0) if len(fit) >= 3 else math.nan
        return Detection(
            True, (x_A, float(y_A)), (x_B, float(y_B)), m_x, float(-foot_x), float(-foot_y), e3,
            held, kappa, len(fit) if math.isfinite(kappa) else 0), (cols, edges)

    def _curvature(self, seen: list[tuple[int, float]], x0: float) -> float:
        """
        Return the curvature [1/m] at platform-frame x0 [m] of the line through the rows seen.

        A parabola y = p0 + p1 u + p2 u^2, u = x - x0, fitted by least squares to the rows'
        points on the floor (x ahead, y to the left), has at u = 0 the curvature
        2 p2 / (1 + p1^2)^(3/2); positive where the line bends left, as the path's does.
        """
        rows, cols = np.array(seen, dtype=float).T
        x, y = self.floor.pixel_to_body(cols, rows)
        u = x - x0
        powers = u[:, None] ** np.arange(5)  # u^0 .. u^4
        S = powers.sum(axis=0)
        normal = np.array([S[0:3], S[1:4], S[2:5]])  # the normal equations' matrix
        _, p1, p2 = np.linalg.solve(normal, powers[:, :3].T @ y)
        return float(2.0 * p2 / (1.0 + p1 * p1)**1.5)

    def _columns(self, image: np.ndarray, track):
        """
        Return the line in each measured row, or None without the line.

        That is (columns, edges): by row, the line's column [px] (None: held) and its edges
        (``_edges``; None: not yet seen). Tracking: the run nearest the track's column;
        afresh: runs of the line's width most in line with the platform.
        """
        runs_of, sums = self._runs(image)
        if track is None:
            return self._fresh(runs_of)
        last, last_edges = track
        found = {row: self._nearest(runs, last[row], last_edges[row], sums[row])
                 for row, runs in runs_of.items()}
        cols = {row: f[0] for row, f in found.items()}
        others = {row: f[3] for row, f in found.items() if f[3] is not None}
        # a merged row whose run could also be a wider tape askew: the column nearer the curve
        # through the rows that see the line (3 or more)
        clear = [(row, c) for row, c in cols.items() if found[row][1] in ('seen', 'wider')]
        if others and len(clear) >= 3:
            rows, columns = np.array(clear, dtype=float).T
            curve = np.polynomial.Polynomial.fit(rows, columns, 2)
            for row, other in others.items():
                if abs(other - curve(row)) < abs(cols[row] - curve(row)):
                    cols[row] = other
        if all(c is None for c in cols.values()) and not all(
                any(r[0] <= last[row] < r[1] and r[5] <= MERGED * self._width for r in runs)
                for row, runs in runs_of.items()):
            return None  # every row covered, not all by a line merged: no line (all dark)
        return cols, {row: f[2] for row, f in found.items()}

    def _fresh(self, runs_of: dict) -> tuple[dict, dict] | None:
        """
        Find the line afresh: two rows' runs of its width most in line with the platform.

        In each row the candidates are the runs of the line's width with at least half the
        darkness of the row's darkest run (a branch of a crossing, not a speck; none where a
        wider run is the darkest: noise, a dark floor). Of two rows, A and B if
        both have some (else the two furthest apart that have: a dash's end, a line cut by
        the image's edge), the pair of candidates closest to the
        platform's heading is the line, if every other row agrees: a run of its width within a
        line's width of the line through the pair, a wider run over it (held), or nothing of
        the line's width in that row (the gap of a dashed line). Two lines in
        view that cross under the camera give the branch the platform heads along.
        """
        candidates = {}
        for row, runs in runs_of.items():
            top = max((r[2] for r in runs), default=0.0)
            candidates[row] = [r for r in runs if self._fits(r) and r[2] >= 0.5 * top]
        for r1, r2 in self._pairs:
            pairs = [(a, b) for a in candidates[r1] for b in candidates[r2]]
            if not pairs:
                continue
            a, b = min(pairs, key=lambda p: abs(p[0][3] - p[1][3]))
            c1, c2 = a[3], b[3]
            cols, edges = {r1: c1, r2: c2}, {r1: _edges(a), r2: _edges(b)}
            for row in self._measured_rows:
                if row not in cols:
                    expected = c2 + (c1 - c2) * (row - r2) / (r1 - r2)
                    col, kind, edges[row], _ = self._nearest(runs_of[row], expected)
                    if kind == 'elsewhere':
                        return None  # the rows do not agree: no line
                    cols[row] = expected if col is None else col  # covered, or a dash's gap
            return cols, edges
        return None

    def _runs(self, image: np.ndarray):
        """
        Return the dark runs of each measured row's band, by row, and the bands' running sums.

        Each run is (start, end, weight, centroid column, fill, breadth): columns [px], its
        summed darkness, the share of its pixels that are dark, and its darkness over its
        darkest column's [px] (its width as a solid line, which the noise at its edges hardly
        changes). The running sums (of the darkness, and of it times the column, from column 0
        to each column) give any span's centroid. Every band's column sums at once (from the
        integral image of the rows the bands cover; exact, the sums are whole numbers below
        2^24), then running sums along the bands for the runs.
        """
        w = image.shape[1]
        lo, hi = self._bands
        banded = image[self._band_rows]
        if self.params.contrast > 0.0:
            # as a share of the light there (255: black), so that a line half in shadow weighs
            # as much on either side
            threshold = self._local_threshold(banded)
            darkness = cv2.divide(cv2.subtract(threshold, banded), threshold, scale=255.0)
        else:
            darkness = cv2.subtract(self._threshold, banded)  # saturates at 0
        dark_px = cv2.compare(darkness, 0, cv2.CMP_GT)  # 255 where dark
        running = cv2.integral(np.hstack([darkness, dark_px]), sdepth=cv2.CV_64F)
        first, end = self._band_spans
        sums = np.diff(running[end] - running[first], axis=1).astype(np.float32)
        profile, count = sums[:, :w], sums[:, w:] / 255.0  # (rows, w) each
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
        flat = np.concatenate([profile, np.zeros((len(lo), 1))], axis=1).ravel()
        offset = row_of * (w + 1)
        spans = np.stack([starts + offset, ends + offset], 1).ravel()
        peak = np.maximum.reduceat(flat, spans)[::2]  # each run's darkest column
        enough = count.sum(axis=1) >= self.params.min_pixels
        runs = {row: [] for row in self._measured_rows}
        for k, i in enumerate(row_of.tolist()):
            if enough[i]:
                runs[self._measured_rows[i]].append((
                    int(starts[k]), int(ends[k]), float(weight[k]),
                    float(moment[k] / weight[k]), float(fill[k]), float(weight[k] / peak[k])))
        return runs, {row: along[:2, i] for i, row in enumerate(self._measured_rows)}

    def _fits(self, run) -> bool:
        """
        Whether a run is the line's: its width, and solid (not the specks of noise).

        A run the image's edge cuts may be narrower.
        """
        start, end = run[0], run[1]
        lo, hi = self._widths
        cut = start == 0 or end == self.floor.width
        return (end - start) <= hi and ((end - start) >= lo or cut) and run[4] >= MIN_FILL

    def _widened(self, run) -> bool:
        """Whether a run is wider than the line (camera.line_width): solid, or edge to edge."""
        return (run[5] > self._width * (1.0 + WIDENING[1])
                or run[1] - run[0] > self._width * (1.0 + SPREAD[1]))

    def _whole(self, run) -> bool:
        """Whether a run is the line's width: nothing merged into it yet."""
        return (run[5] <= self._width * (1.0 + WIDENING[0])
                and run[1] - run[0] <= self._width * (1.0 + SPREAD[0]))

    def _nearest(self, runs, last: float, edges=None, sums=None):
        """
        Return the line in a row, tracked from its last column ``last`` [px].

        That is (column, kind, edges, other). ``edges`` are the line's edges, centroid and
        settling (``_edges``) when last seen whole in the row, moved with it since: (column,
        'seen', edges) for the run of the line's width nearest it (within a line's width). A
        run wider than the line over its last column, up to MERGED line widths, is the line
        too: if it grew on both sides alike, or kept its extent for SETTLE frames, it is a
        wider section of tape (its centroid, 'wider', and its edges the line's from now on);
        else something merged into the line on the side that grew more (a spur leaving the
        track, a line beside it), and the line is the line's width of it from the other edge
        (``sums``, the row's running sums: 'merged', with ``other`` the run's own centroid if
        it could be a wider tape entering askew, for the rows that see the line to choose).
        Else (None, 'covered'): a wider run over it (a crossing line, a shadow band); (None,
        'elsewhere'): a run of the line's width, but not there (another line); or (None,
        'gap'): nothing of the line's width in the row (a dashed line's gap, its end).
        """
        fitting = [r for r in runs if self._fits(r)]
        near = min(fitting, key=lambda r: abs(r[3] - last)) if fitting else None
        if near is not None and abs(near[3] - last) > self._gate:
            near = None
        if near is not None and not self._widened(near):
            whole = self._whole(near) or edges is None  # not already merging
            return near[3], 'seen', _edges(near) if whole else _moved(edges, near[3]), None
        if near is not None and edges is None:
            return near[3], 'wider', edges, None
        if edges is not None:
            for r in runs:
                if r[0] <= last < r[1] and self._widened(r) and r[5] <= MERGED * self._width:
                    edges = _moved(edges, last)
                    span, (span0, frames) = r[1] - r[0], edges[3:]
                    frames = frames + 1 if frames and abs(span - span0) <= SETTLE[0] else 1
                    tape = self._fits(r) and span <= SETTLE[2] * self._width
                    if tape and (_symmetric(r, edges) or frames >= SETTLE[1]):
                        return r[3], 'wider', _edges(r), None  # the line's new width
                    col = _reference_beside(r, edges, sums)
                    if col is not None:
                        return col, 'merged', _moved(
                            edges, col, (span if frames == 1 else span0, frames)), (
                                r[3] if tape else None)
        if any(r[0] <= last < r[1] for r in runs):
            return None, 'covered', edges, None
        return None, 'elsewhere' if fitting else 'gap', edges, None


# --- the frames ---------------------------------------------------------------------------------

P = load_config([PAPER, EXPERIMENT]).params
FEATURES = {**P, **load_config([PAPER, EXPERIMENT, PAPER.parent / 'camera_features.yaml']).params,
            'track.branch_at': 0.3, 'track.branch_length': 0.15, 'track.section_length': 0.15}
TILTED_CONFIG = load_config([PAPER, EXPERIMENT, PAPER.parent / 'camera_usb_tilted.yaml']).params
CAM = CameraParams.from_params(P)
#: a 320x240 camera with a wide lens, 12 cm up, tilted forward (a little rolled and yawed)
TILTED = dataclasses.replace(
    CameraParams.from_params({**P, 'camera.model': 'pinhole'}), width=320, height=240,
    K=(300.0, 305.0, 161.0, 119.5), D=(-0.3, 0.1, 0.001, -0.002, -0.02),
    mount_pose=(0.05, 0.01, 0.12, 0.02, 0.9, 0.03), mirrored=False)


def along(path, s_values, lateral=0.0, dtheta=0.0):
    """Return poses along a path at arc lengths s [m], ``lateral`` [m] left, ``dtheta`` off."""
    g = path.sample(np.asarray(s_values, dtype=float))
    lateral = np.broadcast_to(lateral, g.x.shape)
    dtheta = np.broadcast_to(dtheta, g.x.shape)
    return [(x - d * math.sin(h), y + d * math.cos(h), h + a)
            for x, y, h, d, a in zip(g.x, g.y, g.heading, lateral, dtheta)]


def rendered(p, camera, path, poses, noisy, twist=(0.0, 0.0, 0.0)):
    """Return the frames of ``camera`` at ``poses`` over ``path`` (noise as ``noisy``)."""
    model = CameraModel(camera, path, Scene.from_params(p), TrackFeatures.from_params(p),
                        p['run.seed'])
    return [model.render(q, seed_for(4, 1, k) if noisy else None, twist)
            for k, q in enumerate(poses)]


def edge_cases(camera):
    """Return frames of no line, the line at either edge, a broken line, two lines."""
    h, w = camera.height, camera.width
    mpp, width = camera.metres_per_pixel, camera.line_width
    frames = [np.full((h, w), 200, np.uint8), np.full((h, w), 30, np.uint8),
              np.clip(np.random.default_rng(3).normal(160, 60, (h, w)), 0, 255).astype(np.uint8)]
    cols = np.arange(w)
    for centre in (0.3, w / 2 - 0.2, w - 1.7, w + 2.0, -3.0, 0.5 * width / mpp):
        line = np.abs(cols - centre) <= 0.5 * width / mpp
        image = np.where(line, 40, 200).astype(np.uint8)[None].repeat(h, axis=0)
        frames.append(image)
        broken = image.copy()
        broken[h // 4:h // 2] = 200  # a dash's gap over rows A to the middle
        frames.append(broken)
        beside = image.copy()
        beside[:, (cols - centre - 2.5 * width / mpp) % w < width / mpp] = 45  # a second line
        frames.append(beside)
        crossing = image.copy()
        crossing[h // 2 - 3:h // 2 + 4] = 40  # a crossing line over the middle rows
        frames.append(crossing)
    return frames


def sequence(name):
    """Return (detector parameters, camera, frames) of the sequence ``name``."""
    params = DetectorParams.from_params(P)
    s = np.linspace(0.0, 0.5, 40)
    if name in ('circle', 'circle noisy'):
        poses = along(Circle(0.3), s, 0.002 * np.sin(20 * s), 0.05 * np.cos(9 * s))
        return params, CAM, rendered(P, CAM, Circle(0.3), poses, 'noisy' in name)
    if name == 'off the line and back':  # drifting past the image's edge, lost, found again
        path = Line((0.0, 0.0), (1.0, 0.2))
        poses = along(path, s, 0.09 * np.sin(2 * math.pi * s / 0.5), 0.1)
        return params, CAM, rendered(P, CAM, path, poses, True)
    if name == 'figure-eight crossing':
        path = FigureEight(0.4)
        poses = along(path, np.linspace(-0.06, 0.06, 41) % path.length, 0.001, 0.02)
        return params, CAM, rendered(P, CAM, path, poses, True)
    if name == 'every feature':  # spur, wider tape, shadow, glare, texture, motion blur
        camera, path = CameraParams.from_params(FEATURES), config_from_parameters(FEATURES).path
        poses = along(path, np.linspace(0.0, 0.6, 60), 0.002, 0.01)
        frames = rendered(FEATURES, camera, path, poses, True, (0.0127, 0.0, 0.042))
        return DetectorParams.from_params(FEATURES), camera, frames
    if name == 'spur to the right, fixed threshold':
        p = {**FEATURES, 'track.branch_angle': -0.4, 'line_detector.contrast': 0.0}
        camera, path = CameraParams.from_params(p), config_from_parameters(p).path
        poses = along(path, np.linspace(0.2, 0.5, 40), -0.002, -0.02)
        return DetectorParams.from_params(p), camera, rendered(p, camera, path, poses, False)
    if name == 'small camera':  # 120 x 80, the bands 2 rows either side, 3 curvature rows
        camera = dataclasses.replace(CAM, width=120, height=80, metres_per_pixel=0.0008)
        p = dataclasses.replace(params, band=2, curvature_rows=3, rows=(0.05, 0.95))
        path = Sinusoid(0.05, 0.5, 2.0)
        return p, camera, rendered(P, camera, path, along(path, s, 0.003), True) + edge_cases(
            camera)
    if name == 'overlapping bands, following the light':
        camera = dataclasses.replace(CAM, width=320, height=240)
        p = dataclasses.replace(params, band=12, curvature_rows=11, contrast=0.5)
        path = Sinusoid(0.1, 0.8, 2.0)
        return p, camera, rendered(P, camera, path, along(path, s, -0.004, 0.05), True) + (
            edge_cases(camera))
    if name == 'no curvature, edge cases':
        return dataclasses.replace(params, curvature_rows=0), CAM, edge_cases(CAM)
    if name == 'edge cases':
        return params, CAM, edge_cases(CAM)
    if name == 'pinhole, the ideal figures':
        camera = CameraParams.from_params({**P, 'camera.model': 'pinhole'})
        poses = along(Circle(0.3), s, 0.003, -0.04)
        return params, camera, rendered(P, camera, Circle(0.3), poses, True)
    if name == 'tilted USB camera':
        camera, path = CameraParams.from_params(TILTED_CONFIG), Circle(0.3)
        poses = along(path, s, 0.004 * np.cos(15 * s), 0.03)
        return DetectorParams.from_params(TILTED_CONFIG), camera, rendered(
            TILTED_CONFIG, camera, path, poses, True)
    assert name == 'tilted distorted camera, far rows'
    path = Line((0.0, 0.0), (2.0, 0.1))
    poses = along(path, s, 0.02 * np.sin(9 * s), 0.2 * np.sin(5 * s))
    return (dataclasses.replace(params, ahead=(0.24, 0.12)), TILTED,
            rendered(P, TILTED, path, poses, True))


SEQUENCES = [
    'circle', 'circle noisy', 'off the line and back', 'figure-eight crossing', 'every feature',
    'spur to the right, fixed threshold', 'small camera', 'overlapping bands, following the light',
    'no curvature, edge cases', 'edge cases', 'pinhole, the ideal figures', 'tilted USB camera',
    'tilted distorted camera, far rows']


@pytest.mark.parametrize('name', SEQUENCES)
def test_the_detector_is_its_reference_bit_for_bit(name):
    params, camera, frames = sequence(name)
    detector, reference = LineDetector(params, camera), Reference(params, camera)
    found = 0
    for k, image in enumerate(frames):
        d = detector.track(image, k)
        assert repr(d) == repr(reference.track(image, k)), k  # repr: every float's bits
        assert repr(detector._track) == repr(reference._track), k
        assert detector.missing == reference.missing, k
        assert repr(detector.detect(image)) == repr(reference.detect(image)), k
        found += d.found
    assert found > 0  # each sequence sees the line
