"""
Sensor models of the simulated platform: downward camera, magnetometer, wheel encoders.

The camera's geometry is its calibration, omp_perception.camera.CameraParams, which the line
detector uses to read the image back; what the image shows besides (the grey levels of the
floor and the line, the pixel noise, the light and the optics) is the renderer's ``Scene``.
The pixel noise is a function of the frame's stamp (omp_perception.noise), so a frame sent
twice is the same frame.

Besides the line, the camera model renders what real tracks and cameras add, each off by
default (``TrackFeatures``: on the floor; ``Scene``: light and optics):

* on the floor: dashes, sections of another width of tape, a straight spur leaving the
  track (a junction's second line), and a floor texture (seeded value noise, fixed to the
  floor, so that it moves through the image as the platform drives);
* in the light: the platform's own shadow over part of the view (a soft-edged half-plane
  fixed to the platform), a glare spot (a lamp's reflection: a Gaussian of added brightness,
  saturating), vignetting (light falling off towards the corners as (r / r_corner)^2);
* in the optics: motion blur, the floor's motion under the image centre over the exposure.

Each frame: the line drawn on the floor (anti-aliased), the texture on the floor around it,
the light (shadow and vignetting as a gain, then glare), the blur, then the pixel noise.

That is the ideal camera's image (``CameraModel``: the paper's, straight down). A pinhole
camera (camera.model pinhole: tilted, with distortion, of any size) sees the floor through
its model (``ProjectedCamera``): the ideal camera renders the floor in its view on a floor
grid, which each pixel samples at the floor point its ray meets (``floor_grid``); then the
vignetting and the pixel noise over the camera's own image. ``camera_model`` builds the one
the parameters name.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
import numpy as np
from omp_control.errors import ConfigError
from omp_control.parameters import default_of, spec_of
from omp_control.paths import ReferencePath
from omp_perception.camera import CameraParams
from omp_perception.line_detector import ENCODINGS

_SHIFT = 4  # fractional bits of cv2's sub-pixel drawing
_SPACING_PX = 4  # [px] spacing of the drawn path points
_AA_PX = 3  # [px] beyond half its width cv2 paints a stroke 1.5 px at most (odd widths, the AA)
_LATTICE = 256  # [1] the texture's lattice repeats every this many grains
_CHROMA = 128  # [1] the U and V of a grey pixel in yuv422_yuy2
_OPAQUE = 255  # [1] the alpha of bgra8, rgba8
_GREY16 = 257  # [1] mono16 of a grey level: 255 -> 65535
_MARGIN = 2  # [px] the floor grid beyond the farthest floor point a pixel sees (bilinear's reach)
_GRID_MAX = spec_of('camera.width').high  # [px] the floor grid's longest side: the widest image


@dataclass(frozen=True)
class TrackFeatures:
    """What the track on the floor has besides a solid line of camera.line_width (track.*)."""

    dash_length: float = default_of('track.dash_length')  # [m]
    gap_length: float = default_of('track.gap_length')  # [m]
    section_width: float = default_of('track.section_width')  # [m]
    section_length: float = default_of('track.section_length')  # [m]
    branch_at: float = default_of('track.branch_at')  # [m]
    branch_angle: float = default_of('track.branch_angle')  # [rad]
    branch_length: float = default_of('track.branch_length')  # [m]
    texture_level: float = default_of('track.texture_level')  # [grey]
    texture_scale: float = default_of('track.texture_scale')  # [m]

    @classmethod
    def from_params(cls, p: dict) -> 'TrackFeatures':
        return cls(*(p[f'track.{name}'] for name in cls.__dataclass_fields__))


@dataclass(frozen=True)
class Scene:
    """
    What the camera sees besides the geometry (camera.*): grey levels, pixel noise, light, optics.

    The levels and the noise always apply; the shadow, the glare, the vignetting and the
    motion blur are off by default.
    """

    floor_level: int = default_of('camera.floor_level')  # [grey] the floor's
    line_level: int = default_of('camera.line_level')  # [grey] the line's
    noise_std: float = default_of('camera.noise_std')  # [grey] the pixel noise's std
    shadow_depth: float = default_of('camera.shadow_depth')  # [1]
    shadow_angle: float = default_of('camera.shadow_angle')  # [rad]
    shadow_offset: float = default_of('camera.shadow_offset')  # [m]
    shadow_edge: float = default_of('camera.shadow_edge')  # [m]
    glare_level: float = default_of('camera.glare_level')  # [grey]
    glare_radius: float = default_of('camera.glare_radius')  # [m]
    glare_offset: tuple[float, float] = default_of('camera.glare_offset')  # [m]
    vignetting: float = default_of('camera.vignetting')  # [1]
    exposure: float = default_of('camera.exposure')  # [s]

    @classmethod
    def from_params(cls, p: dict) -> 'Scene':
        values = {name: p[f'camera.{name}'] for name in cls.__dataclass_fields__}
        values['glare_offset'] = tuple(values['glare_offset'])
        return cls(**values)


class CameraModel:
    """
    Renders the mono8 image of the floor under the platform: the track as a dark line.

    Every part of the track in view is drawn (both branches of a crossing, a spur). Dashes
    start at arc length 0, and so do the sections (the first of camera.line_width).
    """

    def __init__(self, params: CameraParams, path: ReferencePath, scene: Scene,
                 track: TrackFeatures = TrackFeatures(), seed: int = 0,
                 read: np.ndarray | None = None):
        self.params, self.track, self.scene = params, track, scene
        mpp = params.metres_per_pixel
        # the path every 4 pixels: on the paper's circle the chords then miss it by 0.003 px
        n = max(2, int(math.ceil(path.length / (_SPACING_PX * mpp))) + 1)
        s = np.linspace(0.0, path.length, n)
        g = path.sample(s)
        points = [np.stack([g.x, g.y], axis=1)]  # [m]
        drawn = np.ones(n, dtype=bool)  # the points on the line (not in a gap)
        if track.dash_length > 0.0 and track.gap_length > 0.0:
            drawn = np.mod(s, track.dash_length + track.gap_length) < track.dash_length
        width = np.full(n, params.line_width)  # [m]
        if track.section_width > 0.0 and track.section_length > 0.0:
            width[np.floor(s / track.section_length) % 2 == 1] = track.section_width
        pieces = [np.zeros(n, dtype=int)]  # which polyline a point belongs to
        if track.branch_length > 0.0:
            b = path.sample(track.branch_at)
            h = float(b.heading) + track.branch_angle
            u = np.linspace(0.0, track.branch_length,
                            max(2, int(math.ceil(track.branch_length / (_SPACING_PX * mpp))) + 1))
            points.append(np.stack([float(b.x) + u * math.cos(h), float(b.y) + u * math.sin(h)],
                                   axis=1))
            drawn = np.concatenate([drawn, np.ones(u.size, dtype=bool)])
            width = np.concatenate([width, np.full(u.size, params.line_width)])
            pieces.append(np.ones(u.size, dtype=int))
        self._points = np.concatenate(points)
        self._drawn, piece = drawn, np.concatenate(pieces)
        self._thickness = np.maximum(1, np.rint(width / mpp)).astype(int)  # [px]
        # [px] the width of every point when it is one, else 0
        one_width = np.all(self._thickness == self._thickness[0])
        self._one_width = int(self._thickness[0]) if one_width else 0
        # whether each point and the next are of one polyline and one width, and all are
        self._joined = (np.diff(piece) == 0) & (np.diff(self._thickness) == 0)
        self._all_joined = bool(self._joined.all())
        half_diag = 0.5 * math.hypot(params.width, params.height) * mpp
        self._view_radius = half_diag + float(width.max())  # [m] floor the image can show
        # platform-frame floor point of every pixel, relative to the image centre [m]
        rows, cols = np.mgrid[0:params.height, 0:params.width].astype(np.float32)
        uc, vc = params.center
        self._bx, self._by = (vc - rows) * mpp, (cols - uc) * mpp
        self._gain = self._light_gain()  # [1] per pixel: shadow and vignetting
        self._glare = self._glare_map()  # [grey] per pixel
        self._lattice = None
        if track.texture_level > 0.0:
            # bilinear value noise of N(0, 1) lattice values has a std of 2/3 midway
            rng = np.random.default_rng([seed, 0x7E47])
            self._lattice = (rng.standard_normal((_LATTICE, _LATTICE)) * 1.5
                             * track.texture_level).astype(np.float32)
        self._plain = (self._lattice is None and self._gain is None and self._glare is None
                       and scene.exposure == 0.0)
        self._blank = np.full((params.height, params.width), scene.floor_level, dtype=np.uint8)
        # the pixels whose grey is read (a mask, by default all), summed over every box
        # [0, row) x [0, col): strokes that paint none of them are left out (none where the
        # blur mixes the pixels)
        self._read = None
        if read is not None and scene.exposure == 0.0:
            self._read = cv2.integral(read.astype(np.uint8), sdepth=cv2.CV_32S)
        self._noise = np.empty(self._blank.shape, dtype=np.float32)  # [grey] a frame's

    def _light_gain(self) -> np.ndarray | None:
        sc = self.scene
        if sc.shadow_depth == 0.0 and sc.vignetting == 0.0:
            return None
        gain = np.ones(self._bx.shape, dtype=np.float32)
        if sc.shadow_depth > 0.0:
            ox, oy = self.params.mount_offset
            into = ((self._bx + ox) * math.cos(sc.shadow_angle)
                    + (self._by + oy) * math.sin(sc.shadow_angle)) - sc.shadow_offset  # [m]
            # [1] 0 in the light, 1 in the shadow; smooth over the penumbra
            shade = np.clip(0.5 + into / max(sc.shadow_edge, 1e-9), 0.0, 1.0)
            gain *= 1.0 - sc.shadow_depth * shade * shade * (3.0 - 2.0 * shade)
        if sc.vignetting > 0.0:
            gain *= _vignetting(self._bx, self._by, sc.vignetting)
        return gain

    def _glare_map(self) -> np.ndarray | None:
        sc = self.scene
        if sc.glare_level == 0.0:
            return None
        ox, oy = self.params.mount_offset
        gx, gy = sc.glare_offset
        d2 = (self._bx + ox - gx)**2 + (self._by + oy - gy)**2
        return (sc.glare_level * np.exp(-0.5 * d2 / sc.glare_radius**2)).astype(np.float32)

    def render(self, pose, noise_seed: int | None, twist=(0.0, 0.0, 0.0),
               noise: np.ndarray | None = None) -> np.ndarray:
        """
        Return the image for platform pose (x, y, theta) [m, m, rad].

        Pixel noise if a seed is given, or ``noise``, a seed's drawn already (``pixel_noise``,
        float32 of the image's shape [grey]); twist (global x, y velocity [m/s] and turn rate
        [rad/s]) for the motion blur.
        """
        p, sc = self.params, self.scene
        x, y, theta = pose
        c, s = math.cos(theta), math.sin(theta)
        ox, oy = p.mount_offset
        # floor under the image centre
        centre = np.array([x + c * ox - s * oy, y + s * ox + c * oy])
        image = self._blank.copy()
        self._draw_line(image, centre, c, s)
        out = image if self._plain else self._effects(image, centre, c, s, twist)
        return _noisy(image, out, self._noise, sc.noise_std, noise_seed, noise)

    def _draw_line(self, image: np.ndarray, centre: np.ndarray, c: float, s: float) -> None:
        """
        Draw the track's points in view, in pieces of one polyline and one width each.

        Of each piece only the strokes that reach the image: those of its other points paint
        nothing, and a piece cut short starts with a cap that paints nothing either.
        """
        p = self.params
        rel = self._points - centre
        near = np.flatnonzero(
            (np.einsum('ij,ij->i', rel, rel) <= self._view_radius**2) & self._drawn)
        if near.size < 2:
            return
        # body-frame offsets from the image centre, then pixels (columns to +y, rows to -x)
        rx, ry = rel[near].T
        bx, by = c * rx + s * ry, -s * rx + c * ry
        uc, vc = p.center
        cols, rows = uc + by / p.metres_per_pixel, vc - bx / p.metres_per_pixel  # [px]
        thickness = self._thickness[near]
        # a stroke from each point to the next where they are neighbours of one polyline and
        # one width, and its box (half the width and the anti-aliasing about it) on the image
        # [px] (one number for a track of one width)
        half = (self._one_width or thickness[:-1]) * 0.5 + _AA_PX
        lo_c, hi_c = np.minimum(cols[:-1], cols[1:]), np.maximum(cols[:-1], cols[1:])
        lo_r, hi_r = np.minimum(rows[:-1], rows[1:]), np.maximum(rows[:-1], rows[1:])
        stroke = ((hi_c >= -half) & (lo_c <= p.width - 1 + half)
                  & (hi_r >= -half) & (lo_r <= p.height - 1 + half))
        if near[-1] - near[0] >= near.size:  # not one run of points
            stroke &= np.diff(near) == 1
        if not self._all_joined:
            stroke &= self._joined[near[:-1]]
        if self._read is not None:
            # and a pixel read in its box
            k = np.flatnonzero(stroke)
            half_k = half if self._one_width else half[k]
            c0 = np.clip(np.floor(lo_c[k] - half_k), 0, p.width - 1).astype(int)
            c1 = np.clip(np.ceil(hi_c[k] + half_k), 0, p.width - 1).astype(int) + 1
            r0 = np.clip(np.floor(lo_r[k] - half_k), 0, p.height - 1).astype(int)
            r1 = np.clip(np.ceil(hi_r[k] + half_k), 0, p.height - 1).astype(int) + 1
            read = self._read
            stroke[k] = read[r1, c1] - read[r0, c1] - read[r1, c0] + read[r0, c0] > 0
        edges = np.zeros(stroke.size + 2, dtype=np.int8)
        edges[1:-1] = stroke
        edges = np.diff(edges)
        firsts, lasts = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # strokes
        if not firsts.size:
            return
        fixed = np.empty((near.size, 1, 2), dtype=np.int32)
        fixed[:, 0, 0] = np.rint(cols * (1 << _SHIFT))  # np.round's, half to even
        fixed[:, 0, 1] = np.rint(rows * (1 << _SHIFT))
        level = int(self.scene.line_level)
        if self._one_width:  # one polyline call, as np.unique would group them
            cv2.polylines(image, [fixed[a:b + 1] for a, b in zip(firsts, lasts)], False, level,
                          self._one_width, cv2.LINE_AA, _SHIFT)
            return
        widths = thickness[firsts]
        for t in np.unique(widths):
            cv2.polylines(image, [fixed[a:b + 1] for a, b, w in zip(firsts, lasts, widths)
                                  if w == t], False, level, int(t), cv2.LINE_AA, _SHIFT)

    def _effects(self, image: np.ndarray, centre: np.ndarray, c: float, s: float,
                 twist) -> np.ndarray:
        """Return the drawn image [grey] with the texture, the light and the blur, as float32."""
        sc = self.scene
        out = image.astype(np.float32)
        if self._lattice is not None:
            # the line's coverage of each pixel, then the textured floor around it
            span = float(sc.floor_level - sc.line_level) or 1.0
            cover = (sc.floor_level - out) / span
            scale = self.track.texture_scale
            wx = ((centre[0] + c * self._bx - s * self._by) / scale).astype(np.float32)
            wy = ((centre[1] + s * self._bx + c * self._by) / scale).astype(np.float32)
            texture = cv2.remap(self._lattice, _wrapped(wx), _wrapped(wy), cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_WRAP)
            out += texture * (1.0 - cover)
        if self._gain is not None:
            out *= self._gain
        if self._glare is not None:
            out += self._glare
        if sc.exposure > 0.0:
            out = self._blur(out, c, s, twist)
        return out

    def _blur(self, image: np.ndarray, c: float, s: float, twist) -> np.ndarray:
        """Smear the image along the floor's motion under its centre over the exposure."""
        p = self.params
        vx, vy, omega = twist
        ox, oy = p.mount_offset
        # the floor point under the image centre moves, seen from the platform, by -(v + w x r)
        ux = -(c * vx + s * vy - omega * oy) * self.scene.exposure  # [m] platform x
        uy = -(-s * vx + c * vy + omega * ox) * self.scene.exposure  # [m] platform y
        du, dv = uy / p.metres_per_pixel, -ux / p.metres_per_pixel  # [px] columns, rows
        half = int(math.ceil(0.5 * max(abs(du), abs(dv))))
        if half == 0:
            return image  # at rest
        size = 2 * half + 1
        kernel = np.zeros((size, size), dtype=np.float32)
        ends = [(half - 0.5 * du, half - 0.5 * dv), (half + 0.5 * du, half + 0.5 * dv)]
        a, b = (tuple(int(round(v * (1 << _SHIFT))) for v in e) for e in ends)
        cv2.line(kernel, a, b, 1.0, 1, cv2.LINE_AA, _SHIFT)
        return cv2.filter2D(image, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REPLICATE)


def _wrapped(w: np.ndarray) -> np.ndarray:
    """
    Return float32 lattice coordinates ``w`` [grains] modulo _LATTICE, as np.mod gives them.

    In [0, _LATTICE], in place: w less _LATTICE times floor(w / _LATTICE), which is exact
    where the remainder is a float32 and rounded once where it is not (a remainder just
    below _LATTICE: np.mod's float32 fmod plus _LATTICE); _LATTICE added to what the
    division's underflow leaves negative. np.mod's floor division costs 20x this.
    """
    period = np.float32(_LATTICE)
    w -= np.floor(w / period) * period
    w += (w < 0) * period
    return w


def _vignetting(dx: np.ndarray, dy: np.ndarray, share: float) -> np.ndarray:
    """
    Return the vignetting's gain [1] at offsets dx, dy from the image centre.

    The light falls off by ``share`` [1] times (r / r_max)^2.
    """
    r2 = dx**2 + dy**2
    return 1.0 - share * r2 / r2.max()


def pixel_noise(noise: np.ndarray, noise_seed: int, noise_std: float) -> np.ndarray:
    """Draw the pixel noise [grey] of ``noise_seed`` into ``noise`` (float32) and return it."""
    cv2.setRNGSeed(noise_seed)  # OpenCV's generator: 10x faster than numpy's normals here
    cv2.randn(noise, 0.0, noise_std)
    return noise


def _noisy(image: np.ndarray, out: np.ndarray, noise: np.ndarray, noise_std: float,
           noise_seed: int | None, drawn: np.ndarray | None = None) -> np.ndarray:
    """
    Return the mono8 frame of ``out`` [grey] with the pixel noise of ``noise_seed`` added.

    ``out`` is ``image`` (mono8) itself, or float32 (the light on it); the noise is drawn
    into ``noise`` (float32, the image's shape [grey]), or was (``drawn``); rounded half to
    even, saturated.
    """
    if drawn is None and noise_seed is not None and noise_std > 0:
        drawn = pixel_noise(noise, noise_seed, noise_std)
    if drawn is not None:
        # the sum in float32, rounded half to even and saturated to 0..255
        return cv2.add(drawn, out, dtype=cv2.CV_8U)
    if out is image:
        return image
    np.rint(out, out=out)
    return np.clip(out, 0, 255).astype(np.uint8)


def floor_grid(camera: CameraParams, resolution: float,
               reach: float) -> tuple[CameraParams, np.ndarray, np.ndarray]:
    """
    Return the floor grid a pinhole camera's view is rendered on, and where each pixel looks.

    The grid is an ideal camera (rows to the platform's back, columns to its left,
    ``resolution`` [m/px] apart) over the floor points that the camera's pixels see within
    ``reach`` [m] of the platform centre, _MARGIN px beyond them; with it the grid column and
    row [px] of every pixel's floor point (float32 (height, width), -1 where the pixel sees no
    floor within reach: above the horizon, or beyond). ConfigError: camera.render_range when
    no pixel sees the floor within it, camera.render_resolution for a grid of more than
    _GRID_MAX px a side.
    """
    rows, cols = np.mgrid[0:camera.height, 0:camera.width]
    x, y = camera.pixel_to_body(cols, rows)  # [m] NaN above the horizon
    seen = np.hypot(x, y) <= reach
    if not seen.any():
        raise ConfigError('camera.render_range',
                          f'no pixel sees the floor within {reach:g} m of the platform centre')
    (x0, x1), (y0, y1) = (x[seen].min(), x[seen].max()), (y[seen].min(), y[seen].max())  # [m]
    width = int(math.ceil((y1 - y0) / resolution)) + 1 + 2 * _MARGIN  # [px]
    height = int(math.ceil((x1 - x0) / resolution)) + 1 + 2 * _MARGIN  # [px]
    if max(width, height) > _GRID_MAX:
        raise ConfigError(
            'camera.render_resolution', f'the floor in view takes a grid of {width}x{height} '
            f'px, over {_GRID_MAX} a side (a coarser one, or a shorter camera.render_range)')
    grid = CameraParams(width, height, resolution, (0.5 * (x0 + x1), 0.5 * (y0 + y1)),
                        camera.line_width)
    u, v = grid.body_to_pixel(x, y)
    return (grid, np.where(seen, u, -1.0).astype(np.float32),
            np.where(seen, v, -1.0).astype(np.float32))


def _read_by(grid_map: np.ndarray, grid: CameraParams) -> np.ndarray:
    """
    Return the mask of the floor grid's pixels that cv2.remap's bilinear reads through a map.

    ``grid_map``: the map's integer grid columns and rows (CV_16SC2: the pixel left of and
    above each sample point), whose four pixels the remap weighs.
    """
    read = np.zeros((grid.height, grid.width), dtype=bool)
    cols, rows = grid_map[..., 0].ravel().astype(int), grid_map[..., 1].ravel().astype(int)
    for dc in (0, 1):
        for dr in (0, 1):
            c, r = cols + dc, rows + dr
            inside = (c >= 0) & (c < grid.width) & (r >= 0) & (r < grid.height)
            read[r[inside], c[inside]] = True
    return read


class ProjectedCamera:
    """
    Renders a pinhole camera's mono8 image: the floor in its view, seen through its model.

    The ideal camera (``CameraModel``) renders the floor on the floor grid (``floor_grid``:
    ``resolution`` [m/px], up to ``reach`` [m] from the platform centre) with the track, its
    texture, the shadow, the glare and the motion blur (the floor's motion under the grid's
    centre); each pixel takes the grey of its floor point from it (cv2.remap, bilinear; the
    map is computed once: the camera is fixed to the platform), the floor's grey where it
    sees no floor within reach. The vignetting and the pixel noise are the camera's, over
    its image: the noise of a seed is the ideal camera's draw of that seed.
    """

    def __init__(self, params: CameraParams, path: ReferencePath, scene: Scene,
                 track: TrackFeatures = TrackFeatures(), seed: int = 0,
                 resolution: float = default_of('camera.render_resolution'),
                 reach: float = default_of('camera.render_range')):
        self.params, self.scene = params, scene
        self.grid, cols, rows = floor_grid(params, resolution, reach)
        self._map, self._fraction = cv2.convertMaps(cols, rows, cv2.CV_16SC2)  # fixed point
        self.floor = CameraModel(
            self.grid, path, replace(scene, noise_std=0.0, vignetting=0.0), track, seed,
            _read_by(self._map, self.grid))
        self._noise = np.empty((params.height, params.width), dtype=np.float32)  # [grey]
        self._gain = None  # [1] per pixel: the vignetting
        if scene.vignetting > 0.0:
            v, u = np.mgrid[0:params.height, 0:params.width].astype(np.float32)
            uc, vc = params.center
            self._gain = _vignetting(u - uc, v - vc, scene.vignetting)

    def render(self, pose, noise_seed: int | None, twist=(0.0, 0.0, 0.0),
               noise: np.ndarray | None = None) -> np.ndarray:
        """Return the image for platform pose (x, y, theta) [m, m, rad], as CameraModel's."""
        floor = self.floor.render(pose, None, twist)
        image = cv2.remap(floor, self._map, self._fraction, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=self.scene.floor_level)
        out = image if self._gain is None else image * self._gain
        return _noisy(image, out, self._noise, self.scene.noise_std, noise_seed, noise)


def camera_model(p: dict, path: ReferencePath) -> CameraModel | ProjectedCamera:
    """Return the renderer of the parameters' camera (camera.*, track.*) on ``path``."""
    params = CameraParams.from_params(p)
    scene, track = Scene.from_params(p), TrackFeatures.from_params(p)
    if params.ideal:
        return CameraModel(params, path, scene, track, p['run.seed'])
    return ProjectedCamera(params, path, scene, track, p['run.seed'],
                           p['camera.render_resolution'], p['camera.render_range'])


def check_encoding(encoding: str, width: int) -> None:
    """Raise a ConfigError naming camera.encoding for a yuv422_yuy2 camera of an odd width."""
    if encoding == 'yuv422_yuy2' and width % 2:
        raise ConfigError(
            'camera.encoding', f'yuv422_yuy2 needs an even camera.width, got {width} px')


def encoded(image: np.ndarray, encoding: str) -> np.ndarray:
    """
    Return a grey image [grey] as a camera of ``encoding`` gives it: every channel the grey.

    (height, width) for mono8 and mono16 (times 257: 255 is 65535), else (height, width,
    channels): alpha opaque, yuv422_yuy2's U and V neutral.
    """
    if encoding == 'mono8':
        return image
    if encoding == 'mono16':
        return image.astype(np.uint16) * np.uint16(_GREY16)
    channels = ENCODINGS[encoding][0]
    out = np.empty((*image.shape, channels), dtype=np.uint8)
    out[...] = _CHROMA if encoding == 'yuv422_yuy2' else image[..., None]
    if encoding == 'yuv422_yuy2':
        out[..., 0] = image
    elif channels == 4:
        out[..., 3] = _OPAQUE
    return out


def compressed(image: np.ndarray, encoding: str, codec: str, quality: int) -> tuple[bytes, str]:
    """
    Return a grey image [grey] compressed as image_transport's compressed plugin does it.

    The bytes and their format ('bgr8; jpeg compressed bgr8'): the mono encodings as mono8,
    the others as bgr8; JPEG at ``quality`` [1] (1 to 100), or PNG.
    """
    plain = 'mono8' if ENCODINGS[encoding][0] == 1 else 'bgr8'
    flags = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if codec == 'jpeg' else []
    _, data = cv2.imencode(f'.{codec}', encoded(image, plain), flags)
    return data.tobytes(), f'{encoding}; {codec} compressed {plain}'


def magnetic_field(theta: float, horizontal: float, vertical: float,
                   slope: tuple[float, float] = (0.0, 0.0),
                   hard_iron: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float, float]:
    """
    Return Earth's field [T] in the platform frame at heading theta; north is the global +y.

    ``slope``: the floor's gradient (dh/dx, dh/dy) under the platform [1], which tilts the
    platform and with it the compass (the CMPS03 is not tilt-compensated): its x and y axes
    rise by the slope along them, so that they pick up the vertical field, some 2 deg of
    heading a degree of slope here. ``hard_iron`` [T]: a field fixed to the platform (x, y),
    which the compass adds to Earth's: a heading error of the classic one-cycle deviation.
    """
    c, s = math.cos(theta), math.sin(theta)
    rise_x = c * slope[0] + s * slope[1]  # [1] the slope along the platform's x axis
    rise_y = c * slope[1] - s * slope[0]  # [1] and along its y axis
    return ((horizontal * s + vertical * rise_x) / math.sqrt(1.0 + rise_x * rise_x)
            + hard_iron[0],
            (horizontal * c + vertical * rise_y) / math.sqrt(1.0 + rise_y * rise_y)
            + hard_iron[1],
            vertical - horizontal * slope[1])


def encoder_angle(angle: float, counts_per_rev: int) -> float:
    """
    Return the wheel angle [rad] an incremental encoder reports.

    Whole counts times 2 pi / counts.
    """
    return math.floor(angle * counts_per_rev / (2.0 * math.pi)) * (2.0 * math.pi / counts_per_rev)
