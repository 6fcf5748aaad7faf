"""
``omp-animate RUN --out FILE.gif|FILE.mp4``: a run you can watch.

RUN is what omp-plot takes (a run folder, a bag folder or .mcap file, a trajectory.csv). On
the left the track and the platform drawn to scale (the body, the three wheels turned to
their drive directions, the heading, the camera's footprint) and the trail it left; on the
right the camera's frame with the points A, M, B the detector found (a bag's
/camera/image_raw and /camera/line_points; a CSV has none) and the errors over the paper's
experimental bands (each error divided by its band: the bands are at +-1). ``--speedup X``
plays X seconds of the run a second of the video at ``--fps``; a progress bar on stderr.
GIF is written by Pillow (matplotlib's own dependency); MP4 needs ffmpeg on the PATH.

The video is written to a hidden sibling of FILE and renamed to FILE once complete: an
interrupted run (Ctrl-C) leaves nothing, says so in one line and exits with status 130. Bad
input prints one line and exits with status 2 before anything is drawn: an existing FILE
(``--overwrite`` replaces it), a FILE through a file or in no folder, ``--fps`` outside 1 to
60, ``--speedup`` outside 0.1 to 1000, or a video of more than 20000 frames.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import sys

try:
    import matplotlib
except ModuleNotFoundError:  # the extra [studies]
    from omp_control.registry import MissingExtra
    raise MissingExtra('figures', 'they need matplotlib') from None

matplotlib.use('Agg')  # files only, no display
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from omp_bag.reader import BagReader  # noqa: E402
from omp_cli.api.command import (  # noqa: E402
    add_out_file, checked_file, command, EXIT_INTERRUPTED, finite, Parser)
from omp_cli.api.progress import ProgressBar  # noqa: E402
from omp_cli.api.recorded_run import load_run, resolve  # noqa: E402
from omp_control.config import load_config, SimConfig  # noqa: E402
from omp_control.errors import ConfigError  # noqa: E402
from omp_control.model import drive_directions, wheel_positions  # noqa: E402
from omp_perception.camera import CameraParams  # noqa: E402
from omp_ros import topics  # noqa: E402
from omp_ros.msgs import decode, image_from_msg, stamp_ns  # noqa: E402
from omp_sim.metrics import PAPER  # noqa: E402
from omp_sim.trajectory import Trajectory  # noqa: E402

WRITERS = {'.gif': 'pillow', '.mp4': 'ffmpeg'}
TRAIL = 0.0  # [s] of trail kept: 0 keeps it all
BODY = (0.78, 0.78, 0.82)  # the platform's colour, drawn over the track and the trail
FPS = (1.0, 60.0)  # [frames/s] the frame rates taken (players show no more than 60)
SPEEDUP = (0.1, 1000.0)  # [1] the run's seconds a second of video taken
MAX_FRAMES = 20000  # [frames] a video at most (some minutes of drawing and an hour at 10 fps)


@dataclass
class Camera:
    """The recorded camera frames and detected points, by run time [s]."""

    t: np.ndarray  # [s] (n,)
    images: list  # (height, width) uint8 each
    points: dict  # frame time -> (3, 2) [px] A, M, B (absent: no line)

    def at(self, t: float):
        """Return the latest frame at or before t and its points (None, None: none yet)."""
        i = int(np.searchsorted(self.t, t + 1e-9, side='right')) - 1
        if i < 0:
            return None, None
        return self.images[i], self.points.get(float(self.t[i]))


def camera_frames(reader: BagReader, cfg: SimConfig, times: np.ndarray) -> Camera:
    """Read the frames nearest before each animation time (only those) and their points."""
    start = round(cfg.params['run.clock_start'] * 1e9)
    wanted = set()
    stamps = []
    for m in reader.messages([topics.IMAGE]):
        stamps.append((stamp_ns(decode(m).header.stamp) - start) * 1e-9)
    stamps = np.array(sorted(stamps))
    for t in times:
        i = int(np.searchsorted(stamps, t + 1e-9, side='right')) - 1
        if i >= 0:
            wanted.add(float(stamps[i]))
    images, points = {}, {}
    for m in reader.messages([topics.IMAGE, topics.LINE_POINTS]):
        msg = decode(m)
        t = (stamp_ns(msg.header.stamp) - start) * 1e-9
        if t not in wanted:
            continue
        if m.topic == topics.IMAGE:
            images[t] = np.array(image_from_msg(msg))
        elif msg.polygon.points:
            points[t] = np.array([(p.x, p.y) for p in msg.polygon.points])
    t = np.array(sorted(images))
    return Camera(t, [images[k] for k in t], points)


def body_outline(pose, platform, camera: CameraParams):
    """Return the platform's parts at ``pose``: wheel rectangles and the camera footprint."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    wheels = []
    for p, d in zip(wheel_positions(platform.L) @ R.T + (x, y), drive_directions(theta)):
        along, across = np.asarray(d), np.array([-d[1], d[0]])
        half = platform.r * along + 0.01 * across  # a wheel 2r long and 2 cm wide
        corner = p - half
        wheels.append((corner, math.degrees(math.atan2(d[1], d[0]))))
    footprint = camera.footprint() @ R.T + (x, y)
    return wheels, footprint


class Animator:
    """The figure of a run and how frame i of it is drawn; ``drawn`` records each pose drawn."""

    def __init__(self, result: Trajectory, cfg: SimConfig, times: np.ndarray,
                 camera: Camera | None):
        self.result, self.cfg, self.times, self.camera = result, cfg, times, camera
        self.platform = cfg.plant_platform
        self.cam_params = CameraParams.from_params(cfg.params)
        self.drawn: list[tuple[float, float, float]] = []
        cols = result.columns
        self.fig = plt.figure(figsize=(10, 5.6))
        grid = self.fig.add_gridspec(2, 2, width_ratios=(1.15, 1))
        self.ax = self.fig.add_subplot(grid[:, 0])
        g = cfg.path.sample(np.linspace(0.0, cfg.path.length, 600))
        self.ax.plot(g.x, g.y, 'k-', lw=2.5, alpha=0.8, label='track')
        span = np.concatenate([g.x, cols['x']]), np.concatenate([g.y, cols['y']])
        margin = 0.05 + self.platform.L
        self.ax.set(xlim=(span[0].min() - margin, span[0].max() + margin),
                    ylim=(span[1].min() - margin, span[1].max() + margin), aspect='equal',
                    xlabel='x [m]', ylabel='y [m]')
        (self.trail,) = self.ax.plot([], [], 'C0-', lw=1, label='trail')
        self.body = Circle((0, 0), self.platform.L, fc=BODY, ec='0.3', zorder=2.5)
        self.ax.add_patch(self.body)
        self.wheels = [Rectangle((0, 0), 2 * self.platform.r, 0.02, fc='0.1', zorder=3)
                       for _ in range(3)]
        for w in self.wheels:
            self.ax.add_patch(w)
        self.footprint = Polygon(np.zeros((4, 2)), closed=True, fill=False, ec='C2', lw=1.2,
                                 label="camera's footprint", zorder=3)
        self.ax.add_patch(self.footprint)
        (self.heading,) = self.ax.plot([], [], 'C1-', lw=2, zorder=3)
        self.ax.legend(loc='upper right', fontsize=7)
        self.title = self.ax.set_title('')
        self.ax_cam = self.fig.add_subplot(grid[0, 1])
        self.ax_cam.set(xticks=[], yticks=[], title='camera (A, M, B found)')
        blank = np.zeros((self.cam_params.height, self.cam_params.width), np.uint8)
        self.image = self.ax_cam.imshow(blank, cmap='gray', vmin=0, vmax=255)
        (self.points,) = self.ax_cam.plot([], [], 'o', color='C3', ms=4)
        if camera is None:
            self.ax_cam.text(0.5, 0.5, 'no camera frames in a CSV', ha='center', va='center',
                             transform=self.ax_cam.transAxes, color='w')
        self.ax_err = self.fig.add_subplot(grid[1, 1])
        band = PAPER['error_band']
        t = result.t
        for name, b, label in (('e_x', band['x_m'], 'e_x / 2.96 mm'),
                               ('e_y', band['y_m'], 'e_y / 2.17 mm'),
                               ('e_theta', band['theta_rad'], 'e_theta / 2.89 deg')):
            self.ax_err.plot(t, cols[name] / b, lw=0.8, label=label)
        for sign in (-1, 1):
            self.ax_err.axhline(sign, color='C3', ls='--', lw=1)
        self.now = self.ax_err.axvline(0.0, color='k', lw=0.8)
        self.ax_err.set(xlim=(t[0], t[-1]), ylim=(-3, 3), xlabel='t [s]',
                        ylabel="error / the paper's band")
        self.ax_err.legend(fontsize=7, loc='upper right')
        self.fig.tight_layout()

    def pose_at(self, t: float):
        r = self.result
        theta = np.unwrap(r.columns['theta'])
        return (float(np.interp(t, r.t, r.columns['x'])), float(np.interp(t, r.t, r.columns['y'])),
                float(np.interp(t, r.t, theta)))

    def draw(self, i: int):
        """Draw frame i (run time times[i]); return the artists."""
        t = float(self.times[i])
        x, y, theta = self.pose_at(t)
        self.drawn.append((x, y, theta))
        r = self.result
        keep = (r.t <= t) & ((r.t >= t - TRAIL) if TRAIL else True)
        self.trail.set_data(r.columns['x'][keep], r.columns['y'][keep])
        self.body.center = (x, y)
        wheels, footprint = body_outline((x, y, theta), self.platform, self.cam_params)
        for patch, (corner, angle) in zip(self.wheels, wheels):
            patch.set_xy(corner)
            patch.set_angle(angle)
        self.footprint.set_xy(footprint)
        self.heading.set_data([x, x + self.platform.L * math.cos(theta)],
                              [y, y + self.platform.L * math.sin(theta)])
        self.title.set_text(f't = {t:6.1f} s')
        self.now.set_xdata([t, t])
        if self.camera is not None:
            image, points = self.camera.at(t)
            if image is not None:
                self.image.set_data(image)
            self.points.set_data(*(points.T if points is not None else ([], [])))
        return [self.trail, self.body, *self.wheels, self.footprint, self.heading, self.image,
                self.points, self.now, self.title]


def within(low: float, high: float):
    """Return an option type taking a finite number in [low, high]."""
    def number(text: str) -> float:
        value = finite(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'must be in [{low:g}, {high:g}], got {text!r}')
        return value
    return number


def frame_times(result: Trajectory, speedup: float, fps: float) -> np.ndarray:
    """Return the run times [s] of the frames: speedup s of the run a second at fps."""
    step = speedup / fps
    frames = math.floor((result.t[-1] - result.t[0]) / step + 1e-9) + 1
    if frames > MAX_FRAMES:
        raise ConfigError('--speedup', f'{frames} frames at {speedup:g}x and {fps:g} fps (at most '
                          f'{MAX_FRAMES}): raise --speedup or lower --fps')
    return np.arange(result.t[0], result.t[-1] + 1e-9, step)


def animate(args) -> int:
    data, run_folder = resolve(Path(args.run))
    # the video of a run may go into its own folder, not into another's
    out = checked_file('--out', Path(args.out), args.overwrite, of_run=run_folder)
    writer_name = WRITERS.get(out.suffix.lower())
    if writer_name is None:
        raise ConfigError('--out', f'{out.name}: the video must be .gif or .mp4')
    if not animation.writers.is_available(writer_name):
        raise ConfigError('--out', f'{out.suffix} needs {writer_name}, which is not installed')
    if not out.parent.is_dir():
        raise ConfigError('--out', f'{out.parent} is not a folder')
    cfg = load_config(args.config or [run_folder / 'params.yaml'])
    result = load_run(data, cfg, 'omp-animate')
    times = frame_times(result, args.speedup, args.fps)
    camera = None if data.suffix == '.csv' else camera_frames(BagReader(data), cfg, times)
    animator = Animator(result, cfg, times, camera)
    bar = ProgressBar('omp-animate')
    movie = animation.FuncAnimation(animator.fig, animator.draw, frames=len(times), blit=False)
    partial = out.with_name(f'.{out.stem}.partial{out.suffix}')  # the writer goes by its suffix
    try:
        movie.save(partial, writer=animation.writers[writer_name](fps=args.fps),
                   progress_callback=lambda i, n: bar((i + 1) / n))
        os.replace(partial, out)
    except KeyboardInterrupt:
        print('omp-animate: interrupted, nothing written', file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        partial.unlink(missing_ok=True)
        plt.close(animator.fig)
    print(f'wrote {out}: {len(times)} frames, {args.speedup:g}x at {args.fps:g} fps')
    return 0


def parser() -> Parser:
    """Return the command's argument parser."""
    parser = Parser(prog='omp-animate', description=__doc__.split('\n\n')[0])
    parser.add_argument('run', metavar='RUN', help='run folder, bag folder, .mcap file or CSV')
    add_out_file(parser, 'the video: .gif or .mp4')
    parser.add_argument('--config', action='append', metavar='FILE',
                        help='parameters file(s) of the run (default: params.yaml of the run)')
    parser.add_argument('--speedup', type=within(*SPEEDUP), default=10.0, metavar='X',
                        help=f'seconds of the run a second of video, {SPEEDUP[0]:g} to '
                        f'{SPEEDUP[1]:g} (default 10)')
    parser.add_argument('--fps', type=within(*FPS), default=10.0, metavar='N',
                        help=f'frames a second of video, {FPS[0]:g} to {FPS[1]:g} (default 10)')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return command('omp-animate', lambda: animate(args))


if __name__ == '__main__':
    sys.exit(main())
