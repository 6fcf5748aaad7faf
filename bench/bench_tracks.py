"""
The camera loop over curvature and speed: tracks with radii down to 0.13 m, 0.01 to 0.1 m/s.

    .venv/bin/python bench/bench_tracks.py [--duration S] [--docs]

Circles of 0.15, 0.3 and 0.6 m radius, and the sinusoid (4.5 m of it) and figure-eight of
config/, each at 0.01, 0.03 and 0.1 m/s. Each case is the
graph's components in one process (camera and compass at 75 ms, as the paper's experiment),
the platform started on the line 2 mm beside it, once with the law run on what the frame saw
(the paper) and once on where the platform will be when the period ends
(master.latency_periods 1: the model and the voltages sent); it prints the largest true
errors from 10 s, the frames without the line and whether the case holds the 1 mm / 1 deg
band and the paper's experimental bands (2.96 mm, 2.17 mm, 2.89 deg). Target: the 1 mm /
1 deg band for radii down to 0.15 m and speeds from 0.01 to 0.1 m/s. --docs: the table also
into docs/tracks.md.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import math
import os
from pathlib import Path
import sys

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from omp_cli.api.command import Parser, past  # noqa: E402
from omp_control.config import config_from_parameters, load_config  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.metrics import PAPER  # noqa: E402
from table import markdown_table, write_results  # noqa: E402

FILES = [REPO / 'config' / 'paper_circle.yaml', REPO / 'config' / 'paper_experiment.yaml']
TRACKS = [('circle r 0.15', [], {'path.radius': 0.15}),
          ('circle r 0.3', [], {}),
          ('circle r 0.6', [], {'path.radius': 0.6}),
          ('sinusoid', ['track_sinusoid.yaml'], {'path.length': 4.5}),
          ('figure_eight', ['track_figure_eight.yaml'], {})]
SPEEDS = (0.01, 0.03, 0.1)  # [m/s]
AFTER = 10.0  # [s] errors from here on


def case(files: list[str], overrides: dict, speed: float, duration: float, ahead: int = 0):
    """Return (the sharpest curve's radius [m], the largest errors from AFTER, lost frames)."""
    base = load_config(FILES + [REPO / 'config' / f for f in files])
    cfg = config_from_parameters({**base.params, **overrides})
    s0 = 0.05 if not cfg.path.closed else 0.0
    g = cfg.path.sample(s0)
    h = float(g.heading)
    cfg = config_from_parameters({
        **cfg.params, 'reference.v_R': speed, 'reference.s0': s0,
        'simulation.duration': duration if cfg.path.closed else min(
            duration, (cfg.path.length - 2 * s0) / speed),
        'initial.pose': [float(g.x) + 0.002 * math.sin(h), float(g.y) - 0.002 * math.cos(h), h],
        'initial.velocity': [0.0, 0.0, 0.0], 'master.latency_periods': ahead})
    kappa = np.abs(cfg.path.sample(np.linspace(0.0, cfg.path.length, 2000)).curvature)
    r = simulate_components(cfg)
    err = np.abs(r.array('e_x', 'e_y', 'e_theta')[r.t >= AFTER]).max(axis=0)
    lost = int((r.columns['line_found'] == 0).sum())
    return 1.0 / kappa.max(), err, lost


def _case(args):
    return case(*args)


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=past(AFTER, 'the errors are taken'), default=40.0,
                        help=f'sim time per case [s], more than {AFTER:g}')
    parser.add_argument('--docs', action='store_true', help='also write the table into docs/')
    args = parser.parse_args()
    band = PAPER['error_band']
    jobs = [(name, files, overrides, speed, ahead) for name, files, overrides in TRACKS
            for speed in SPEEDS for ahead in (0, 1)]
    with ProcessPoolExecutor(os.cpu_count() or 1) as pool:
        results = pool.map(_case, [(f, o, s, args.duration, a) for _, f, o, s, a in jobs])
    print(f'camera loop, 75 ms, up to {args.duration:g} s a case; errors from {AFTER:g} s; '
          'ahead: the law on the platform a period on')
    print(f"{'track':<14} {'R min [m]':>9} {'speed [m/s]':>11} {'ahead':>5} {'e_x [mm]':>9} "
          f"{'e_y [mm]':>9} {'e_th [deg]':>10} {'lost':>5}  1 mm / 1 deg  paper's bands")
    table = []
    for (name, _, _, speed, ahead), (radius, err, lost) in zip(jobs, results):
        tight = err[0] <= 1e-3 and err[1] <= 1e-3 and err[2] <= math.radians(1.0)
        paper = (err[0] <= band['x_m'] and err[1] <= band['y_m']
                 and err[2] <= band['theta_rad'])
        row = [name, f'{radius:.3f}', f'{speed:g}', 'yes' if ahead else 'no',
               f'{err[0] * 1e3:.3f}', f'{err[1] * 1e3:.3f}', f'{math.degrees(err[2]):.3f}',
               str(lost), 'yes' if tight else 'NO', 'yes' if paper else 'NO']
        table.append(row)
        print(f'{row[0]:<14} {row[1]:>9} {row[2]:>11} {row[3]:>5} {row[4]:>9} {row[5]:>9} '
              f'{row[6]:>10} {row[7]:>5}  {row[8]:<12}  {row[9]}')
    if args.docs:
        write_results('tracks.md', 'bench/bench_tracks.py', markdown_table(
            ['track', 'R min [m]', 'speed [m/s]', 'ahead', 'max e_x [mm]', 'max e_y [mm]',
             'max e_theta [deg]', 'frames without the line', '1 mm / 1 deg',
             "the paper's bands"], table))


if __name__ == '__main__':
    main()
