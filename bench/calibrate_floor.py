"""
Calibrate a real floor to the paper's experiment: the study behind config/paper_floor.yaml.

    .venv/bin/python bench/calibrate_floor.py [--runs N] [--duration S] [--seeds N]
        [--speed-weight W] [--lowpass HZ] [--start FILE]
    .venv/bin/python bench/calibrate_floor.py --sensitivity [--duration S] [--seeds N] [--docs]

The backstepping camera loop of the experiment (config/paper_circle.yaml,
config/paper_experiment.yaml and config/camera_features.yaml's taped line on a grained floor,
Table 1's gains) on the plant of omp_sim.floor. Nelder-Mead on the logarithms of the motors'
dead-zone, the Coulomb friction, the floor's slope and the width of the tape sections (the
rollers' ripple, the gears' backlash and the traction held at KNOBS' values), against the
squared log-ratios of omp_sim.metrics.experiment_figures, filtered as the paper's were
(omp_sim.lowpass at --lowpass), to the paper's: the largest |e_x|,
|e_y|, |e_theta| the master measured (Figs 13-15), and, weighted by --speed-weight, the widths
of the speed and angular speed ranges (Figs 16-17), averaged over the laps of --seeds seeds
(the noise and the floor differ; run in parallel). Prints each evaluation (its ratios to the
paper, raw and filtered, each the seeds' median) and the best set.

--sensitivity: the figures (the seeds' medians) with each of config/paper_floor.yaml's
disturbances alone on the taped, grained track, then all together: which one dominates;
--docs writes its table into docs/floor.md.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import math
from pathlib import Path
import sys

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
from omp_cli.api.command import count, non_negative, Parser, positive  # noqa: E402
from omp_control.config import config_from_parameters, load_config  # noqa: E402
from omp_sim.components import simulate_components  # noqa: E402
from omp_sim.lowpass import CUTOFF  # noqa: E402
from omp_sim.metrics import (  # noqa: E402
    experiment_figures, LATE_FROM, paper_experiment_figures)
from scipy.optimize import minimize  # noqa: E402
from table import markdown_table, write_results  # noqa: E402

FILES = [REPO / 'config' / name for name in
         ('paper_circle.yaml', 'paper_experiment.yaml', 'camera_features.yaml')]
FLOOR = REPO / 'config' / 'paper_floor.yaml'
#: each disturbance of the floor, by the parameters that make it (the rest held off)
DISTURBANCES = {
    'dead-zone': ('plant.dead_zone',), 'Coulomb friction': ('plant.coulomb',),
    'floor slope': ('plant.floor_slope', 'plant.floor_wavelength'),
    'roller ripple': ('plant.ripple', 'plant.rollers'),
    'backlash': ('plant.backlash', 'plant.backlash_speed'), 'traction': ('plant.mu',),
    'tape sections': ('track.section_width',)}
KNOBS = {'plant.dead_zone': 0.0447, 'plant.coulomb': 0.01, 'plant.floor_slope': 0.000481,
         'track.section_width': 0.025}  # the start [V, N, rad, m]
HELD = {'plant.ripple': 0.04, 'plant.rollers': 12, 'plant.backlash': 0.02, 'plant.mu': 0.6}


def figures(params: dict, cutoffs: tuple = (None, CUTOFF)) -> np.ndarray:
    """
    Return experiment_figures of a run of ``params``, raw and filtered: (len(cutoffs), 5).

    A row for each of ``cutoffs`` [Hz] (None: raw); NaN where the run has none.
    """
    result = simulate_components(config_from_parameters(params))
    rows = [experiment_figures(result, cutoff=c) for c in cutoffs]
    return np.array([np.full(5, np.nan) if r is None else r for r in rows])


def medians(params: dict, seeds: int, pool, cutoffs: tuple = (None, CUTOFF)) -> np.ndarray:
    """Return the seeds' median ``figures`` of ``params`` (run.seed 1..seeds)."""
    runs = list(pool.map(figures, [{**params, 'run.seed': s} for s in range(1, seeds + 1)],
                         [cutoffs] * seeds))
    return np.median(np.array(runs), axis=0)


def sensitivity(duration: float, seeds: int, docs: bool = False) -> None:
    """
    Print the figures with each disturbance of config/paper_floor.yaml alone, then all.

    With ``docs``, also write the table into docs/floor.md.
    """
    floor = load_config(FILES + [FLOOR]).params
    plain = {**load_config(FILES).params, 'simulation.duration': duration}
    plain['track.section_width'] = plain['camera.line_width']  # tape as wide as the line
    target = paper_experiment_figures()
    rows = [('none (the track of camera_features.yaml)', plain)]
    for name, fields in DISTURBANCES.items():
        value = ', '.join(f'{f.split(".")[1]} {floor[f]:g}' for f in fields)
        rows.append((f'{name} ({value})', {**plain, **{f: floor[f] for f in fields}}))
    rows.append(('all: config/paper_floor.yaml', {**floor, 'simulation.duration': duration}))
    title = (f'medians of {seeds} seeds over {duration:g} s, from {LATE_FROM:g} s, raw and '
             f'filtered ({CUTOFF:g} Hz, omp_sim.lowpass); the ratios to the paper in brackets')
    header = ['disturbance', 'max abs e_x [mm]', 'max abs e_y [mm]', 'max abs e_theta [deg]',
              'speed range [mm/s]', 'angular speed range [rad/s]']
    print(title)
    print('| ' + ' | '.join(header) + ' |')
    print('|---|---|---|---|---|---|')
    scale = np.array([1e3, 1e3, math.degrees(1.0), 1e3, 1.0])
    table = []
    with ProcessPoolExecutor(2) as pool:
        for name, params in rows:
            raw, filtered = medians(params, seeds, pool)
            table.append([name, *(f'{r * s:.3g}, {f * s:.3g} ({r / t:.2f}, {f / t:.2f})'
                                  for r, f, s, t in zip(raw, filtered, scale, target))])
            print('| ' + ' | '.join(table[-1]) + ' |', flush=True)
    if docs:
        write_results('floor.md', 'bench/calibrate_floor.py',
                      f'{title[0].upper()}{title[1:]}:\n\n{markdown_table(header, table)}')


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=count, default=40, help='closed-loop runs')
    parser.add_argument('--duration', type=positive, default=148.4, help='sim time a run [s]')
    parser.add_argument('--seeds', type=count, default=3,
                        help='runs an evaluation (run.seed 1..N)')
    parser.add_argument('--speed-weight', type=non_negative, default=0.1,
                        help="weight of the speed ranges' misfit against the errors'")
    parser.add_argument('--lowpass', type=positive, default=CUTOFF, metavar='HZ',
                        help="the cut-off of the paper's post-processing the figures are "
                             'fitted through (omp_sim.lowpass)')
    parser.add_argument('--start', type=Path, metavar='FILE',
                        help="start from the knobs' values in a parameters file "
                             '(default: KNOBS; config/paper_floor.yaml refines that set)')
    parser.add_argument('--sensitivity', action='store_true',
                        help="each of config/paper_floor.yaml's disturbances alone, then all")
    parser.add_argument('--docs', action='store_true',
                        help='--sensitivity: also write the table into docs/floor.md')
    args = parser.parse_args()
    if args.sensitivity:
        return sensitivity(args.duration, args.seeds, args.docs)
    base = {**load_config(FILES).params, **HELD, 'simulation.duration': args.duration}
    target, names = paper_experiment_figures(), list(KNOBS)
    start = KNOBS if args.start is None else {
        n: load_config([args.start]).params[n] for n in names}
    weight = np.array([1.0, 1.0, 1.0, args.speed_weight, args.speed_weight])
    seen = []
    pool = ProcessPoolExecutor(2)

    def cost(z):
        params = {**base, **{n: float(f'{start[n] * math.exp(v):.3g}') for n, v in zip(names, z)}}
        runs = np.array(list(pool.map(
            figures, [{**params, 'run.seed': s} for s in range(1, args.seeds + 1)],
            [(None, args.lowpass)] * args.seeds)))  # (seeds, raw and filtered, 5)
        misfit = np.sum(weight * np.log(runs[:, 1] / target) ** 2, axis=1)
        J = float(np.mean(misfit)) if np.all(np.isfinite(misfit)) else 1e3
        ours = np.median(runs, axis=0)
        seen.append((J, {n: params[n] for n in names}, ours))
        ratios = ' '.join(f'{r / t:.2f},{f / t:.2f}' for r, f, t in zip(*ours, target))
        print(f'{len(seen):3d} J {J:7.3f}  ' + '  '.join(f'{n} {params[n]:.3g}' for n in names)
              + '  ->  raw,filtered ' + ratios, flush=True)
        return J

    z0 = np.zeros(len(names))
    simplex = np.vstack([z0, z0 + math.log(1.5) * np.eye(len(z0))])
    minimize(cost, z0, method='Nelder-Mead',
             options={'maxfev': args.runs, 'initial_simplex': simplex})
    pool.shutdown()
    J, best, ours = min(seen, key=lambda s: s[0])
    print('best', f'{J:.3f}', best, 'ratios to the paper raw',
          np.round(ours[0] / target, 2).tolist(),
          'filtered', np.round(ours[1] / target, 2).tolist())


if __name__ == '__main__':
    main()
