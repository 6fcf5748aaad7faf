"""
Camera line detector (paper Sec. 4, eq 24): the line's points A and B, m_x, e3 and e1, e2.

For each of two image rows (A far, B near) the darkness below ``threshold`` of a few rows
around it is summed per column; the largest dark run is the line if its width is that of
the line on the floor (within ``width_tolerance``; an all-dark frame, a shadow or scattered
noise is not; a run cut by the image's edge may be narrower), and its darkness-weighted
centroid is the point, to a fraction of a pixel. Then, as in eq 24,

    e3 = arctan((x_A - x_B) / (y_A - y_B)).

With ``contrast`` > 0 the threshold is not fixed but follows the light: a pixel is dark when
it is darker by that share than the floor beside it (``_local_threshold``), and its darkness
counts as a share of that light, so that a shadow, vignetting or a glare's halo, which change
the light over the frame, do not change what is the line. The contrast must lie between the
deepest shadow's depth (a shadow is no line) and the line's own (1 - line / floor grey).

Afresh, it takes in rows A and B the runs of the line's width most in line with the platform
(two branches of a crossing in view: the one it heads along), if the middle row agrees.
Once it has the line, the detector tracks it: in each row it takes the run of the line's
width nearest the column the line had there in the last frame (within a line's width), so
that a second line in view (a junction, the other branch of a crossing) is not taken for it;
a run wider than the line over its column is either a wider section of tape (it grew on both
sides alike, or keeps its extent) or the line with something merged into it from one side (a
spur leaving the track, a line beside it), when the line is the line's width of it from the
edge that stayed; and a row where it does not see the line (something wider than the line
over that column: a crossing line, a shadow band; or nothing: a gap of a dashed line) is
held: its column is the last one, moved as the rows that do see the line moved (the line goes
straight through). A frame needs one row that sees the line (an all-dark frame, a blank floor
have none); a frame without the line ends the track, and the next one starts afresh.

The midpoint column m_x is measured on the row half-way between A and B rather than averaged
from x_A and x_B: on a curved line the chord AB misses the line at the midpoint by the
sagitta (1.2 mm for the paper's 0.3 m circle and rows 2.7 cm either side), on the row it
does not. The camera calibration (omp_perception.camera.CameraParams) turns the midpoint
and the direction of AB into platform-frame terms: (e1, e2) is the vector from the line's
point nearest the platform centre to the centre, in the platform frame [m]. For a camera
centred on the platform this is eq 24's (c - m_x)(sin e3, cos e3) times metres per pixel, up
to a factor cos e3 that the paper drops (1 - 1.4e-3 at 3 deg); the exact form also holds
with a mount offset.

The rows A and B of the paper's camera (``camera.model`` ideal) are image rows, fractions
``rows`` of the height. A pinhole camera (tilted, distorted: omp_perception.camera) is first
rectified to the floor (inverse perspective mapping, ``FloorGrid``): its rows are floor
distances ``ahead`` of the platform's centre, its columns across the camera's footprint there,
``camera.metres_per_pixel`` apart, and each frame the camera's pixels are sampled (bilinear)
at the grid rows measured only. The grid is the image an ideal camera would see, so all of the
above runs on it unchanged and A, B and m_x give e1, e2, e3 on the floor for any mount. A grid
point the camera does not see is white: a run that the edge of the camera's view cuts inside
the grid is not one the image's edge cuts (which may be narrower), only the grid's edges are.

With ``curvature_rows`` = n the detector also measures rows spread evenly from A to B and
fits a parabola through the floor points of every measured row that sees the line; its
curvature at the point nearest the platform is the line's (``Detection.kappa``, NaN with
fewer than 3 rows), at the nearest of rows A and B for a point beyond them (a camera looking
ahead: the parabola is the line's only where it was fitted).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
import numpy as np
from omp_control.errors import BadMessage, ConfigError
from omp_control.parameters import default_of, spec_of
from omp_perception.camera import CameraParams


#: The sensor_msgs/Image encodings the detector reads: (channels, bytes a channel, the
#: cv2.cvtColor code to grey; None: one channel, grey already). yuv422_yuy2 is two bytes a
#: pixel (Y, then U or V) over pairs of columns.
ENCODINGS = {
    'mono8': (1, 1, None), 'mono16': (1, 2, None),
    'bgr8': (3, 1, cv2.COLOR_BGR2GRAY), 'rgb8': (3, 1, cv2.COLOR_RGB2GRAY),
    'bgra8': (4, 1, cv2.COLOR_BGRA2GRAY), 'rgba8': (4, 1, cv2.COLOR_RGBA2GRAY),
    'yuv422_yuy2': (2, 1, cv2.COLOR_YUV2GRAY_YUY2),
}
#: The codecs of a sensor_msgs/CompressedImage (its format, as image_transport's compressed
#: plugin names it: 'bgr8; jpeg compressed bgr8', or just 'jpeg'), by the bytes they start with
CODECS = {'jpeg': b'\xff\xd8', 'png': b'\x89PNG\r\n\x1a\n'}
JPEG_END = b'\xff\xd9'  # the JPEG end-of-image marker: a JPEG without it is cut short


def pixel_bytes(encoding: str) -> int:
    """Return the bytes [B] a pixel of ``encoding`` (BadMessage: one it cannot read)."""
    if encoding not in ENCODINGS:
        raise BadMessage(
            f"encoding {encoding!r} unsupported (one of {', '.join(ENCODINGS)})")
    channels, size, _ = ENCODINGS[encoding]
    return channels * size


def grey_image(rows: np.ndarray, width: int, encoding: str, bigendian: bool) -> np.ndarray:
    """
    Return the grey image [grey] (height, width) uint8 of an image's rows of bytes.

    ``rows`` is (height, step) uint8, each row padded to the step; the colour encodings are
    weighted to grey as cv2.cvtColor does (a grey pixel stays its grey), mono16 keeps its high
    byte (big- or little-endian as ``bigendian`` says). BadMessage for yuv422_yuy2 of an odd
    width (its pixels come in pairs).
    """
    channels, size, code = ENCODINGS[encoding]
    if code == cv2.COLOR_YUV2GRAY_YUY2 and width % 2:
        raise BadMessage(f'yuv422_yuy2 needs an even width, got {width}')
    pixels = rows[:, :width * channels * size]
    if size == 2:
        words = pixels.view('>u2' if bigendian else '<u2')
        return (words >> 8).astype(np.uint8)
    if code is None:
        return pixels
    return cv2.cvtColor(pixels.reshape(rows.shape[0], width, channels), code)


def decompressed(data: bytes, fmt: str) -> np.ndarray:
    """
    Return the grey image [grey] of a CompressedImage's bytes in format ``fmt`` (JPEG or PNG).

    BadMessage for another codec, bytes that are not the format's, a JPEG cut short, or data
    the decoder cannot read (a corrupt image).
    """
    codec = next((c for c in CODECS if c in fmt.lower()), None)
    if codec is None:
        raise BadMessage(f"format {fmt!r} unsupported (one of {', '.join(CODECS)})")
    if not data.startswith(CODECS[codec]):
        raise BadMessage(f'format {fmt!r}, but the data is no {codec} image')
    if codec == 'jpeg' and not data.rstrip(b'\x00').endswith(JPEG_END):
        raise BadMessage('jpeg cut short (no end-of-image marker)')
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise BadMessage(f'corrupt {codec} image ({len(data)} bytes): it does not decode')
    return image


def detector_rows(rows, height: int, curvature_rows: int) -> tuple[int, int]:
    """
    Return the image rows of points A and B [px] for ``line_detector.rows``, checked.

    A must lie at least 2 rows above B; ``line_detector.curvature_rows`` is 0 or 3 or more.
    """
    a, b = (int(round(f * (height - 1))) for f in rows)
    if b - a < 2:
        raise ConfigError('line_detector.rows', 'row A must be at least 2 rows above row B')
    checked_curvature_rows(curvature_rows)
    return a, b


def checked_curvature_rows(curvature_rows: int) -> None:
    """Raise a ConfigError unless ``line_detector.curvature_rows`` is 0 or 3 or more."""
    if 0 < curvature_rows < 3:
        raise ConfigError('line_detector.curvature_rows', 'a curvature needs 3 rows or more')


@dataclass(frozen=True)
class DetectorParams:
    """The detector's settings (line_detector.* of the parameter table, with its defaults)."""

    rows: tuple[float, float] = default_of('line_detector.rows')  # [1] of A and B
    band: int = default_of('line_detector.band')  # [px] rows averaged either side
    threshold: int = default_of('line_detector.threshold')  # [grey]
    min_pixels: int = default_of('line_detector.min_pixels')  # [px]
    width_tolerance: float = default_of('line_detector.width_tolerance')  # [1]
    lost_frames: int = default_of('line_detector.lost_frames')  # [1]
    curvature_rows: int = default_of('line_detector.curvature_rows')  # [1] (0: none)
    contrast: float = default_of('line_detector.contrast')  # [1] (0: the threshold)
    ahead: tuple[float, float] = default_of('line_detector.ahead')  # [m] A and B (pinhole)

    @classmethod
    def from_params(cls, p: dict) -> 'DetectorParams':
        return cls(
            tuple(p['line_detector.rows']), p['line_detector.band'], p['line_detector.threshold'],
            p['line_detector.min_pixels'], p['line_detector.width_tolerance'],
            p['line_detector.lost_frames'], p['line_detector.curvature_rows'],
            p['line_detector.contrast'], tuple(p['line_detector.ahead']))


class FloorGrid:
    """
    The floor under a pinhole camera's rows, rectified: the image the ideal camera would see.

    Its rows lie at base_link x = ``ahead`` (A, then B a whole number of grid rows behind it,
    the nearest to the second distance) and ``band`` rows beyond either, its columns across
    the camera's footprint there, both ``camera.metres_per_pixel`` apart: the grid is an ideal
    camera's image (``camera``, rows growing to the back, columns to the left) whose pixels are
    floor points. Each frame, ``rectify`` samples the camera's image (bilinear) at the pixels
    of the grid rows ``rows_used`` (``use_rows``); a grid point the camera does not see is the
    white 255.
    ConfigError (line_detector.ahead) for rows the camera does not see or too close together.
    """

    MAX_COLUMNS = spec_of('camera.width').high  # [px] the widest grid: the widest image

    def __init__(self, camera: CameraParams, ahead: tuple[float, float], band: int):
        res = camera.metres_per_pixel  # [m/px]
        x_a, x_b = ahead  # [m]
        n = int(round((x_a - x_b) / res))  # [px] grid rows from A to B
        if n < 2:
            raise ConfigError('line_detector.ahead', f'row A ({x_a} m) must lie at least 2 '
                              f'grid rows ({2 * res} m) ahead of row B ({x_b} m)')
        height = n + 1 + 2 * band
        x_top = x_a + band * res  # [m] the grid's first row
        x_rows = x_top - res * np.arange(height)  # [m]
        # across the camera's footprint over those rows, from what its pixels see
        u, v = np.meshgrid(np.linspace(0.0, camera.width - 1, camera.width // 2),
                           np.linspace(0.0, camera.height - 1, camera.height // 2))
        floor_x, floor_y = camera.pixel_to_body(u, v)  # [m] every other pixel's floor point
        near = np.isfinite(floor_x) & (floor_x <= x_top + res) & (floor_x >= x_rows[-1] - res)
        if not near.any():
            raise ConfigError('line_detector.ahead', 'no pixel of the camera sees the floor '
                              f'from {x_rows[-1]:.4f} to {x_top:.4f} m ahead')
        y_lo, y_hi = float(floor_y[near].min()), float(floor_y[near].max())  # [m]
        width = int(math.floor((y_hi - y_lo) / res)) + 1
        if width > self.MAX_COLUMNS:
            raise ConfigError('line_detector.ahead', f'the footprint {y_hi - y_lo:.3f} m wide '
                              f'there is over {self.MAX_COLUMNS} grid columns')
        self.camera = replace(
            camera, model='ideal', width=width, height=height,
            mount_offset=(x_top - res * (height - 1) / 2.0, y_lo + res * (width - 1) / 2.0),
            K=(), D=(), mount_pose=(), mirrored=False)
        self.source = camera
        self.rows = (band, band + n)  # [px] the grid rows of A and B
        for name, row in zip('AB', self.rows):
            if not self._pixels(np.array([row]))[1].any():
                raise ConfigError('line_detector.ahead', f'row {name} at x = '
                                  f"{x_rows[row]:.4f} m is out of the camera's view")
        self._image = np.full((height, width), 255, dtype=np.uint8)
        self.use_rows(np.array(self.rows))  # [px] the grid rows rectified: A and B, so far

    def _pixels(self, rows: np.ndarray):
        """
        Return the maps (columns, rows) [px] float32 of grid ``rows``, and which are seen.

        A grid point is seen where its pixel is on the image and sees it (a strong lens'
        distortion folds points far off the image back into it).
        """
        cols, rws = np.meshgrid(np.arange(self.camera.width, dtype=float), rows.astype(float))
        x, y = self.camera.pixel_to_body(cols, rws)  # [m]
        cam = self.source
        u, v = cam.body_to_pixel(x, y)
        seen = (u >= 0.0) & (u <= cam.width - 1) & (v >= 0.0) & (v <= cam.height - 1)
        back_x, back_y = cam.pixel_to_body(np.where(seen, u, 0.0), np.where(seen, v, 0.0))
        seen &= np.hypot(back_x - x, back_y - y) < 0.5 * cam.metres_per_pixel  # half a grid px
        u, v = np.where(seen, u, -1.0), np.where(seen, v, -1.0)  # off the image: the border
        return (u.astype(np.float32), v.astype(np.float32)), seen

    def use_rows(self, rows: np.ndarray) -> None:
        """Rectify the grid rows ``rows`` [px] (the detector's bands) from now on."""
        self.rows_used = rows  # [px]
        self._maps = self._pixels(rows)[0]

    def rectify(self, image: np.ndarray) -> np.ndarray:
        """Return the grid image [grey] of a camera image: the rows used, the others 255."""
        self._image[self.rows_used] = cv2.remap(
            image, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
            borderValue=255)
        return self._image

    def image_pixels(self, cols, rows):
        """Return the camera pixels (u, v) [px] of grid pixels (columns, rows) [px]."""
        return self.source.body_to_pixel(*self.camera.pixel_to_body(cols, rows))


@dataclass(frozen=True)
class Detection:
    """One frame's result. When ``found`` is False the other fields are NaN."""

    found: bool
    A: tuple[float, float]  # [px] (column, row) of point A (pinhole: in the floor grid)
    B: tuple[float, float]  # [px] (column, row) of point B (pinhole: in the floor grid)
    m_x: float  # [px] midpoint column (pinhole: in the floor grid)
    e1: float  # [m] platform-frame x of the error vector
    e2: float  # [m] platform-frame y of the error vector
    e3: float  # [rad] heading error theta - theta_r
    held: int = 0  # rows held at the tracked line's column (a crossing line covers them)
    kappa: float = math.nan  # [1/m] the line's curvature under the platform (NaN: not measured)
    fitted: int = 0  # [1] rows that saw the line, fitted for kappa


WIDENING = (0.04, 0.06)  # [1] a run is the line's whole width up to the first share more, and
#                          wider than the line beyond the second (clean runs: within 3 %)
SPREAD = (0.2, 0.3)  # [1] the same, from edge to edge (which the noise widens by a few px)
SETTLE = (2, 5, 1.4)  # [px, 1, 1] a run wider than the line (up to the third share of its
#                      width) that keeps its extent within the first for the second many
#                      frames is a wider tape (a spur merging widens it every frame)
MERGED = 2.2  # [1] a run over the line up to this share of its width is the line and another
#               merged (wider: a crossing line over it, held); with every row under such runs,
#               the frame keeps the track
SYMMETRIC = 0.4  # [1] a run grew on both sides alike: the lesser growth is this share of the
GROWN = 3  # [px]     greater one, and at least this
_SHRINK = 4  # [1] the light is estimated on rows shrunk this many columns to one
MIN_FILL = 0.8  # [1] the least share of dark pixels in a run of the line (noise: specks;
#                 a dash end across a row's band: part of it)

NOT_FOUND = Detection(
    False, (math.nan, math.nan), (math.nan, math.nan), math.nan, math.nan, math.nan, math.nan)


def _edges(run) -> tuple:
    """
    Return the line's edges in a run: (start, end, centroid) [px], and the settling.

    That is (the extent [px] of the wider run it has been merged in, frames since), none yet.
    """
    return run[0], run[1], run[3], 0.0, 0


def _moved(edges, col: float, settling=None) -> tuple:
    """Return the line's ``edges`` moved to centroid ``col`` [px] (and a new ``settling``)."""
    shift = col - edges[2]
    return (edges[0] + shift, edges[1] + shift, col, *(settling or edges[3:]))


def _symmetric(run, edges) -> bool:
    """
    Whether a run grew on both sides alike from the line's ``edges`` (start, end, centroid).

    The lesser growth is at least SYMMETRIC of the greater and GROWN px: a wider section of
    tape, not something merged into the line from one side.
    """
    grew_left, grew_right = edges[0] - run[0], run[1] - edges[1]  # [px]
    return min(grew_left, grew_right) >= max(GROWN, SYMMETRIC * max(grew_left, grew_right))


def _beside(run, edges, sums) -> float | None:
    """
    Return the line's column [px] in a run that grew on one side, or None.

    The centroid of the line's width of the run from the edge that grew less (to a fraction
    of a pixel, as a whole run's), with the skew of the line's own centroid; None where that
    is more than half a line's width from where the line was. ``sums`` are the bands' running
    sums (``_runs``) and the index of the run's band.
    """
    start, end, centroid = edges[:3]
    width = int(round(end - start))
    a = run[0] if start - run[0] <= run[1] - end else run[1] - width
    (summed, moments), i = sums
    w = (summed.shape[1] - 1) // 2  # [px] the image's width
    a = min(max(a, 0), w - width)  # within the image
    weight = summed[i, a + width] - summed[i, a]
    moment = moments[i * (w + 1) + a + width + 1] - moments[i * (w + 1) + a + 1]
    if weight <= 0:
        return None
    col = float(moment / weight) + centroid - 0.5 * (start + end - 1)
    return col if abs(col - centroid) <= 0.5 * width else None


class LineDetector:
    """
    Eq 24 on mono8 frames of one camera, with the count of frames without the line.

    ``curvature``: whether to fit the curvature rows' parabola (``Detection.kappa``); without
    it kappa is NaN, the rows are measured and tracked all the same (a reader that takes the
    path's curvature, master.curvature_source path, needs no fit).
    """

    def __init__(self, detector: DetectorParams, camera: CameraParams, curvature: bool = True):
        self.params, self.camera = detector, camera
        if camera.ideal:  # the image is the floor grid
            self._grid = None
            self._rows = detector_rows(detector.rows, camera.height, detector.curvature_rows)
        else:
            self._grid = FloorGrid(camera, detector.ahead, detector.band)
            self._rows = self._grid.rows
            checked_curvature_rows(detector.curvature_rows)
        #: the ideal camera whose image the detector measures: the camera's, or the floor grid
        self.floor = camera = camera if self._grid is None else self._grid.camera
        h, w = camera.height, camera.width
        self._mid_row = 0.5 * (self._rows[0] + self._rows[1])
        self._width = width = camera.line_width / camera.metres_per_pixel  # [px] the line's
        self._widths = (width / detector.width_tolerance, width * detector.width_tolerance)
        self._gate = width  # [px] how far from its last column a tracked line's run may be
        # [px] a run is wider than the line beyond the first of each (its breadth, its extent),
        # the line's whole width up to the second
        self._wider = (width * (1.0 + WIDENING[1]), width * (1.0 + SPREAD[1]))
        self._whole_width = (width * (1.0 + WIDENING[0]), width * (1.0 + SPREAD[0]))
        self._merged = MERGED * width  # [px]
        # [px] a row's reach either side, past the widest run the line may be (shrunk 4:1):
        # the brightest pixel within it is the floor beside the line
        self._reach_small = max(1, int(math.ceil(min(self._widths[1], w / 2) / _SHRINK)))
        self._side = np.ones((1, self._reach_small + 1), dtype=np.uint8)
        y_m = self._mid_row
        #: the rows either side of a midpoint between two rows (None: a row, ``y_m``'s)
        self._mid_rows = None if y_m.is_integer() else (int(y_m), int(y_m) + 1)
        rows = [self._rows[0], self._rows[1]] + (
            [int(y_m)] if y_m.is_integer() else [int(y_m), int(y_m) + 1])
        n = detector.curvature_rows
        spread = np.rint(np.linspace(self._rows[0], self._rows[1], n)).astype(int).tolist()
        self._measured_rows = tuple(rows + sorted(set(spread) - set(rows)))
        self._fit_rows = self._measured_rows if n and curvature else ()
        # rows to find the line in afresh, two by two: A and B first, then further apart first
        pairs = [(a, b) for a in self._measured_rows for b in self._measured_rows if a < b]
        self._pairs = sorted(pairs, key=lambda p: (p != self._rows, p[0] - p[1]))
        b = detector.band
        self._bands = (  # [px] each measured row's band: image rows lo to hi - 1
            np.array([max(0, r - b) for r in self._measured_rows]),
            np.array([min(h, r + b + 1) for r in self._measured_rows]))
        self._band_height = (self._bands[1] - self._bands[0]).tolist()  # [px] by measured row
        band_rows = np.unique(np.concatenate(  # the image rows measured
            [np.arange(lo, hi) for lo, hi in zip(*self._bands)]))
        # the band rows of a frame: a slice where they follow one another (a view, no copy)
        self._band_rows = (slice(int(band_rows[0]), int(band_rows[-1]) + 1)
                           if band_rows[-1] - band_rows[0] + 1 == band_rows.size else band_rows)
        # each band's rows among them: indices first to end - 1
        first = np.searchsorted(band_rows, self._bands[0])
        self._band_spans = (first, first + self._bands[1] - self._bands[0])
        self._threshold = np.full((band_rows.size, w), detector.threshold, dtype=np.uint8)
        # a frame's darkness of the band rows, and beside it 255 where dark (_runs); their
        # integral image in whole numbers where its largest, the sum of all, fits in 32 bits
        self._dark = np.empty((band_rows.size, 2 * w), dtype=np.uint8)
        self._sum_depth = cv2.CV_32S if 2 * 255 * band_rows.size * w < 2**31 else cv2.CV_64F
        # the measured rows' column sums of darkness end to end, each row after a 0 (_runs)
        m = len(self._measured_rows)
        self._profile = np.zeros(1 + m * (w + 1))
        self._profile_rows = self._profile[1:].reshape(m, w + 1)[:, :w]
        self._column_of = np.concatenate([[0.0], np.tile(np.arange(w + 1.0), m)])
        self._column_of[1:][w::w + 1] = 0.0  # [px] each entry's column (0 at the 0s)
        self._moment = np.empty_like(self._profile)  # each entry times its column
        # [m] the floor points' coordinates (the ideal camera's pixel_to_body): x of each
        # measured row and the midpoint row, and y = y0 + column * mpp
        (uc, vc), (ox, oy) = camera.center, camera.mount_offset
        mpp = camera.metres_per_pixel
        self._row_x = {r: ox + (vc - r) * mpp for r in (*self._measured_rows, y_m)}
        self._y_of = (oy, uc, mpp)
        self._powers = np.arange(5)  # the powers of u fitted for the curvature
        self._hankel = np.arange(3)[:, None] + np.arange(3)
        if self._grid is not None:
            self._grid.use_rows(band_rows)
        # by row, the line's last column [px] and its edges (_edges: start, end, centroid
        # [px] and the settling; None: not yet seen)
        self._track: tuple[dict, dict] | None = None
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

    def image_points(self, d: Detection) -> list[tuple[float, float]]:
        """Return the camera image's pixels (column, row) [px] of A, the midpoint and B."""
        cols = np.array([d.A[0], d.m_x, d.B[0]])
        rows = np.array([d.A[1], 0.5 * (d.A[1] + d.B[1]), d.B[1]])
        if self._grid is not None:
            cols, rows = self._grid.image_pixels(cols, rows)
        return [(float(c), float(r)) for c, r in zip(cols, rows)]

    def _detect(self, image: np.ndarray, track: tuple[dict, dict] | None):
        """Return the frame's Detection and the track it leaves (columns and edges, or None)."""
        (y_A, y_B), y_m = self._rows, self._mid_row
        if self._grid is not None:
            image = self._grid.rectify(image)
        found = self._columns(image, track)
        if found is None:
            return NOT_FOUND, None
        cols, edges = found
        fit = [(r, cols[r]) for r in self._fit_rows if cols[r] is not None]
        held = sum(1 for c in cols.values() if c is None)
        if held:  # where a crossing line covers a row: the last column, moved as the rest moved
            last = track[0]
            seen = {r: c for r, c in cols.items() if c is not None}
            shift = sum(c - last[r] for r, c in seen.items()) / len(seen) if seen else 0.0
            cols = {r: (last[r] + shift if c is None else c) for r, c in cols.items()}
        x_A, x_B = cols[y_A], cols[y_B]
        m_x = cols[y_m] if self._mid_rows is None else 0.5 * (
            cols[self._mid_rows[0]] + cols[self._mid_rows[1]])
        e3 = math.atan((x_A - x_B) / (y_A - y_B))  # eq 24
        # in platform-frame metres: the line through the midpoint along AB, and its point
        # nearest the centre
        row_x, (oy, uc, mpp) = self._row_x, self._y_of
        ax, ay = row_x[y_A], oy + (x_A - uc) * mpp
        bx, by = row_x[y_B], oy + (x_B - uc) * mpp
        mx, my = row_x[y_m], oy + (m_x - uc) * mpp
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
        row_x, (oy, uc, mpp) = self._row_x, self._y_of
        u, y = np.array([[row_x[r] - x0 for r, _ in seen], [oy + (c - uc) * mpp for _, c in seen]])
        powers = u[:, None] ** self._powers  # u^0 .. u^4
        S = powers.sum(axis=0)
        normal = S[self._hankel]  # the normal equations' matrix: S[0:3], S[1:4], S[2:5]
        _, p1, p2 = np.linalg.solve(normal, powers[:, :3].T @ y).tolist()
        return 2.0 * p2 / (1.0 + p1 * p1)**1.5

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
        nearest = self._nearest
        cols, kinds, edges, others = {}, {}, {}, {}
        seen = False  # a row sees the line
        for i, (row, runs) in enumerate(runs_of.items()):
            col, kinds[row], edges[row], other = nearest(
                runs, last[row], last_edges[row], (sums, i))
            cols[row] = col
            seen = seen or col is not None
            if other is not None:
                others[row] = other
        # a merged row whose run could also be a wider tape askew: the column nearer the curve
        # through the rows that see the line (3 or more)
        if others:
            clear = [(row, c) for row, c in cols.items() if kinds[row] in ('seen', 'wider')]
            if len(clear) >= 3:
                rows, columns = np.array(clear, dtype=float).T
                # numpy's Polynomial.fit (its rows mapped onto [-1, 1]) and its value at a row
                r0, r1 = rows.min().item(), rows.max().item()
                off, scl = (-r1 - r0) / (r1 - r0), 2.0 / (r1 - r0)
                fitted = np.polynomial.polynomial.polyfit(off + scl * rows, columns, 2)
                c0, c1, c2 = fitted.tolist()
                for row, other in others.items():
                    x = off + scl * row
                    curve = c0 + (c1 + (c2 + x * 0) * x) * x
                    if abs(other - curve) < abs(cols[row] - curve):
                        cols[row] = other
        if not seen and not all(
                any(r[0] <= last[row] < r[1] and r[5] <= self._merged for r in runs)
                for row, runs in runs_of.items()):
            return None  # every row covered, not all by a line merged: no line (all dark)
        return cols, edges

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
            candidates[row] = [r for r in runs if r[6] and r[2] >= 0.5 * top]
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

        Each run is (start, end, weight, centroid column, fill, breadth, fits, widened):
        columns [px], its summed darkness, the share of its pixels that are dark, its darkness
        over its darkest column's [px] (its width as a solid line, which the noise at its
        edges hardly changes); whether it is the line's: its width (a run the image's edge
        cuts may be narrower) and solid (not the specks of noise, MIN_FILL); and whether it
        is wider than the line (camera.line_width): solid, or edge to edge. The running sums
        (``_beside``: of the darkness by band, and of it times the column) give any span's
        centroid. Every band's column sums at once (from the integral image of the rows the
        bands cover, beside that of their dark pixels), then the runs of the bands' columns
        laid end to end, each after a 0; exact, the sums are whole numbers below 2^53.
        """
        w = image.shape[1]
        banded = image[self._band_rows]
        dark = self._dark
        darkness = dark[:, :w]
        if self.params.contrast > 0.0:
            # as a share of the light there (255: black), so that a line half in shadow weighs
            # as much on either side
            threshold = self._local_threshold(banded)
            cv2.divide(cv2.subtract(threshold, banded), threshold, dst=darkness, scale=255.0)
        else:
            cv2.subtract(self._threshold, banded, dst=darkness)  # saturates at 0
        cv2.compare(darkness, 0, cv2.CMP_GT, dst=dark[:, w:])  # 255 where dark
        running = cv2.integral(dark, sdepth=self._sum_depth)
        first, end = self._band_spans
        # by band, from column 0 to each column: the darkness (0 to w), 255 times the dark
        # pixels (w to 2 w)
        summed = np.subtract(running.take(end, axis=0), running.take(first, axis=0))
        flat, profile = self._profile, self._profile_rows
        np.subtract(summed[:, 1:w + 1], summed[:, :w], out=profile)
        # the darkness times the column, summed from the first entry to each (exact as the
        # sums above; cv2's integral of the one row is quicker than numpy's cumsum)
        moments = cv2.integral(np.multiply(flat, self._column_of, out=self._moment)[None],
                               sdepth=cv2.CV_64F)[1]
        # where the darkness starts and ends: k = (w + 1) row + column
        dark = flat > 0.0
        edges = np.flatnonzero(dark[1:] != dark[:-1])
        peaks = np.maximum.reduceat(flat, edges + 1)[::2].tolist()  # each run's darkest column
        edges = edges.tolist()
        at, moment_at = summed.item, moments.item
        least = 255 * self.params.min_pixels  # 255 times the dark pixels a band needs
        lo, hi = self._widths
        wide, spread = self._wider
        runs = {row: [] for row in self._measured_rows}
        rows = list(runs.values())
        bands = self._band_height
        for k in range(0, len(edges), 2):
            start, end = edges[k], edges[k + 1]
            i = start // (w + 1)
            o = i * (2 * w + 1)
            if at(o + 2 * w) - at(o + w) < least:
                continue
            s, e = start - i * (w + 1), end - i * (w + 1)
            weight = at(o + e) - at(o + s)
            fill = (at(o + w + e) - at(o + w + s)) / 255.0 / ((e - s) * bands[i])
            breadth = weight / peaks[k // 2]
            rows[i].append((
                s, e, weight, (moment_at(end + 1) - moment_at(start + 1)) / weight, fill,
                breadth,
                (e - s) <= hi and ((e - s) >= lo or s == 0 or e == w) and fill >= MIN_FILL,
                breadth > wide or e - s > spread))
        return runs, (summed, moments)

    def _local_threshold(self, banded: np.ndarray) -> np.ndarray:
        """
        Return the threshold [grey] of each pixel of the image rows the bands cover, ``banded``.

        The floor's brightness at a pixel is the darker of the brightest pixels within reach on
        its left and on its right (the floor either side of a line; in a shadow's edge, the
        side the pixel is on), on the rows shrunk 4:1 (which also averages the noise); within
        reach of the image's edge, the inner side's (a line the edge cuts has no floor on the
        outer side). The pixel is dark below ``1 - contrast`` times that: with a contrast
        above a shadow's depth, a shadow's edge is not dark, while the line in it is.
        """
        n, w = banded.shape
        small = cv2.resize(banded, (w // _SHRINK, n), interpolation=cv2.INTER_AREA)
        reach = self._reach_small
        left = cv2.dilate(small, self._side, anchor=(reach, 0))
        right = cv2.dilate(small, self._side, anchor=(0, 0))
        floor = np.minimum(left, right)
        floor[:, :reach], floor[:, -reach:] = right[:, :reach], left[:, -reach:]
        scaled = cv2.convertScaleAbs(floor, alpha=1.0 - self.params.contrast)
        return cv2.resize(scaled, (w, n), interpolation=cv2.INTER_LINEAR)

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
        (``sums``: the bands' running sums and the row's index; 'merged', with ``other`` the
        run's own centroid if it could be a wider tape entering askew, for the rows that see
        the line to choose).
        Else (None, 'covered'): a wider run over it (a crossing line, a shadow band); (None,
        'elsewhere'): a run of the line's width, but not there (another line); or (None,
        'gap'): nothing of the line's width in the row (a dashed line's gap, its end).
        """
        near, nearest = None, math.inf
        for r in runs:  # the nearest run of the line's width, the first of equals
            if r[6]:
                gap = abs(r[3] - last)
                if near is None or gap < nearest:
                    near, nearest = r, gap
        fitting = near is not None
        if fitting and nearest > self._gate:
            near = None
        if near is not None and not near[7]:
            whole = (near[5] <= self._whole_width[0] and near[1] - near[0] <= self._whole_width[1]
                     or edges is None)  # not already merging
            return near[3], 'seen', _edges(near) if whole else _moved(edges, near[3]), None
        if near is not None and edges is None:
            return near[3], 'wider', edges, None
        if edges is not None:
            for r in runs:
                if r[0] <= last < r[1] and r[7] and r[5] <= self._merged:
                    edges = _moved(edges, last)
                    span, (span0, frames) = r[1] - r[0], edges[3:]
                    frames = frames + 1 if frames and abs(span - span0) <= SETTLE[0] else 1
                    tape = r[6] and span <= SETTLE[2] * self._width
                    if tape and (_symmetric(r, edges) or frames >= SETTLE[1]):
                        return r[3], 'wider', _edges(r), None  # the line's new width
                    col = _beside(r, edges, sums)
                    if col is not None:
                        return col, 'merged', _moved(
                            edges, col, (span if frames == 1 else span0, frames)), (
                                r[3] if tape else None)
        if any(r[0] <= last < r[1] for r in runs):
            return None, 'covered', edges, None
        return None, 'elsewhere' if fitting else 'gap', edges, None
