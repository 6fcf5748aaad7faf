"""
The paper's low-pass filter: each experimental figure of the calibrated lap against the cut-off.

    .venv/bin/python bench/lowpass_study.py [--seeds N] [--docs]

One lap a seed of the experiment's camera lap on the calibrated floor (config/paper_floor.yaml
over config/camera_features.yaml's track), its five figures (omp_sim.metrics.
experiment_figures, from 10 s) raw and through omp_sim.lowpass at each cut-off: the seeds'
median ratio of each to the paper's. The last column is what couples Fig 17 to Fig 15: the
angular speed's range over twice the largest measured |e_theta| [1/s] (the paper's: 0.0075
rad/s over 2 x 2.89 deg, 0.074 1/s). The same linear filter narrows both alike, so no cut-off
changes it much: the law turns the measured heading error into angular speed at its gains.
--docs writes the table into docs/floor.md.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
import sys

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from calibrate_floor import figures, FILES, FLOOR  # noqa: E402
import numpy as np  # noqa: E402
from omp_cli.api.command import count, Parser  # noqa: E402
from omp_control.config import load_config  # noqa: E402
from omp_sim.lowpass import CUTOFF  # noqa: E402
from omp_sim.metrics import paper_experiment_figures  # noqa: E402
from table import markdown_table, write_results  # noqa: E402

CUTOFFS = (None, 2.0, 1.0, CUTOFF, 0.2, 0.1, 0.05)  # [Hz] None: raw


def coupling(figs: np.ndarray) -> np.ndarray:
    """Return the angular speed's range over twice the largest |e_theta| [1/s] of ``figs``."""
    return figs[..., 4] / (2.0 * figs[..., 2])


def main() -> None:
    parser = Parser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seeds', type=count, default=3, help='laps (run.seed 1..N)')
    parser.add_argument('--docs', action='store_true', help='also write into docs/floor.md')
    args = parser.parse_args()
    params = load_config(FILES + [FLOOR]).params
    lap = 2 * np.pi * params['path.radius'] / params['reference.v_R']  # [s]
    runs = [{**params, 'simulation.duration': lap, 'run.seed': s}
            for s in range(1, args.seeds + 1)]
    with ProcessPoolExecutor(2) as pool:
        laps = np.array(list(pool.map(figures, runs, [CUTOFFS] * args.seeds)))
    target = paper_experiment_figures()
    ratios = np.median(laps / target, axis=0)  # (cut-offs, 5)
    couplings = np.median(coupling(laps), axis=0)
    header = ['cut-off', 'max abs e_x', 'max abs e_y', 'max abs e_theta', 'speed range',
              'angular speed range', 'range / (2 max abs e_theta) [1/s]']
    rows = [['raw' if c is None else f'{c:g} Hz', *(f'{r:.2f}' for r in ratio), f'{k:.3f}']
            for c, ratio, k in zip(CUTOFFS, ratios, couplings)]
    rows.append(["the paper's", *['1'] * 5, f'{coupling(target):.3f}'])
    title = (f'Ratios to the paper, medians of {args.seeds} laps of config/paper_floor.yaml, '
             'from 10 s')
    text = f'{title}:\n\n{markdown_table(header, rows)}'
    print(text)
    if args.docs:
        write_results('floor.md', 'bench/lowpass_study.py', text)


if __name__ == '__main__':
    main()
