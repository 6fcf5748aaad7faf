"""
The camera on real tracks: every track, each track feature, and the detector's cost per frame.

    .venv/bin/python bench/bench_camera.py [--passes N] [--commit C ...] [--runs N]
                                           [--detector | --render-only] [--docs]

1. Every track configuration of config/ with the camera and compass at 75 ms (the graph's
   components, as test/test_along_track.py runs them), on a plain floor and with every
   feature of config/camera_features.yaml: the largest true errors from 10 s, the frames
   without the line, and the along-track estimate's worst error from 10 s.
2. Each feature alone on the paper's circle (the light-following detector of
   config/camera_features.yaml), and a spur leaving the track either way.
3. The detector per 235 x 121 frame over a lap's frames: the paper's fixed threshold on a
   plain floor, and the light-following one with every feature on (a spur and wider tape
   included), each the best of N passes, beside the camera model's rendering of the same
   frames. Target: <= 0.5 ms a frame with every feature on.
4. The detector of this tree against that of each ``--commit`` (default 88344cd; a git
   worktree of it in a temporary folder, removed after) on the same frames: those of 3 and
   the tilted USB camera's (config/camera_usb_tilted.yaml, its floor grid), each tree's in
   a process of its own, interleaved ``--passes`` times: the best time per frame [ms] of
   each and the commit's over this tree's (the speed-up), where the two detect the same (to
   the bit; a commit that has not the camera model measures another thing).
   Target: 3x over 88344cd.
5. The camera's rendering per frame over the laps of RENDER_LAPS (the paper's, every
   feature of config/camera_features.yaml, the tilted USB camera), this tree's against
   the first ``--commit``'s (a git worktree of it in a temporary folder, removed after):
   each lap run by each tree in a child process, interleaved, ``--runs`` times after one run
   each to warm the caches (numba's), its renderer's CPU time summed over the frames; the
   median per frame [ms] of each and the speed-up (the earlier's time over this one's). Target: 3x.
   A lap the earlier commit cannot run (a camera it does not have) is n/a. Beside them the
   shares of this tree's frame in cv2.polylines (the anti-aliased strokes) and cv2.randn
   (the pixel noise's normals): the two that bound it, as the same frames need the same
   strokes and the same normals.

--detector: only 3 and 4. --render-only: only 5. --docs: the tables also into
docs/tracks.md.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import math
import os
from pathlib import Path
import pickle
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from omp_cli.api.command import count, Parser  # noqa: E402
from omp_control.config import config_from_parameters, load_config  # noqa: E402
from omp_perception.camera import CameraParams  # noqa: E402
from omp_perception.line_detector import DetectorParams, LineDetector  # noqa: E402
from omp_perception.noise import seed_for  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.metrics import trajectory_summary  # noqa: E402
from omp_sim.sensors import CameraModel, Scene, TrackFeatures  # noqa: E402
from table import markdown_table, print_table, what_table, write_results  # noqa: E402

CONFIG = REPO / 'config'
BASE = [CONFIG / 'paper_circle.yaml', CONFIG / 'paper_experiment.yaml']
FEATURES = CONFIG / 'camera_features.yaml'
#: the laps whose frames part 5 renders: the configuration files and the simulated duration [s]
RENDER_LAPS = {
    "the paper's lap": (['paper_circle.yaml', 'paper_experiment.yaml'], None),
    'every feature': (['paper_circle.yaml', 'paper_experiment.yaml', 'camera_features.yaml'],
                      None),
    'the tilted USB camera': (['paper_circle.yaml', 'paper_experiment.yaml',
                               'camera_usb_tilted.yaml'], 30.0),
}
RENDER_TARGET = 3.0  # [1] the speed-up asked of the rendering
#: run in a child process with a tree's code: one lap of the components, the CPU time of the
#: camera's outermost render calls (a pinhole camera's calls the ideal one's) summed, and of
#: the cv2 calls that bound it: the anti-aliased strokes and the pixel noise's normals
RENDER_CHILD = """
import sys, time
import cv2
from omp_control.config import load_config
from omp_sim import components, sensors
files, duration = sys.argv[1].split(','), float(sys.argv[2])
cfg = load_config(files)
if duration > 0:
    cfg = cfg.with_overrides(duration=duration)
spent, frames, depth = [0.0], [0], [0]
def timed(render):
    def wrapper(self, *args, **kwargs):
        depth[0] += 1
        t0 = time.thread_time()
        try:
            return render(self, *args, **kwargs)
        finally:
            depth[0] -= 1
            if not depth[0]:
                spent[0] += time.thread_time() - t0
                frames[0] += 1
    return wrapper
for cls in vars(sensors).values():
    if isinstance(cls, type) and 'render' in vars(cls):
        cls.render = timed(cls.render)
inner = {}
def counted(name, call):
    inner[name] = 0.0
    def wrapper(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return call(*args, **kwargs)
        finally:
            inner[name] += time.thread_time() - t0
    return wrapper
cv2.polylines, cv2.randn = counted('polylines', cv2.polylines), counted('randn', cv2.randn)
components.simulate_components(cfg)
print(inner['polylines'] / spent[0], inner['randn'] / spent[0], spent[0] / frames[0])
"""
TILTED = CONFIG / 'camera_usb_tilted.yaml'
TARGET = 3.0  # [1] the detector's speed-up asked over 88344cd
#: A tree's detector timed over pickled frames in a process of its own (argv: the frames'
#: file, the case, the passes): it prints the best time per frame [s] and its detections
TIMER = """
import math, pickle, sys, time
from omp_perception.camera import CameraParams
from omp_perception.line_detector import DetectorParams, LineDetector
cases = pickle.load(open(sys.argv[1], 'rb'))
p, images = cases[sys.argv[2]]
best = math.inf
for _ in range(int(sys.argv[3])):
    detector = LineDetector(DetectorParams.from_params(p), CameraParams.from_params(p))
    t0 = time.process_time()
    for image in images:
        detector.track(image)
    best = min(best, (time.process_time() - t0) / len(images))
detector = LineDetector(DetectorParams.from_params(p), CameraParams.from_params(p))
print(repr(best), repr([detector.track(image) for image in images]))
"""
TRACKS = ['circle', 'circle_cw', 'line', 'sinusoid', 'figure_eight', 'waypoints',
          'waypoints_open']
AFTER = 10.0  # [s] errors from here on
#: each feature alone, on top of the light-following detector (the levels of camera_features)
ALONE = {
    'plain floor': {},
    'tape 25 mm every other 30 cm': {'track.section_width': 0.025, 'track.section_length': 0.3},
    'floor texture 10 grey': {'track.texture_level': 10.0, 'track.texture_scale': 0.004},
    "platform's shadow 35 %": {'camera.shadow_depth': 0.35},
    'glare 60 grey': {'camera.glare_level': 60.0},
    'vignetting 20 %': {'camera.vignetting': 0.2},
    'motion blur 10 ms': {'camera.exposure': 0.01},
    'spur 23 deg to the left': {'track.branch_at': 0.7, 'track.branch_angle': 0.4,
                                'track.branch_length': 0.15},
    'spur 23 deg to the right': {'track.branch_at': 0.7, 'track.branch_angle': -0.4,
                                 'track.branch_length': 0.15},
}
OFF = {'track.section_width': 0.0, 'track.texture_level': 0.0, 'camera.shadow_depth': 0.0,
       'camera.glare_level': 0.0, 'camera.vignetting': 0.0, 'camera.exposure': 0.0,
       'track.branch_length': 0.0}


def run(files, overrides: dict) -> tuple:
    """Return (errors from AFTER [m, m, rad], frames without the line, along-track error [m])."""
    cfg = config_from_parameters({**load_config(files).params, **overrides})
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= AFTER]).max(axis=0)
    lost = int((r.columns['line_found'] == 0).sum())
    return err, lost, trajectory_summary(r, cfg.params)['along_track_error_max_m'], cfg.duration


def track_case(args):
    name, featured = args
    files = BASE + ([FEATURES] if featured else [])
    if name != 'circle':
        files.append(CONFIG / f'track_{name}.yaml')
    return (name, featured) + run(files, {})


def feature_case(name):
    return (name,) + run(BASE + [FEATURES], {**OFF, **ALONE[name]})


def frames(featured: bool, n: int = 200):
    """Return (camera model, poses, twists) of n frames along the circle, 2 mm beside it."""
    p = load_config(BASE + ([FEATURES] if featured else [])).params
    if featured:
        p = {**p, 'track.branch_at': 0.3, 'track.branch_length': 0.15,
             'track.section_length': 0.15}
    cam = CameraParams.from_params(p)
    model = CameraModel(cam, config_from_parameters(p).path, Scene.from_params(p),
                        TrackFeatures.from_params(p), p['run.seed'])
    s = np.linspace(0.0, 0.6, n)
    poses = [(0.302 * math.cos(a), 0.302 * math.sin(a), a + math.pi / 2 + 0.01) for a in s / 0.3]
    twists = [(-0.0127 * math.sin(a), 0.0127 * math.cos(a), 0.0127 / 0.3) for a in s / 0.3]
    return p, cam, model, poses, twists


def per_frame(fn, items, passes: int) -> float:
    """Return the best of ``passes`` passes of fn over items, per item [ms]."""
    best = math.inf
    for _ in range(passes):
        t0 = time.perf_counter()
        for item in items:
            fn(item)
        best = min(best, (time.perf_counter() - t0) / len(items))
    return best * 1e3


def tilted_frames(n: int = 200):
    """Return (parameters, images) of n frames of the tilted USB camera along the circle."""
    p = load_config(BASE + [TILTED]).params
    model = CameraModel(CameraParams.from_params(p), config_from_parameters(p).path,
                        Scene.from_params(p), TrackFeatures.from_params(p), p['run.seed'])
    s = np.linspace(0.0, 0.6, n)
    poses = [(0.302 * math.cos(a), 0.302 * math.sin(a), a + math.pi / 2 + 0.01) for a in s / 0.3]
    return p, [model.render(q, seed_for(1, 1, k)) for k, q in enumerate(poses)]


def detector_of(tree: Path, frames_file: Path, case: str, passes: int) -> tuple[float, str]:
    """Return ``tree``'s detector's best process time per frame [s] of a case, and its output."""
    out = subprocess.run(
        [sys.executable, '-c', TIMER, str(frames_file), case, str(passes)], cwd=tree,
        env={**os.environ, 'PYTHONPATH': str(tree)}, check=True, capture_output=True,
        text=True, timeout=1800).stdout
    best, detections = out.split(' ', 1)
    return float(best), detections


def against_commits(cases: dict, commits: list[str], passes: int) -> list[tuple[str, str, str]]:
    """Time this tree's detector and each commit's on the cases' frames, interleaved."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        frames_file = Path(tmp) / 'frames.pickle'
        frames_file.write_bytes(pickle.dumps(cases))
        trees = {'this tree': REPO}
        for commit in commits:
            trees[commit] = Path(tmp) / f'base-{commit}'
            subprocess.run(['git', '-C', str(REPO), 'worktree', 'add', '--detach', '--quiet',
                            str(trees[commit]), commit], check=True, timeout=300)
        try:
            best = {(name, case): (math.inf, '') for name in trees for case in cases}
            for _ in range(passes):  # interleaved: the machine's load falls on each alike
                for case in cases:
                    for name, tree in trees.items():
                        t, out = detector_of(tree, frames_file, case, 3)
                        best[name, case] = (min(t, best[name, case][0]), out)
        finally:
            for commit in commits:
                subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force',
                                str(trees[commit])], check=True, timeout=300)
    for case in cases:
        t, out = best['this tree', case]
        rows.append((f'detector, {case}, this tree', f'{t * 1e3:.3f} ms', ''))
        for commit in commits:
            t0, out0 = best[commit, case]
            rows.append((f'  {commit}', f'{t0 * 1e3:.3f} ms', ''))
            rows.append((f'  speed-up over {commit}',
                         f'{t0 / t:.2f}x' if out0 == out else 'detects otherwise',
                         f'>= {TARGET:g}x' if commit == '88344cd' else ''))
    return rows


def tables() -> tuple[list, list]:
    """Print and return the rows of 1 (every track) and 2 (each feature alone)."""
    with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
        tracks = list(pool.map(track_case, [(t, f) for t in TRACKS for f in (False, True)]))
        alone = list(pool.map(feature_case, ALONE))
    print(f'camera and compass at 75 ms; errors and along-track error from {AFTER:g} s')
    print(f"{'track':<16} {'floor':<9} {'run [s]':>7} {'e_x [mm]':>9} {'e_y [mm]':>9} "
          f"{'e_th [deg]':>10} {'lost':>5} {'along [mm]':>10}")
    track_rows = []
    for name, featured, err, lost, along, duration in tracks:
        row = [name, 'features' if featured else 'plain', f'{duration:g}',
               f'{err[0] * 1e3:.3f}', f'{err[1] * 1e3:.3f}', f'{math.degrees(err[2]):.3f}',
               str(lost), f'{along * 1e3:.1f}']
        track_rows.append(row)
        print(f'{row[0]:<16} {row[1]:<9} {row[2]:>7} {row[3]:>9} {row[4]:>9} {row[5]:>10} '
              f'{row[6]:>5} {row[7]:>10}')
    print()
    print('each feature alone on the circle, light-following detector')
    print(f"{'feature':<30} {'e_x [mm]':>9} {'e_y [mm]':>9} {'e_th [deg]':>10} {'lost':>5}")
    alone_rows = []
    for name, err, lost, _, _ in alone:
        row = [name, f'{err[0] * 1e3:.3f}', f'{err[1] * 1e3:.3f}', f'{math.degrees(err[2]):.3f}',
               str(lost)]
        alone_rows.append(row)
        print(f'{row[0]:<30} {row[1]:>9} {row[2]:>9} {row[3]:>10} {row[4]:>5}')
    print()
    return track_rows, alone_rows


def render_time(tree: Path, lap: str) -> tuple[float, float, float] | None:
    """
    Return the CPU time [s] of a frame of ``lap`` by ``tree``'s renderer (None: no such lap).

    With the shares [1] of it in cv2.polylines and cv2.randn.
    """
    files, duration = RENDER_LAPS[lap]
    argv = [sys.executable, '-c', RENDER_CHILD, ','.join(f'config/{f}' for f in files),
            str(duration or 0.0)]
    done = subprocess.run(argv, cwd=tree, env={**os.environ, 'PYTHONPATH': str(tree)},
                          capture_output=True, text=True, timeout=1800)
    if done.returncode:
        return None
    polylines, randn, per_frame = (float(v) for v in done.stdout.split()[-3:])
    return per_frame, polylines, randn


def render_rows(commit: str, runs: int) -> list[tuple[str, str, str]]:
    """Time the rendering of every lap by this tree and ``commit``'s, interleaved; the rows."""
    with tempfile.TemporaryDirectory(prefix='bench_camera-') as tmp:
        base = Path(tmp) / f'base-{commit}'
        subprocess.run(['git', '-C', str(REPO), 'worktree', 'add', '--detach', '--quiet',
                        str(base), commit], check=True, timeout=300)
        trees = {'this tree': REPO, commit: base}
        times = {(lap, name): [] for lap in RENDER_LAPS for name in trees}
        try:
            for i in range(runs + 1):  # the first of each warms the caches
                for lap in RENDER_LAPS:
                    for name, tree in trees.items():
                        measured = render_time(tree, lap)
                        if i and measured is not None:
                            times[lap, name].append(measured)
        finally:
            subprocess.run(['git', '-C', str(REPO), 'worktree', 'remove', '--force', str(base)],
                           check=True, timeout=300)
    rows = []
    for lap in RENDER_LAPS:
        now, polylines, randn = (statistics.median(t[j] for t in times[lap, 'this tree'])
                                 for j in range(3))
        before = (statistics.median(t[0] for t in times[lap, commit]) if times[lap, commit]
                  else None)
        rows.append((f'{lap}: this tree, {commit}',
                     f'{now * 1e3:.3f} ms, '
                     + ('n/a' if before is None else f'{before * 1e3:.3f} ms'), ''))
        speed_up = 'n/a' if before is None else f'{before / now:.2f}x'
        rows.append((f'  speed-up over {commit}', speed_up, f'>= {RENDER_TARGET:g}x'))
        rows.append(('  this tree: cv2.polylines, cv2.randn (shares)',
                     f'{polylines:.2f}, {randn:.2f}', ''))
    return rows


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--passes', type=count, default=5, help='timing passes (best is kept)')
    parser.add_argument('--commit', action='append',
                        help='a commit to time the detector against (default 88344cd)')
    parser.add_argument('--runs', type=count, default=2, help='timed laps of each tree (part 5)')
    parser.add_argument('--detector', action='store_true', help="only the detector's cost")
    parser.add_argument('--render-only', action='store_true',
                        help="only the rendering against the first --commit's (part 5)")
    parser.add_argument('--docs', action='store_true', help='also write the tables into docs/')
    args = parser.parse_args()
    if args.docs and (args.detector or args.render_only):
        parser.error('--docs writes every table: not with --detector or --render-only')
    if args.detector and args.render_only:
        parser.error('--detector and --render-only: one or the other')
    commits = args.commit or ['88344cd']
    if args.render_only:
        print_table(f'the camera rendering per frame (CPU) against {commits[0]}',
                    render_rows(commits[0], args.runs))
        return
    if not args.detector:
        track_rows, alone_rows = tables()
    rows = []
    p0, cam0, model0, poses0, twists0 = frames(False)
    p1, cam1, model1, poses1, twists1 = frames(True)
    images0 = [model0.render(q, seed_for(1, 1, k)) for k, q in enumerate(poses0)]
    images1 = [model1.render(q, seed_for(1, 1, k), w)
               for k, (q, w) in enumerate(zip(poses1, twists1))]
    fixed = LineDetector(DetectorParams.from_params(p0), cam0)
    light = LineDetector(DetectorParams.from_params(p1), cam1)
    t_fixed = per_frame(fixed.track, images0, args.passes)
    t_light = per_frame(light.track, images1, args.passes)
    found = sum(light.track(im).found for im in images1)
    rows.append(('detector, fixed threshold, plain floor', f'{t_fixed:.3f} ms', ''))
    rows.append(('detector, following the light, every feature', f'{t_light:.3f} ms',
                 '<= 0.5 ms'))
    rows.append(('  ratio to the fixed threshold', f'{t_light / t_fixed:.2f}', ''))
    rows.append(('  frames with the line found', f'{found} of {len(images1)}', 'all'))
    t_r0 = per_frame(lambda k: model0.render(poses0[k], seed_for(1, 1, k)),
                     range(len(poses0)), args.passes)
    t_r1 = per_frame(lambda k: model1.render(poses1[k], seed_for(1, 1, k), twists1[k]),
                     range(len(poses1)), args.passes)
    rows.append(('camera model, plain floor', f'{t_r0:.3f} ms', ''))
    rows.append(('camera model, every feature', f'{t_r1:.3f} ms', ''))
    print_table(f'camera per frame -- {os.cpu_count()} cores', rows)
    cases = {'fixed threshold, plain floor': (p0, images0),
             'following the light, every feature': (p1, images1),
             'tilted USB camera, floor grid': tilted_frames()}
    compared = against_commits(cases, commits, args.passes)
    print_table(f'the detector per frame against earlier commits, interleaved -- '
                f'{os.cpu_count()} cores', compared)
    if args.detector:
        return
    rendered = render_rows(commits[0], args.runs)
    print_table(f'the camera rendering per frame (CPU) against {commits[0]}', rendered)
    if args.docs:
        errors = ['max e_x [mm]', 'max e_y [mm]', 'max e_theta [deg]', 'frames without the line']
        write_results('tracks.md', 'bench/bench_camera.py', '\n\n'.join([
            f'Every track, errors and the along-track error from {AFTER:g} s:',
            markdown_table(['track', 'floor', 'run [s]', *errors, 'along-track error [mm]'],
                           track_rows),
            'Each feature alone on the circle, the light-following detector:',
            markdown_table(['feature', *errors], alone_rows),
            'Per 235 x 121 frame:',
            what_table(rows),
            'The detector against earlier commits, per frame (process time, best of the '
            'passes):',
            what_table(compared),
            'The camera rendering per frame against an earlier commit (CPU time, median of the '
            'runs):',
            what_table(rendered)]))


if __name__ == '__main__':
    main()
